"""Sweeps: many independent in-process scenarios fanned out on a task engine (``bruce sweep FILE.yaml``;
used by ``bruce bench robustness``, ``bruce calibrate`` and the LIPM bound table).

A cell is a pure function: parameters in, metrics out, seeded (the in-process runner is deterministic
for a seed). Each cell is one task; results come back in the order of the cells, whatever the number
of workers and the order in which they finish. An exception inside a cell is caught on the worker and
reported with the cell's parameters and traceback; the sweep goes on. Ctrl-C (SIGINT) cancels the
sweep, stops the local workers (a busy worker gets ABORT_GRACE_S, then it is killed) and leaves no
process behind.

Engine: Dask distributed, chosen over Ray by measurement on this 2-core machine (Python 3.11, the
whole stack importable; three runs of each: ``ray.init(num_cpus=2, include_dashboard=False)`` against
``LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None)``):

  =============================================  ======================  =============================
                                                 dask 2026.11.0          ray 2.61.0
  =============================================  ======================  =============================
  import + start-up until both workers answer    1.5-1.8 s               2.6-2.9 s
  processes started                              2 workers (+ tracker)   9 (GCS, raylet, agents, ...)
  memory, idle (PSS, all processes)              146 MB                  454 MB
  memory, both workers with the stack loaded     470 MB                  730-780 MB
  per-task overhead, 300 no-op tasks in flight   2.3-3.1 ms              0.8-1.0 ms
  one task's round trip (submit, wait)           11-12 ms                2.3-3.2 ms
  Ctrl-C on the driver, tasks busy               no process left, 4.2 s  no process left, 2.3-2.7 s
  driver killed (SIGKILL)                        workers gone at once    2 agents still alive at 15 s
  installed size                                 70 MB                   310 MB (ray[client], for ray://)
  =============================================  ======================  =============================

A task here is a bisection cell or a scenario (1-10 s of wall time), so either engine's overhead is
below 0.1 % of a cell; start-up, memory and process count decide, on a machine shared with other
benchmarks. Ray's lower per-task overhead would matter only for millisecond tasks.

This layer (``bruce sweep --overhead``, 2 local workers): start-up 1.2-1.4 s, then WARM_UP 1.0-1.2 s
per worker (in parallel); 2.9 ms per task in flight, 12-21 ms for one round trip; shutdown 0.4-1.0 s;
Ctrl-C with both workers busy: every process gone in 1.0-1.3 s. A 2 x 2 push grid, 3 bisection steps
(8 tasks, 12 walks and 4 LIPM bounds): 24.8 / 28.5 s with 1 worker, 13.8 / 14.2 s with 2 (1.8x /
2.0x; quiet machine), identical results in every run (also under load, where 2 workers gained 1.3x).

Local by default: ``Engine(workers=N)`` starts a scheduler in this process and N single-threaded
worker processes on 127.0.0.1 (default: the cores this process may use); nothing to install or start.
A cluster by address: ``Engine(address="tcp://HOST:8786")`` runs the same sweep on a lab's cluster,
started with ``dask scheduler`` on one machine and ``dask worker tcp://HOST:8786 --nthreads 1
--nworkers N`` on each (the stack and this venv's pins installed on every machine). Each worker runs
WARM_UP once (imports the stack and loads the compiled kernels), not once per task.
"""

from __future__ import annotations

import argparse
import asyncio
import csv
import importlib
import itertools
import json
import logging
import math
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ENGINE = "dask.distributed"
LOCALHOST = "127.0.0.1"
THREADS_PER_WORKER = 1  # the cores are single-threaded Python: one task per worker process at a time
ALLOWED_FAILURES = 0  # a task whose worker died is not retried by the scheduler: Engine.run runs it again alone
KILLED_WORKER = "KilledWorker"  # the error of a cell whose worker died
CONNECT_TIMEOUT_S = 30.0  # reaching a cluster by address
ENGINE_LOG_LEVEL = logging.ERROR  # the local engine's own logs (the sweep reports its cells' failures itself)
ABORT_GRACE_S = 1.0  # on Ctrl-C a busy local worker gets this long to stop, then it is killed
REAP_TIMEOUT_S = 5.0  # after that, how long to wait for the killed worker processes to be gone
PROGRESS_INTERVAL_S = 2.0  # progress lines at most this often when stderr is not a terminal
PROGRESS_BAR_CELLS = 24  # characters of the progress bar
OVERHEAD_TASKS = 300  # no-op tasks of the overhead measurement
OVERHEAD_ROUND_TRIPS = 50  # one-at-a-time tasks of the overhead measurement
WARM_UP = "bruce_experiments.sweep:warm_up_stack"  # per-worker set-up of the stack's sweeps
WARM_UP_TICKS = 5  # control ticks of the warm-up runner (loads the kernels of the tick)
EXIT_INTERRUPTED = 130  # the shell's code for a SIGINT


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class Task:
    """One cell: ``fn(**params)`` on a worker. ``fn`` must be importable (a module-level function)."""

    fn: Callable
    params: dict
    label: str = ""


@dataclass
class Result:
    index: int  # the cell's position in the sweep
    params: dict
    label: str = ""
    value: Any = None
    error: str | None = None  # "ExceptionType: message" when the cell raised (or its worker died)
    traceback: str | None = None
    wall_s: float = 0.0  # the cell on its worker
    cpu_s: float = 0.0  # the worker process's CPU time during the cell (wall_s > cpu_s: the core was shared)
    worker_pid: int | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


def _call(fn: Callable, params: dict) -> tuple:
    """On a worker: the cell, its exception caught with the traceback (so it never kills the sweep)."""
    t0, c0 = time.monotonic(), time.process_time()
    try:
        value = fn(**params)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - every failure of a cell is reported
        return (False, None, f"{type(exc).__name__}: {exc}", traceback.format_exc(), time.monotonic() - t0,
                time.process_time() - c0, os.getpid())
    return True, value, None, None, time.monotonic() - t0, time.process_time() - c0, os.getpid()


def _resolve(path: str) -> Callable:
    module, name = path.split(":")
    return getattr(importlib.import_module(module), name)


def warm_up_stack() -> None:
    """Once per worker: import the stack and run a few ticks, so the Numba kernels are loaded from the
    cache before the first cell (about a second here) and no cell pays for it."""
    from .inproc import InprocRunner

    runner = InprocRunner()
    for _ in range(WARM_UP_TICKS):
        runner.tick()


def _noop(x=None):
    return x


try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # the engine is not installed: Engine() says so
    WorkerPlugin = object


class WorkerSetup(WorkerPlugin):
    """Runs ``module:function`` set-ups once on each worker (also on workers that join later)."""

    name = "bruce-sweep-setup"

    def __init__(self, setups: Sequence[str]):
        self.setups = tuple(setups)

    def setup(self, worker) -> None:
        for path in self.setups:
            _resolve(path)()


class LocalWorker(WorkerPlugin):
    """A local worker ignores SIGINT: a terminal's Ctrl-C reaches the whole process group, and the
    driver alone stops the sweep (it stops the workers itself, in ABORT_GRACE_S)."""

    name = "bruce-sweep-local-worker"

    def setup(self, worker) -> None:
        import threading

        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)


class Progress:
    """``label [####....] done/total cells, N failed, elapsed, ETA`` on stderr: one line updated in place
    on a terminal, else a line at most every PROGRESS_INTERVAL_S (and the last one)."""

    def __init__(self, total: int, label: str, stream=None, enabled: bool = True):
        self.total, self.label, self.enabled = total, label, enabled
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.monotonic()
        self._last = -math.inf
        self._width = 0

    def line(self, done: int, failed: int) -> str:
        elapsed = time.monotonic() - self.t0
        filled = PROGRESS_BAR_CELLS * done // self.total if self.total else PROGRESS_BAR_CELLS
        eta = f"ETA {elapsed / done * (self.total - done):.0f} s" if done else "ETA -"
        bad = f", {failed} failed" if failed else ""
        return (f"{self.label} [{'#' * filled}{'.' * (PROGRESS_BAR_CELLS - filled)}] {done}/{self.total} cells{bad}, "
                f"{elapsed:.0f} s, {eta}")

    def update(self, done: int, failed: int) -> None:
        if not self.enabled:
            return
        final = done >= self.total
        now = time.monotonic()
        if not (self.tty or final or now - self._last >= PROGRESS_INTERVAL_S):
            return
        self._last = now
        text = self.line(done, failed)
        if self.tty:
            self.stream.write("\r" + text.ljust(self._width) + ("\n" if final else ""))
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def note(self, text: str) -> None:
        """A message between progress updates (a failed cell)."""
        if self.tty and self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self._width = 0
        self.stream.write(text + "\n")
        self.stream.flush()


async def _close_nannies(nannies, timeout: float) -> None:
    await asyncio.gather(*(n.close(timeout=timeout, reason="bruce-sweep-interrupted") for n in nannies),
                         return_exceptions=True)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        if sys.platform.startswith("linux"):
            return False
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    return True


class Engine:
    """The task engine for sweeps: local worker processes (default) or a cluster by address.

    ``with Engine(workers=2) as eng: results = eng.run(tasks)``. ``workers`` defaults to the cores;
    ``address`` (``tcp://HOST:PORT`` or ``HOST:PORT``) connects to a running Dask scheduler instead."""

    def __init__(self, workers: int | None = None, address: str | None = None, setup: Iterable[str] = (),
                 progress: bool = True):
        if workers is not None and workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        if address is not None and workers is not None:
            raise ValueError("give workers (a local cluster) or address (an existing cluster), not both")
        self.workers_requested = workers
        self.address = address
        self.setup = tuple(setup)
        self.progress = progress
        self.client = None
        self.cluster = None
        self.n_workers = 0
        self.startup_s = math.nan
        self._pids: set[int] = set()

    @property
    def local(self) -> bool:
        return self.address is None

    # life cycle -------------------------------------------------------------------------------
    def start(self) -> Engine:
        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError as exc:
            raise RuntimeError(f"the sweep engine ({ENGINE}) is not installed: run scripts/setup.sh ({exc})") from exc
        t0 = time.monotonic()
        try:
            if self.local:
                n = self.workers_requested or default_workers()
                with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
                    self.cluster = LocalCluster(n_workers=n, threads_per_worker=THREADS_PER_WORKER, processes=True,
                                                host=LOCALHOST, dashboard_address=None, scheduler_port=0,
                                                silence_logs=ENGINE_LOG_LEVEL)
                self.client = Client(self.cluster)
                self.client.register_plugin(LocalWorker())
                self._pids = {w.pid for w in self.cluster.workers.values() if getattr(w, "pid", None)}
            else:
                address = self.address if "://" in self.address else f"tcp://{self.address}"
                self.client = Client(address, timeout=CONNECT_TIMEOUT_S)
                self.client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
            if self.setup:
                self.client.register_plugin(WorkerSetup(self.setup))
            self.n_workers = len(self.client.nthreads())
        except BaseException:
            self.close(abort=True)
            raise
        self.startup_s = time.monotonic() - t0
        return self

    def __enter__(self) -> Engine:
        return self.start()

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(abort=exc_type is not None and issubclass(exc_type, KeyboardInterrupt))

    def close(self, abort: bool = False) -> None:
        """Stop the local workers (on abort: at once, busy or not) or disconnect from the cluster."""
        client, cluster = self.client, self.cluster
        self.client = self.cluster = None
        try:
            if abort and cluster is not None:
                self._pids |= {w.pid for w in cluster.workers.values() if getattr(w, "pid", None)}
                try:
                    cluster.sync(_close_nannies, list(cluster.workers.values()), ABORT_GRACE_S)
                except BaseException:  # noqa: BLE001 - a second Ctrl-C: the processes are killed below
                    pass
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
        finally:
            self._reap()

    def _reap(self) -> None:
        """Kill any local worker process still alive (SIGKILL), and wait until they are gone."""
        pids, self._pids = self._pids, set()
        for pid in pids:
            if _alive(pid):
                try:
                    os.kill(pid, signal.SIGKILL)
                except OSError:
                    pass
        t_end = time.monotonic() + REAP_TIMEOUT_S
        while any(_alive(p) for p in pids) and time.monotonic() < t_end:
            time.sleep(0.01)

    # sweeps -----------------------------------------------------------------------------------
    def run(self, tasks: Sequence[Task], label: str = "sweep") -> list[Result]:
        """Every task on the workers; results in the tasks' order. Tasks start in the given order (put
        the long ones first). A failing task becomes a Result with ``error``; Ctrl-C stops everything."""
        from distributed import as_completed, wait

        if self.client is None:
            raise RuntimeError("the engine is not started (use it as a context manager)")
        tasks = list(tasks)
        results: list[Result | None] = [None] * len(tasks)
        progress = Progress(len(tasks), label, enabled=self.progress)
        token = f"{os.getpid()}-{time.monotonic_ns()}"
        futures, index = [], {}
        try:
            for i, t in enumerate(tasks):
                fut = self.client.submit(_call, t.fn, t.params, key=f"{label.replace(' ', '_')}-{i}-{token}",
                                         pure=False, priority=len(tasks) - i)
                futures.append(fut)
                index[fut.key] = i
            done = failed = 0
            progress.update(0, 0)
            for fut in as_completed(futures):
                i = index[fut.key]
                results[i] = r = self._result(fut, i, tasks[i])
                done += 1
                if r.error is not None and not r.error.startswith(KILLED_WORKER):
                    failed += 1
                    progress.note(f"{label}: cell {i} {tasks[i].label} {tasks[i].params} failed: {r.error}")
                progress.update(done, failed)
                fut.release()
            # A worker that dies (a cell crashing in native code) may take other cells with it: one it had queued,
            # or one whose result it still held. Each cell lost that way runs once more, alone, so a good cell
            # gives its result and the one that kills its worker is reported.
            for i in [i for i, r in enumerate(results) if r.error is not None and r.error.startswith(KILLED_WORKER)]:
                t = tasks[i]
                fut = self.client.submit(_call, t.fn, t.params, key=f"{label.replace(' ', '_')}-{i}-{token}-alone",
                                         pure=False)
                futures.append(fut)
                wait([fut])
                results[i] = r = self._result(fut, i, t)
                fut.release()
                if r.error is not None:
                    failed += 1
                    progress.note(f"{label}: cell {i} {t.label} {t.params} failed: {r.error} (run alone as well)")
                progress.update(done, failed)
        except BaseException:
            self.client.cancel(futures, force=True)
            if isinstance(sys.exc_info()[1], KeyboardInterrupt):
                self.close(abort=True)
            raise
        return results

    @staticmethod
    def _result(fut, i: int, t: Task) -> Result:
        r = Result(index=i, params=t.params, label=t.label)
        if fut.status == "finished":
            _ok, r.value, r.error, r.traceback, r.wall_s, r.cpu_s, r.worker_pid = fut.result()
        else:  # the engine's failure (the worker died: KilledWorker; cancelled), not the cell's
            try:
                exc = fut.exception()
            except Exception as cancelled:  # noqa: BLE001 - a cancelled future raises here
                exc = cancelled
            r.error = f"{type(exc).__name__}: {exc}"
        return r


def run(fn: Callable, cells: Iterable[dict], workers: int | None = None, address: str | None = None,
        setup: Iterable[str] = (WARM_UP,), label: str = "sweep", progress: bool = True) -> list[Result]:
    """``fn(**cell)`` for every cell on a fresh engine; results in the cells' order."""
    tasks = [Task(fn, dict(c)) for c in cells]
    with Engine(workers, address, setup=setup, progress=progress) as eng:
        return eng.run(tasks, label)


def failures(results: Iterable[Result]) -> list[dict]:
    """The failed cells with their parameters (JSON-ready)."""
    return [{"index": r.index, "label": r.label, "params": r.params, "error": r.error} for r in results if not r.ok]


# ---------------------------------------------------------------------------------------------
# the engine's own numbers
def _pss_mb(pids: Iterable[int]) -> float:
    kb = 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/smaps_rollup") as f:
                kb += sum(int(line.split()[1]) for line in f if line.startswith("Pss:"))
        except OSError:
            pass
    return kb / 1024


def measure_overhead(workers: int | None = None, address: str | None = None, tasks: int = OVERHEAD_TASKS,
                     round_trips: int = OVERHEAD_ROUND_TRIPS) -> dict:
    """Start-up, per-task overhead (no-op tasks in flight) and one task's round trip, and (local) the
    memory of the driver and its workers before and after the stack is loaded."""
    t0 = time.monotonic()
    eng = Engine(workers, address, progress=False).start()
    try:
        c = eng.client
        startup = time.monotonic() - t0
        pids = [os.getpid(), *sorted(eng._pids)]
        idle_mb = _pss_mb(pids)
        c.gather([c.submit(_noop, i, pure=False) for i in range(eng.n_workers * 4)])
        t = time.monotonic()
        for i in range(round_trips):
            c.submit(_noop, i, pure=False).result()
        round_trip = (time.monotonic() - t) / round_trips
        t = time.monotonic()
        c.gather([c.submit(_noop, {"cell": i}, pure=False) for i in range(tasks)])
        per_task = (time.monotonic() - t) / tasks
        t = time.monotonic()
        c.run(_resolve(WARM_UP))
        warm = time.monotonic() - t
        loaded_mb = _pss_mb(pids)
    except BaseException:
        eng.close(abort=True)
        raise
    t = time.monotonic()
    eng.close()
    import distributed

    out = {"engine": f"{ENGINE} {distributed.__version__}", "workers": eng.n_workers, "startup_s": round(startup, 2),
           "per_task_ms": round(per_task * 1e3, 2), "round_trip_ms": round(round_trip * 1e3, 2),
           "warm_up_s": round(warm, 2), "shutdown_s": round(time.monotonic() - t, 2)}
    if address is None:
        out |= {"memory_idle_pss_mb": round(idle_mb), "memory_loaded_pss_mb": round(loaded_mb)}
    return out


# ---------------------------------------------------------------------------------------------
# bruce sweep FILE.yaml: a grid of `bruce scenario` options
TABLE = "sweep.csv"
SUMMARY_MD = "summary.md"
SUMMARY_JSON = "summary.json"
NOT_IN_A_SWEEP = {"graph", "inproc", "out", "title", "help"}  # sweeps run in-process; the table is the output


def _scenario_parser():
    from .cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices["scenario"]


def _options_argv(options: dict, sp) -> list[str]:
    """`bruce scenario` options (dashes or underscores) as its command line."""
    actions = {s.lstrip("-"): a for a in sp._actions for s in a.option_strings if s.startswith("--")}
    argv = []
    for key, value in options.items():
        name = str(key).replace("_", "-")
        if name in NOT_IN_A_SWEEP or name not in actions:
            raise ValueError(f"{key!r} is not a `bruce scenario` option for a sweep (options: "
                             f"{', '.join(sorted(n for n in actions if n not in NOT_IN_A_SWEEP))})")
        act = actions[name]
        if act.nargs == 0:  # a flag (--stand-only)
            if value:
                argv.append(f"--{name}")
            continue
        if isinstance(value, bool) and act.choices and set(act.choices) == {"on", "off"}:
            value = "on" if value else "off"  # YAML reads on/off as booleans
        for v in (value if isinstance(value, list) else [value]):
            argv += [f"--{name}", str(v)]
    return argv


def scenario_from_options(options: dict):
    """The Scenario that `bruce scenario` builds from these options (its defaults for the others)."""
    from . import scenario as scn

    sp = _scenario_parser()
    argv = _options_argv(options, sp)
    try:
        a = sp.parse_args([*argv, "--out", os.devnull])
    except SystemExit as exc:
        raise ValueError(f"bad `bruce scenario` options {options}: {' '.join(argv)}") from exc
    return scn.Scenario(duration=a.duration, commands=scn.parse_cmd(a.cmd), pushes=[scn.parse_push(p) for p in a.push],
                        walk_at=None if a.stand_only else a.walk_at, stand_at=a.stand_at, damp_at=a.damp_at,
                        terrain=a.terrain, terrain_height=a.terrain_height, slope_deg=a.slope, friction=a.friction,
                        mass_scale=a.mass_scale, sensor_noise=a.sensor_noise == "on", solver=a.solver, seed=a.seed,
                        sim_model_file=a.sim_model or "", model_file=a.model or "")


# the metrics of the table (timing-dependent ones left out but the cell's wall time)
ROW_METRICS = ("fell", "steps", "distance_x_m", "distance_y_m", "mean_vx", "mean_vy", "mean_wz", "vel_error_mps",
               "yaw_rate_error_max", "max_tilt_deg", "min_step_duration_s", "max_step_duration_s", "qp_failures",
               "est_orientation_err_deg_max", "est_vel_err_rms_mps", "est_com_err_m_max", "terrain_moved_m", "wall_s")


def scenario_cell(options: dict) -> dict:
    """One `bruce scenario` run in-process (a sweep cell): its metrics as a flat row."""
    from .scenario import metrics, run_inproc

    sc = scenario_from_options(options)
    m = metrics(sc, run_inproc(sc))
    v = m["mean_velocity"] or [None, None, None]
    row = {"fell": m["fell"], "steps": m["steps"], "distance_x_m": m["distance_m"][0],
           "distance_y_m": m["distance_m"][1], "mean_vx": v[0], "mean_vy": v[1], "mean_wz": v[2]}
    row |= {k: m[k] for k in ROW_METRICS if k not in row}
    return row


def load_grid(path: Path) -> tuple[list[str], list[dict]]:
    """A sweep file: ``base`` (options of every cell), ``grid`` (option: list of values; every
    combination, in the file's order) and/or ``cells`` (a list of option maps, each on top of base).
    Returns the varied option names and the cells' options."""
    import yaml

    doc = yaml.safe_load(Path(path).read_text()) or {}
    unknown = set(doc) - {"base", "grid", "cells"}
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)} (base, grid, cells)")
    base = dict(doc.get("base") or {})
    grid = {k: (v if isinstance(v, list) else [v]) for k, v in (doc.get("grid") or {}).items()}
    cells = [{**base, **dict(zip(grid, combo))} for combo in itertools.product(*grid.values())] if grid else []
    extra = doc.get("cells") or []
    cells += [{**base, **dict(c)} for c in extra]
    if not cells:
        raise ValueError(f"{path}: no cells (give a grid or cells)")
    varied = list(grid)
    for c in extra:
        varied += [k for k in c if k not in varied]
    return varied, cells


def _cell_text(v) -> str:
    return json.dumps(v) if isinstance(v, (list, dict)) else str(v)


def _mean(values) -> float | None:
    vals = [float(v) for v in values if v is not None]
    return sum(vals) / len(vals) if vals else None


def summarize(varied: list[str], cells: list[dict], results: list[Result], wall_s: float, workers: int) -> dict:
    ok = [r for r in results if r.ok]
    summary = {"cells": len(results), "failed": len(results) - len(ok), "fell": sum(bool(r.value["fell"]) for r in ok),
               "wall_s": round(wall_s, 1), "workers": workers, "cell_wall_s": round(sum(r.wall_s for r in results), 1),
               "failures": [{"cell": r.index, "options": c, "error": r.error}
                            for c, r in zip(cells, results) if not r.ok], "by_option": {}}
    for key in varied:
        groups: dict[str, list[Result]] = {}
        for c, r in zip(cells, results):
            groups.setdefault(_cell_text(c.get(key)), []).append(r)
        summary["by_option"][key] = {
            val: {"cells": len(rs), "failed": sum(not r.ok for r in rs),
                  "fell": sum(bool(r.value["fell"]) for r in rs if r.ok),
                  "vel_error_mps_mean": _mean(r.value["vel_error_mps"] for r in rs if r.ok),
                  "max_tilt_deg_mean": _mean(r.value["max_tilt_deg"] for r in rs if r.ok)}
            for val, rs in groups.items()}
    return summary


def summary_markdown(summary: dict, source: str) -> str:
    def num(v, fmt):
        return "-" if v is None else format(v, fmt)

    lines = [f"# bruce sweep {source}", "",
             f"{summary['cells']} cells, {summary['fell']} fell, {summary['failed']} failed; "
             f"{summary['wall_s']} s wall on {summary['workers']} worker(s) ({summary['cell_wall_s']} s of cells).", ""]
    for key, groups in summary["by_option"].items():
        lines += [f"| {key} | cells | fell | failed | mean velocity error [m/s] | mean max tilt [deg] |",
                  "|---|---|---|---|---|---|"]
        for val, g in groups.items():
            lines.append(f"| {val} | {g['cells']} | {g['fell']} | {g['failed']} | "
                         f"{num(g['vel_error_mps_mean'], '.3f')} | {num(g['max_tilt_deg_mean'], '.1f')} |")
        lines.append("")
    for f in summary["failures"]:
        lines.append(f"- cell {f['cell']} {f['options']}: {f['error']}")
    return "\n".join(lines).rstrip() + "\n"


def write_table(path: Path, varied: list[str], cells: list[dict], results: list[Result]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["cell", *varied, *ROW_METRICS, "error"])
        for c, r in zip(cells, results):
            vals = r.value or {}
            w.writerow([r.index, *(_cell_text(c.get(k, "")) for k in varied),
                        *("" if vals.get(k) is None else vals[k] for k in ROW_METRICS), r.error or ""])


def sweep_main(argv: Sequence[str] | None = None) -> int:
    """``bruce sweep FILE.yaml [--workers N | --address A] [--out DIR]``; ``bruce sweep --overhead``."""
    ap = argparse.ArgumentParser(prog="bruce sweep", description="a grid of `bruce scenario` options, in-process, "
                                 "on local workers or a cluster -> DIR/sweep.csv and DIR/summary.md")
    ap.add_argument("file", type=Path, nargs="?", help="YAML: base (options of every cell), grid (option: [values]), "
                    "cells (a list of option maps); options as `bruce scenario` names them")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default: the cores)")
    ap.add_argument("--address", default=None, help="run on a running Dask cluster: tcp://HOST:8786")
    ap.add_argument("--out", type=Path, default=None, help="output directory (default: runs/sweep/FILE's name)")
    ap.add_argument("--overhead", action="store_true", help="measure the engine instead (start-up, per-task "
                    "overhead, memory) and print it as JSON")
    args = ap.parse_args(argv)
    if args.workers is not None and args.address is not None:
        ap.error("--workers and --address exclude each other")
    try:
        if args.overhead:
            print(json.dumps(measure_overhead(args.workers, args.address), indent=2))
            return 0
        if args.file is None:
            ap.error("give a sweep FILE.yaml (or --overhead)")
        varied, cells = load_grid(args.file)
        for i, c in enumerate(cells):  # every cell's options checked before anything starts
            try:
                scenario_from_options(c)
            except ValueError as exc:
                print(f"bruce sweep: {args.file}: cell {i}: {exc}", file=sys.stderr)
                return 2
        out = args.out or Path("runs/sweep") / args.file.stem
        out.mkdir(parents=True, exist_ok=True)
        t0 = time.monotonic()
        tasks = [Task(scenario_cell, {"options": c}, label=f"cell {i}") for i, c in enumerate(cells)]
        print(f"bruce sweep {args.file}: {len(cells)} cells over {', '.join(varied) or 'nothing'}, "
              f"{'on ' + args.address if args.address else f'{args.workers or default_workers()} local workers'}",
              flush=True)
        with Engine(args.workers, args.address, setup=(WARM_UP,)) as eng:
            results = eng.run(tasks, label="bruce sweep")
            workers = eng.n_workers
        summary = summarize(varied, cells, results, time.monotonic() - t0, workers)
        write_table(out / TABLE, varied, cells, results)
        (out / SUMMARY_JSON).write_text(json.dumps(summary, indent=2, default=str))
        md = summary_markdown(summary, str(args.file))
        (out / SUMMARY_MD).write_text(md)
        print(md + f"-> {out / TABLE}, {out / SUMMARY_MD}")
        return 1 if summary["failed"] else 0
    except KeyboardInterrupt:
        print("bruce sweep: interrupted; the workers are stopped", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    raise SystemExit(sweep_main())
