"""The sweep layer (bruce_experiments.sweep on Dask distributed): tiny grids, local workers.

Identical push-grid results with 1 and 2 workers; results in the cells' order whatever the order they
finish in; set-up once per worker; a failing cell (an exception inside a scenario, a dying worker)
reported with its parameters while the sweep goes on; Ctrl-C (SIGINT to the driver, or to its whole
process group as a terminal sends it) stops the workers and leaves no process behind.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from bruce_experiments import bench_robustness, sweep

ROOT = Path(__file__).resolve().parents[1]
# short push walks: stand 0.5 s, walk, push at the first touchdown after 1.2 s, survive 1.0 s; the LIPM
# bounds to 0.5 N s
SHORT_PUSH = {"walk_from_s": 0.5, "push_after_s": 1.2, "recover_s": 1.0, "lipm_tol": 0.5}
SHORT_SCENARIO_S = 0.3  # [s] simulated: a scenario that only stands up
START_TIMEOUT_S = 60.0  # the driver's engine up and its tasks running (a loaded machine)
STOP_TIMEOUT_S = 20.0  # Ctrl-C to the driver's exit
GONE_TIMEOUT_S = 10.0  # the driver's exit to the last of its processes gone
POLL_S = 0.02
BLOCK_S = 120.0  # a blocking task of the Ctrl-C test gives up after this long (never reached)
WORKER_EXIT_CODE = 3

_SETUPS = 0  # set-ups run in this (worker) process


def count_setup() -> None:
    global _SETUPS
    _SETUPS += 1


def setups_seen(i: int) -> tuple:
    return i, os.getpid(), _SETUPS


def slower_first(i: int, n: int) -> int:
    """Cell i takes (n - i) units of work: the first cells finish last."""
    acc = 0
    for k in range((n - i) * 200_000):
        acc ^= k
    return i * i


def die(code: int) -> None:
    os._exit(code)


def wait_until(predicate, timeout: float, what: str):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        value = predicate()
        if value:
            return value
        time.sleep(POLL_S)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def test_small_push_grid_gives_identical_results_with_1_and_2_workers(tmp_path):
    runs = {}
    for workers in (1, 2):
        runs[workers] = bench_robustness.run(tmp_path / f"w{workers}", directions=2, phases=(0.0, 0.5), iters=2,
                                             workers=workers, parts=("pushes",), progress=False, **SHORT_PUSH)
    one, two = runs[1], runs[2]
    assert (one["workers"], two["workers"]) == (1, 2)
    assert one["failures"] == [] and two["failures"] == []
    assert len(one["pushes"]) == 4
    assert one["pushes"] == two["pushes"]  # to the bit, not only to the bisection resolution
    assert {p["direction_deg"] for p in one["pushes"]} == {0.0, 180.0}
    for p in one["pushes"]:
        assert 0.0 <= p["impulse_Ns"] <= bench_robustness.IMPULSE_HI
        assert p["lipm_bound_Ns"] > 0 and p["ratio"] == pytest.approx(p["impulse_Ns"] / p["lipm_bound_Ns"])
        assert p["stance"] in ("left", "right")  # the seed's pushed step, and the LIPM bound of that stance
        assert p["lipm_bound_Ns"] == bench_robustness.lipm_bound(p["direction_deg"], p["phase"],
                                                                 bench_robustness.com_height(),
                                                                 SHORT_PUSH["lipm_tol"], p["stance"])
    png = tmp_path / "w2" / bench_robustness.HEATMAP_FILE
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| 180 deg |" in (tmp_path / "w2" / "robustness.md").read_text()


def test_results_come_in_the_cells_order_and_each_worker_sets_up_once():
    n = 6
    with sweep.Engine(workers=2, setup=("tests.test_sweep:count_setup",), progress=False) as eng:
        ordered = eng.run([sweep.Task(slower_first, {"i": i, "n": n}) for i in range(n)])
        seen = eng.run([sweep.Task(setups_seen, {"i": i}) for i in range(n)])
    assert [r.value for r in ordered] == [i * i for i in range(n)]
    assert [r.index for r in ordered] == list(range(n))
    assert all(r.value[2] == 1 for r in seen), [r.value for r in seen]  # once per worker process, not per task
    assert {r.worker_pid for r in seen} == {r.value[1] for r in seen}


def test_a_failing_cell_is_reported_with_its_parameters_and_the_sweep_goes_on(tmp_path, capsys):
    """A cell that raises is reported with its parameters; one that kills its worker too, and a good cell that the
    dying worker took with it (queued there, or its result not yet gathered: 3 of 8 runs here before) runs again
    alone and gives its result."""
    good = {"duration": SHORT_SCENARIO_S, "stand_only": True}
    bad = {**good, "mass_scale": -1.0}  # raises inside the scenario (the sim's parameter check)
    tasks = [sweep.Task(sweep.scenario_cell, {"options": c}) for c in (good, bad, good)]
    tasks.insert(2, sweep.Task(die, {"code": WORKER_EXIT_CODE}, "dies"))  # the worker process itself dies
    with sweep.Engine(workers=2) as eng:
        results = eng.run(tasks, label="failing")
    assert [r.ok for r in results] == [True, False, False, True]
    assert results[1].params == {"options": bad}
    assert "ParameterError" in results[1].error and "mass_scale" in results[1].error
    assert "Traceback" in results[1].traceback
    assert results[2].error.startswith("KilledWorker"), results[2].error
    assert results[0].value == results[3].value | {"wall_s": results[0].value["wall_s"]}
    assert results[0].value["fell"] is False
    err = capsys.readouterr().err
    assert "cell 1" in err and "'mass_scale': -1.0" in err and "failed: ParameterError" in err
    assert sweep.failures(results)[0] == {"index": 1, "label": "", "params": {"options": bad},
                                          "error": results[1].error}

    # the same through `bruce sweep FILE.yaml`: the table has every cell, the failure in its row
    grid = tmp_path / "grid.yaml"
    grid.write_text(f"base: {{duration: {SHORT_SCENARIO_S}, stand-only: true}}\ngrid:\n  friction: [1.0, -1.0]\n")
    out = tmp_path / "out"
    assert sweep.sweep_main([str(grid), "--workers", "1", "--out", str(out)]) == 1
    rows = list(csv.DictReader((out / sweep.TABLE).open()))
    assert [r["friction"] for r in rows] == ["1.0", "-1.0"]
    assert rows[0]["error"] == "" and rows[0]["fell"] == "False"
    assert "ParameterError" in rows[1]["error"] and "friction" in rows[1]["error"]
    summary = (out / sweep.SUMMARY_MD).read_text()
    assert "2 cells, 0 fell, 1 failed" in summary and "'friction': -1.0" in summary


def test_a_bad_sweep_file_is_refused_before_anything_runs(tmp_path, capsys):
    grid = tmp_path / "typo.yaml"
    grid.write_text("grid:\n  seed: [0, 1]\n  terain: [flat]\n")
    with pytest.raises(ValueError, match="'terain' is not a `bruce scenario` option"):
        sweep.scenario_from_options({"terain": "flat"})
    assert sweep.sweep_main([str(grid), "--out", str(tmp_path / "out")]) == 2
    assert "cell 0" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def _scheduler_address(path: Path):
    try:
        return json.loads(path.read_text())["address"]
    except (OSError, ValueError, KeyError):  # not written yet, or half-written
        return None


def test_a_sweep_runs_on_a_cluster_by_address(tmp_path):
    """A lab's cluster (here a scheduler and a worker started as `dask scheduler` / `dask worker` do, on
    loopback): the same cells, the same results as on local workers."""
    scheduler_file = tmp_path / "scheduler.json"
    quiet = {"cwd": ROOT, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", sweep.LOCALHOST,
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(scheduler_file)], **quiet)]
    try:
        address = wait_until(lambda: _scheduler_address(scheduler_file), START_TIMEOUT_S, "the scheduler")
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                       "--nworkers", "1", "--no-dashboard"], **quiet))
        n = 4
        results = sweep.run(slower_first, [{"i": i, "n": n} for i in range(n)], address=address,
                            setup=("tests.test_sweep:count_setup",), progress=False)
        assert [r.value for r in results] == [i * i for i in range(n)]
        with pytest.raises(ValueError, match="not both"):
            sweep.Engine(workers=1, address=address)
    finally:
        tree = set().union(*(_descendants(p.pid) | {p.pid} for p in procs))
        for p in reversed(procs):  # the worker, then the scheduler: as a lab stops them
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    wait_until(lambda: not _alive(tree), GONE_TIMEOUT_S, "the cluster's processes to be gone")


DRIVER = textwrap.dedent("""
    import os, sys, time
    from bruce_experiments import sweep

    def block(marker, seconds):
        open(os.path.join(marker, str(os.getpid())), "w").close()
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            time.sleep(0.01)

    try:
        sweep.run(block, [{"marker": sys.argv[1], "seconds": float(sys.argv[2])}] * 4, workers=2, setup=())
    except KeyboardInterrupt:
        sys.exit(sweep.EXIT_INTERRUPTED)
    sys.exit(0)
""")


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            children.setdefault(int(stat.rsplit(")", 1)[1].split()[1]), []).append(int(d))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def _alive(pids) -> set[int]:
    alive = set()
    for p in pids:
        try:
            if Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
                alive.add(p)
        except OSError:
            pass
    return alive


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the process tree from /proc")
@pytest.mark.parametrize("target", ["driver", "process group"])
def test_ctrl_c_stops_the_workers_and_leaves_no_process_behind(tmp_path, target):
    marker = tmp_path / "running"
    marker.mkdir()
    # the driver's output goes to a file: a pipe read only at the end can fill and block it (Dask logs a lot)
    log = open(tmp_path / "driver.log", "w")  # noqa: SIM115 - closed below
    proc = subprocess.Popen([sys.executable, "-c", DRIVER, str(marker), str(BLOCK_S)], cwd=ROOT,
                            stdout=log, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        running = wait_until(lambda: len(os.listdir(marker)) >= 2 and os.listdir(marker), START_TIMEOUT_S,
                             "two tasks running")
        tree = _descendants(proc.pid)
        workers = {int(p) for p in running}
        assert workers <= tree, (workers, tree)
        if target == "driver":
            proc.send_signal(signal.SIGINT)
        else:  # a terminal's Ctrl-C: the whole foreground process group
            os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=STOP_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        log.close()
    out = (tmp_path / "driver.log").read_text()
    assert proc.returncode == sweep.EXIT_INTERRUPTED, out
    wait_until(lambda: not _alive(tree), GONE_TIMEOUT_S, f"the driver's processes {_alive(tree)} to be gone")


def test_a_push_can_be_scaled_to_the_pushed_steps_stance():
    """push_survived takes the impulse as a function of the pushed step's stance (scripts/push_seeds.py pushes a
    fraction of the LIPM bound of that stance): it is asked once, with the stance the walk reports."""
    asked, info = [], {}
    ok = bench_robustness.push_survived(0.0, 0.2, lambda stance: asked.append(stance) or 0.5, seed=0, info=info,
                                        walk_from_s=SHORT_PUSH["walk_from_s"], push_after_s=SHORT_PUSH["push_after_s"],
                                        recover_s=SHORT_PUSH["recover_s"])
    assert ok  # 0.5 N s forward while walking forward
    assert asked == [info["stance"]] and info["impulse_Ns"] == 0.5
