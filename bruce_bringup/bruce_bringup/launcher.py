"""A thin process launcher (there is no `ros2 launch` here).

Every node runs as its own process with prefixed, coloured logs. Shutdown is
ordered (the order given: controllers first, drivers last), each process gets
SIGINT, then SIGTERM, then SIGKILL, each after a bounded wait. If any node
dies, ``wait()`` returns so the caller can stop everything safely.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from bruce_description.params import default_params_dir
from bruce_description.rosenv import apply_ros_env_defaults

COLOURS = ("\033[36m", "\033[33m", "\033[35m", "\033[32m", "\033[34m", "\033[31m")
RESET = "\033[0m"


@dataclass
class NodeSpec:
    name: str  # process label (and the params file stem)
    module: str  # python -m <module>
    params_file: Path | None = None
    ros_args: list[str] = field(default_factory=list)  # extra -p / -r arguments
    use_sim_time: bool = False
    argv: list[str] | None = None  # a plain (non-ROS) process: python -u -m module *argv

    def command(self) -> list[str]:
        if self.argv is not None:
            return [sys.executable, "-u", "-m", self.module, *self.argv]
        cmd = [sys.executable, "-u", "-m", self.module, "--ros-args"]
        if self.params_file is not None:
            cmd += ["--params-file", str(self.params_file)]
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

    def start(self) -> None:
        if self.log_dir:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        # robot side first (the end of the list), controllers last; stopped in the reverse order
        for i, spec in reversed(list(enumerate(self.specs))):
            proc = subprocess.Popen(spec.command(), env=self.env, stdout=subprocess.PIPE,
                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True,
                                    bufsize=1, start_new_session=True)
            self.procs[spec.name] = proc
            t = threading.Thread(target=self._pump, args=(spec.name, proc, COLOURS[i % len(COLOURS)]),
                                 daemon=True)
            t.start()
            self._threads.append(t)

    def _pump(self, name: str, proc: subprocess.Popen, colour: str) -> None:
        log = open(self.log_dir / f"{name}.log", "w") if self.log_dir else None
        prefix = f"{colour}[{name}]{RESET} " if self.colour else f"[{name}] "
        for line in proc.stdout:
            if log:
                log.write(line)
                log.flush()
            if not self.quiet:
                sys.stdout.write(prefix + line)
                sys.stdout.flush()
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

    def shutdown(self, grace: float = 3.0) -> dict[str, int]:
        """Stop in the order of ``specs``; returns exit codes."""
        codes = {}
        for spec in self.specs:
            proc = self.procs.get(spec.name)
            if proc is None:
                continue
            for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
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
            t.join(timeout=1.0)
        return codes

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.shutdown()
