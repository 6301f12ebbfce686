"""Shared fixtures: every ROS graph a test starts gets its own ROS_DOMAIN_ID, on loopback."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ROOT / "params"


def control_period() -> float:
    """The graph's control period [s] (params/common.yaml's control_rate_hz)."""
    from bruce_common.params import COMMON_FILE, load_params_file

    return 1.0 / float(load_params_file(PARAMS / COMMON_FILE, "/**")["control_rate_hz"])
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; chosen when mujoco is first imported
DOMAIN_RANGE = 100  # ROS_DOMAIN_ID 1-100: the range whose ports stay below Linux's ephemeral ports (0 left free)
_domains = itertools.count((os.getpid() % 20) * 5)  # distinct per test run and test


def pytest_sessionstart(session):
    """Shared-memory files of Fast DDS processes killed in earlier runs go first (the suite's own killed graphs
    leave some behind)."""
    from bruce_common.rosenv import clean_stale_shm

    clean_stale_shm()


@pytest.fixture
def ros_domain(monkeypatch):
    domain = next(_domains) % DOMAIN_RANGE + 1
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return domain


@pytest.fixture
def rclpy_node(ros_domain):
    """An initialised rclpy context in the test's own domain, and a node in it."""
    import rclpy
    from rclpy.node import Node

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node("test_probe", context=ctx)
    yield node
    node.destroy_node()
    rclpy.shutdown(context=ctx)


def spin_until(node, predicate, timeout: float) -> bool:
    """Spin ``node`` until ``predicate()`` holds or ``timeout`` seconds pass."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    t_end = time.monotonic() + timeout
    try:
        while time.monotonic() < t_end:
            if predicate():
                return True
            ex.spin_once(timeout_sec=0.02)
        return predicate()
    finally:
        ex.remove_node(node)
        del rclpy


class NodeProcess:
    """A node started as a real process (python -m module --ros-args ...)."""

    def __init__(self, module: str, params_file: Path | None, *ros_args: str):
        cmd = [sys.executable, "-u", "-m", module, "--ros-args"]
        if params_file:
            cmd += ["--params-file", str(params_file)]
            common = Path(params_file).parent / "common.yaml"  # the graph-wide values, as a launch passes them
            if common.exists():
                cmd += ["--params-file", str(common)]
        cmd += list(ros_args)
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     env=dict(os.environ))

    def stop(self, timeout: float = 10.0) -> tuple[int, str]:
        import signal

        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate(timeout=5)
            return -9, out
        return self.proc.returncode, out


@pytest.fixture
def node_process(ros_domain):
    started = []

    def start(module, params_file=None, *ros_args):
        p = NodeProcess(module, params_file, *ros_args)
        started.append(p)
        return p

    yield start
    for p in started:
        p.stop(timeout=5)
