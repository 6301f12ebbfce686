"""BRUCE_NETWORK_DISCOVERY: only an explicit true value opts in to network discovery; anything
else keeps ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, and a range the user set to something else
is respected with a warning, never silently replaced. The same rule in rosenv.py and env.sh."""

import os
import subprocess

import pytest

from bruce_common import rosenv

from .conftest import ROOT

RANGE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
OPT_IN = "BRUCE_NETWORK_DISCOVERY"
TRUE = ["1", "true", "TRUE", "True", "yes", "YES", "on", "On"]
FALSE = ["0", "false", "FALSE", "no", "No", "off", "OFF", ""]
UNKNOWN = ["2", "maybe", "y"]
UNSET = None
ENV_SH_TIMEOUT_S = 10.0

# (opt-in value, range set by the user, expected range, warning expected)
CASES = (
    [(UNSET, UNSET, "LOCALHOST", False), (UNSET, "LOCALHOST", "LOCALHOST", False),
     (UNSET, "localhost", "LOCALHOST", False), (UNSET, "SUBNET", "SUBNET", True),
     (UNSET, "SYSTEM_DEFAULT", "SYSTEM_DEFAULT", True), (UNSET, "OFF", "OFF", True)]
    + [(v, UNSET, "LOCALHOST", False) for v in FALSE]
    + [(v, "SUBNET", "SUBNET", True) for v in FALSE]
    + [(v, UNSET, "LOCALHOST", True) for v in UNKNOWN]  # warned: not a true value
    + [(v, UNSET, UNSET, False) for v in TRUE]  # opted in: the range is left to ROS (SUBNET)
    + [(v, "SUBNET", "SUBNET", False) for v in TRUE]
    + [(v, "LOCALHOST", "LOCALHOST", False) for v in TRUE]
)
IDS = [f"opt_in={o!r}-range={r!r}" for o, r, _e, _w in CASES]


def _environ(opt_in, rng) -> dict:
    env = {}
    if opt_in is not None:
        env[OPT_IN] = opt_in
    if rng is not None:
        env[RANGE] = rng
    return env


@pytest.mark.parametrize("opt_in,rng,expected,warns", CASES, ids=IDS)
def test_apply_ros_env_defaults(opt_in, rng, expected, warns, monkeypatch, capsys):
    monkeypatch.setattr(rosenv, "_warned", set(), raising=False)
    env = rosenv.apply_ros_env_defaults(_environ(opt_in, rng))
    assert env.get(RANGE) == expected
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    err = capsys.readouterr().err
    assert ("warning" in err) == warns, err
    if warns:
        assert len(err.strip().splitlines()) == 1, err  # one line, naming what was kept
        assert (rng or opt_in) in err


def test_the_warning_is_given_once_per_process(monkeypatch, capsys):
    monkeypatch.setattr(rosenv, "_warned", set(), raising=False)
    for _ in range(3):
        rosenv.apply_ros_env_defaults({RANGE: "SUBNET"})
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.parametrize("opt_in,rng,expected,warns", CASES, ids=IDS)
def test_env_sh(opt_in, rng, expected, warns):
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": os.environ.get("HOME", "/tmp")}
    env.update(_environ(opt_in, rng))
    out = subprocess.run(["bash", "-c", 'source scripts/env.sh; echo "${ROS_AUTOMATIC_DISCOVERY_RANGE-<unset>}"'],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=ENV_SH_TIMEOUT_S)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == (expected if expected is not None else "<unset>")
    assert ("warning" in out.stderr) == warns, out.stderr


def test_clean_stale_shm_removes_only_unlocked_fast_dds_files(tmp_path):
    """A segment whose lock file nobody holds goes with its semaphore; one in use (its lock file flocked, as
    a live Fast DDS process holds it) and every other file stay."""
    import fcntl

    for base in ("fastrtps_dead0123456789ab", "fastrtps_port7411", "fastrtps_live0123456789ab"):
        for name in (base, base + "_el", f"sem.{base}_mutex"):
            (tmp_path / name).write_bytes(b"x")
    (tmp_path / "fastrtps_nolock").write_bytes(b"x")  # no lock file: not ours to judge
    (tmp_path / "other_el").write_bytes(b"x")
    fd = os.open(tmp_path / "fastrtps_live0123456789ab_el", os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH)
        assert rosenv.clean_stale_shm(tmp_path) == 6
    finally:
        os.close(fd)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fastrtps_live0123456789ab", "fastrtps_live0123456789ab_el", "fastrtps_nolock", "other_el",
        "sem.fastrtps_live0123456789ab_mutex"]
    assert rosenv.clean_stale_shm(tmp_path / "missing") == 0
