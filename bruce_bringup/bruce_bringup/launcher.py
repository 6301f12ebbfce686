"""A thin process launcher (there is no `ros2 launch` here).

Every node runs as its own process with prefixed, coloured logs. Shutdown is
ordered (the order given: controllers first, drivers last), each process gets
SIGINT, then SIGTERM, then SIGKILL, each after a bounded wait. If any node
dies, ``wait()`` returns so the caller can stop everything safely.

SIGTERM (a supervisor, ``docker stop``) and SIGHUP (the terminal closed) to the
process running the Launcher are turned into KeyboardInterrupt while it runs,
so they stop every node in order exactly like Ctrl-C; a signal arriving during
``shutdown()`` does not interrupt it. Each node also gets SIGTERM (its orderly
stop) from the kernel if the launcher dies without a shutdown (SIGKILL, a
crash): Linux ``PR_SET_PDEATHSIG``, set in the child before exec. The kernel
sends it when the thread that started the node exits, so call ``start()`` from
the thread that lives as long as the launch (the main thread).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from bruce_common.params import COMMON_FILE, default_params_dir
from bruce_common.rosenv import apply_ros_env_defaults, clean_stale_shm

COLOURS = ("\033[36m", "\033[33m", "\033[35m", "\033[32m", "\033[34m", "\033[31m")
RESET = "\033[0m"
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)  # stop every node in order, like SIGINT
PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
PARENT_DEATH_SIGNAL = signal.SIGTERM  # what a node gets when the launcher dies: its orderly stop
ORPHAN_EXIT_CODE = 126  # a child whose launcher died before it could ask for the parent-death signal
SIGINT_WAIT_S, SIGTERM_WAIT_S, SIGKILL_WAIT_S = 3.0, 2.0, 2.0  # shutdown escalation, per node
PUMP_JOIN_S = 1.0


def _load_prctl():
    """libc's prctl, resolved once in the parent (the child only calls it between fork and exec)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        prctl = libc.prctl
    except (OSError, AttributeError):
        return None
    prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong]
    prctl.restype = ctypes.c_int
    return prctl


_PRCTL = _load_prctl()


def _die_with_parent(parent_pid: int):
    """A ``preexec_fn``: the child gets PARENT_DEATH_SIGNAL when its launcher dies. If the launcher
    died before prctl ran (the child already belongs to another parent), no signal will ever come:
    exit instead of running orphaned."""
    def preexec() -> None:
        if _PRCTL is None:
            return
        _PRCTL(PR_SET_PDEATHSIG, int(PARENT_DEATH_SIGNAL), 0, 0, 0)
        if os.getppid() != parent_pid:
            os._exit(ORPHAN_EXIT_CODE)
    return preexec


@dataclass
class NodeSpec:
    name: str  # process label (and the params file stem)
    module: str  # python -m <module>
    params_file: Path | None = None
    ros_args: list[str] = field(default_factory=list)  # extra -p / -r arguments
    use_sim_time: bool = False
    argv: list[str] | None = None  # a plain (non-ROS) process: python -u -m module *argv
    more_params_files: list[Path] = field(default_factory=list)  # a container's other nodes' files
    env: dict = field(default_factory=dict)  # this process's environment on top of the launcher's

    def command(self) -> list[str]:
        if self.argv is not None:
            return [sys.executable, "-u", "-m", self.module, *self.argv]
        cmd = [sys.executable, "-u", "-m", self.module, "--ros-args"]
        if self.params_file is not None:
            for f in [self.params_file, *self.more_params_files]:
                cmd += ["--params-file", str(f)]
            # the graph-wide values (control rate), after the nodes' files: rcl merges the "/**" sections
            # in the order the node names first appear, so a wildcard "-p key:=value" still overrides both
            common = Path(self.params_file).parent / COMMON_FILE
            if common.exists():
                cmd += ["--params-file", str(common)]
        if self.use_sim_time:
            cmd += ["-p", "use_sim_time:=true"]
        return cmd + self.ros_args


def node_spec(name: str, module: str, params_dir: Path | None = None, **kw) -> NodeSpec:
    params_dir = Path(params_dir) if params_dir else default_params_dir()
    return NodeSpec(name, module, params_dir / f"{name}.yaml", **kw)


class Launcher:
    def __init__(self, specs: list[NodeSpec], env: dict | None = None, log_dir: Path | None = None,
                 quiet: bool = False):
        self.specs = specs
        self.env = apply_ros_env_defaults(dict(os.environ if env is None else env))
        self.log_dir = log_dir
        self.quiet = quiet
        self.procs: dict[str, subprocess.Popen] = {}
        self._threads: list[threading.Thread] = []
        self.colour = sys.stdout.isatty()
        self.stop_signal: int | None = None  # the TERM/HUP that ended the launch, if any
        self._saved_handlers: dict[int, object] = {}
        self._stopping = False

    def start(self) -> None:
        """Start every node; on any error (or a signal) while starting, stop the ones started."""
        if self.log_dir:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        if self.env.get("RMW_IMPLEMENTATION") == "rmw_fastrtps_cpp":
            removed = clean_stale_shm()  # what killed Fast DDS processes left in /dev/shm
            if removed and not self.quiet:
                print(f"[launch] removed {removed} stale Fast DDS shared-memory files from /dev/shm", flush=True)
        self._install_handlers(STOP_SIGNALS)
        try:
            # robot side first (the end of the list), controllers last; stopped in the reverse order
            for i, spec in reversed(list(enumerate(self.specs))):
                proc = subprocess.Popen(spec.command(), env={**self.env, **spec.env}, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True,
                                        bufsize=1, start_new_session=True, preexec_fn=_die_with_parent(os.getpid()))
                self.procs[spec.name] = proc
                t = threading.Thread(target=self._pump, args=(spec.name, proc, COLOURS[i % len(COLOURS)]),
                                     daemon=True)
                t.start()
                self._threads.append(t)
        except BaseException:
            self.shutdown()
            raise

    def _install_handlers(self, signals) -> None:
        if threading.current_thread() is not threading.main_thread():
            return  # Python handles signals on the main thread only (the parent-death signal still works)
        for sig in signals:
            if sig not in self._saved_handlers:
                self._saved_handlers[sig] = signal.signal(sig, self._on_signal)

    def _restore_handlers(self) -> None:
        for sig, previous in self._saved_handlers.items():
            if signal.getsignal(sig) == self._on_signal:
                signal.signal(sig, signal.SIG_DFL if previous is None else previous)
        self._saved_handlers.clear()

    def _on_signal(self, signum: int, _frame) -> None:
        if self._stopping:  # the ordered shutdown is already running: let it finish
            try:  # os.write: print() is not reentrant and the main thread may be printing
                os.write(sys.stderr.fileno(), f"launcher: {signal.Signals(signum).name} during shutdown: "
                         "still stopping every node in order\n".encode())
            except (OSError, ValueError):
                pass
            return
        self.stop_signal = signum
        raise KeyboardInterrupt(signal.Signals(signum).name)

    def _pump(self, name: str, proc: subprocess.Popen, colour: str) -> None:
        log = open(self.log_dir / f"{name}.log", "w") if self.log_dir else None
        prefix = f"{colour}[{name}]{RESET} " if self.colour else f"[{name}] "
        echo = not self.quiet
        for line in proc.stdout:  # always drained: a node blocked on a full pipe could not stop
            if log:
                log.write(line)
                log.flush()
            if echo:
                try:
                    sys.stdout.write(prefix + line)
                    sys.stdout.flush()
                except (OSError, ValueError):  # the terminal is gone (SIGHUP): keep the log only
                    echo = False
        if log:
            log.close()

    def dead(self) -> list[str]:
        return [n for n, p in self.procs.items() if p.poll() is not None]

    def wait(self, timeout: float | None = None, poll: float = 0.1) -> list[str]:
        """Until a node exits or ``timeout`` passes; returns the names of exited nodes."""
        t_end = None if timeout is None else time.monotonic() + timeout
        while True:
            dead = self.dead()
            if dead or (t_end is not None and time.monotonic() >= t_end):
                return dead
            time.sleep(poll)

    def shutdown(self, grace: float = SIGINT_WAIT_S) -> dict[str, int]:
        """Stop in the order of ``specs``; returns exit codes. SIGINT/SIGTERM/SIGHUP arriving
        meanwhile do not interrupt it (every node would not be stopped otherwise)."""
        self._stopping = True
        self._install_handlers((signal.SIGINT, *STOP_SIGNALS))
        try:
            codes = {}
            for spec in self.specs:
                proc = self.procs.get(spec.name)
                if proc is None:
                    continue
                for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, SIGTERM_WAIT_S),
                                  (signal.SIGKILL, SIGKILL_WAIT_S)):
                    if proc.poll() is not None:
                        break
                    try:
                        os.killpg(proc.pid, sig)
                    except ProcessLookupError:
                        break
                    try:
                        proc.wait(timeout=wait)
                    except subprocess.TimeoutExpired:
                        continue
                codes[spec.name] = proc.returncode
            for t in self._threads:
                t.join(timeout=PUMP_JOIN_S)
            return codes
        finally:
            self._restore_handlers()
            self._stopping = False

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.shutdown()
