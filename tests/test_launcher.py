"""The launcher stops every node, in order, on SIGTERM and SIGHUP as on SIGINT, and its nodes
die with it when it is SIGKILLed (PR_SET_PDEATHSIG): no orphans left running."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from .conftest import ROOT

NODES = ["first", "second"]  # the stop order (started in the reverse order)
READY_TIMEOUT_S = 20.0
GONE_TIMEOUT_S = 10.0
POLL_S = 0.02

# a trivial node: ready once its handlers are installed; logs the signal that stopped it. While
# the file LOG.hold exists, it takes its time to stop (a slow orderly stop, released by the test).
NODE = textwrap.dedent("""
    import os, signal, sys, time
    name, log = sys.argv[1], sys.argv[2]
    def write(line):
        fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
        os.write(fd, (line + "\\n").encode())
        os.close(fd)
    got = []
    signal.signal(signal.SIGINT, lambda s, f: got.append(s))
    signal.signal(signal.SIGTERM, lambda s, f: got.append(s))
    write(f"ready {name} {os.getpid()}")
    while not got:
        time.sleep(0.01)
    write(f"stopping {name} {signal.Signals(got[0]).name}")
    t_end = time.monotonic() + 20
    while os.path.exists(log + ".hold") and time.monotonic() < t_end:
        time.sleep(0.01)
    write(f"stopped {name} {signal.Signals(got[0]).name}")
""")

# the process running the Launcher, shaped like `bruce launch` (cli.cmd_launch)
LAUNCH = textwrap.dedent("""
    import sys
    from bruce_bringup.launcher import Launcher, NodeSpec
    log, names = sys.argv[1], sys.argv[2:]
    launcher = Launcher([NodeSpec(n, "trivial_node", argv=[n, log]) for n in names], quiet=True)
    launcher.start()
    try:
        launcher.wait()
    except KeyboardInterrupt:
        pass
    finally:
        print("stopped", launcher.shutdown(), flush=True)
""")


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for its reaper counts as gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _lines(log: Path, word: str) -> list[list[str]]:
    if not log.exists():
        return []
    return [ln.split() for ln in log.read_text().splitlines() if ln.startswith(word + " ")]


def _wait_for(predicate, timeout: float) -> bool:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if predicate():
            return True
        time.sleep(POLL_S)
    return predicate()


@pytest.fixture
def launch(tmp_path):
    """Start the launcher with the trivial nodes; yields (launcher process, {name: pid}, log)."""
    (tmp_path / "trivial_node.py").write_text(NODE)
    (tmp_path / "launch.py").write_text(LAUNCH)
    log = tmp_path / "nodes.log"
    paths = [str(tmp_path), str(ROOT), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(paths))
    proc = subprocess.Popen([sys.executable, str(tmp_path / "launch.py"), str(log), *NODES], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    pids: dict[str, int] = {}
    try:
        assert _wait_for(lambda: len(_lines(log, "ready")) == len(NODES), READY_TIMEOUT_S), (
            proc.poll(), log.read_text() if log.exists() else "")
        pids.update({name: int(pid) for _w, name, pid in _lines(log, "ready")})
        yield proc, pids, log
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=GONE_TIMEOUT_S)
        for pid in pids.values():  # never leave an orphan behind, even when the test failed
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_term_and_hup_stop_every_node_in_order(launch, sig):
    proc, pids, log = launch
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=GONE_TIMEOUT_S)
    assert _wait_for(lambda: not any(_alive(p) for p in pids.values()), GONE_TIMEOUT_S), (pids, out)
    stopped = _lines(log, "stopped")
    assert [name for _w, name, _s in stopped] == NODES, (stopped, out)  # in the given order
    assert all(s == "SIGINT" for _w, _n, s in stopped), stopped  # the launcher's orderly stop
    assert "stopped {'first': 0, 'second': 0}" in out, out
    assert proc.returncode == 0, out


def test_nodes_die_with_a_sigkilled_launcher(launch):
    proc, pids, log = launch
    proc.kill()
    proc.communicate(timeout=GONE_TIMEOUT_S)
    assert _wait_for(lambda: not any(_alive(p) for p in pids.values()), GONE_TIMEOUT_S), pids
    stopped = _lines(log, "stopped")
    assert sorted(name for _w, name, _s in stopped) == sorted(NODES), stopped
    assert all(s == "SIGTERM" for _w, _n, s in stopped), stopped  # the parent-death signal: an orderly stop


def test_signals_during_the_shutdown_do_not_interrupt_it(launch):
    """A second TERM, a HUP and a Ctrl-C while the first node takes its time to stop: the launcher
    goes on stopping every node in order instead of dying half-way."""
    proc, pids, log = launch
    hold = Path(str(log) + ".hold")
    hold.touch()
    proc.send_signal(signal.SIGTERM)
    assert _wait_for(lambda: _lines(log, "stopping"), GONE_TIMEOUT_S)
    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
        proc.send_signal(sig)
    assert proc.poll() is None and _alive(pids["second"])  # still stopping "first"
    hold.unlink()
    out, _ = proc.communicate(timeout=GONE_TIMEOUT_S)
    assert _wait_for(lambda: not any(_alive(p) for p in pids.values()), GONE_TIMEOUT_S), (pids, out)
    assert [name for _w, name, _s in _lines(log, "stopped")] == NODES, out
    assert "during shutdown" in out and proc.returncode == 0, out


def test_lockstep_runs_unpinned_and_real_time_keeps_the_pinning_of_params():
    """The real-time settings of params/ (sim on CPU 0, bruce-control on CPU 1, both SCHED_FIFO) are for real
    time; in lockstep the graph overrides them with every CPU the launcher may use and the normal scheduler
    (pinned, the lockstep sim outran the observers)."""
    import os

    from bruce_bringup.graph import GraphOptions, graph_specs

    every = f"cpu_affinity:={sorted(os.sched_getaffinity(0))}"
    for compose in (True, False):
        lock = {s.name: s.ros_args for s in graph_specs(GraphOptions(lockstep=True, compose=compose))}
        real = {s.name: s.ros_args for s in graph_specs(GraphOptions(lockstep=False, compose=compose))}
        roots = ["sim", "control"] if compose else ["sim", "wbc", "planner", "estimator"]
        for name in roots:
            assert every in lock[name] and "sched_fifo_priority:=0" in lock[name], (name, lock[name])
            assert not any(a.startswith(("cpu_affinity", "sched_fifo")) for a in real[name]), (name, real[name])
    # a user's own value comes later on the command line, so it wins
    spec = {s.name: s for s in graph_specs(GraphOptions(lockstep=True, sim_params={"cpu_affinity": "[1]"}))}
    args = spec["sim"].ros_args
    assert args.index("cpu_affinity:=[1]") > args.index(every)


def test_the_hardware_profiles_run_dds_over_udp_only_unless_the_user_chose(monkeypatch):
    """With Fast DDS's default transports the fake-hw graph stalled ~336 ms around start-up (the controller then
    faults); over UDP only it did not: the hw profiles' processes get UDP only, the sim keeps the default, and a
    FASTDDS_BUILTIN_TRANSPORTS the user set is left alone."""
    from bruce_bringup.graph import HW_DDS_ENV, GraphOptions, graph_specs

    monkeypatch.delenv("FASTDDS_BUILTIN_TRANSPORTS", raising=False)
    for profile in ("hw", "fake-hw"):
        specs = graph_specs(GraphOptions(profile=profile))
        assert specs and all(s.env == HW_DDS_ENV for s in specs), [(s.name, s.env) for s in specs]
    assert all(not s.env for s in graph_specs(GraphOptions(profile="sim")))
    monkeypatch.setenv("FASTDDS_BUILTIN_TRANSPORTS", "SHM")
    assert all(not s.env for s in graph_specs(GraphOptions(profile="fake-hw")))
