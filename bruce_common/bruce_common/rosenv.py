"""Environment defaults of every entry point (no rclpy import).

DDS discovery stays on this machine unless the user opts in explicitly with a true value
of ``BRUCE_NETWORK_DISCOVERY`` (1, true, yes, on; any case) for a robot on a real network.
Any other value (0, false, no, empty, a typo) keeps ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.
A range the user set explicitly to something else than LOCALHOST is respected, with a
warning on stderr, never silently replaced. ``scripts/env.sh`` applies the same rule.
"""

from __future__ import annotations

import fcntl
import os
import sys
from pathlib import Path
from typing import MutableMapping

NETWORK_OPT_IN = "BRUCE_NETWORK_DISCOVERY"
DISCOVERY_RANGE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
LOCAL_RANGE = "LOCALHOST"
TRUE_VALUES = frozenset({"1", "true", "yes", "on"})
FALSE_VALUES = frozenset({"", "0", "false", "no", "off"})
_warned: set[tuple[str, str]] = set()  # each warning once per process


def network_opt_in(env: MutableMapping[str, str] | None = None) -> bool:
    """True only for an explicit true value of BRUCE_NETWORK_DISCOVERY."""
    env = os.environ if env is None else env
    return env.get(NETWORK_OPT_IN, "").lower() in TRUE_VALUES


def _warn_once(key: tuple[str, str], text: str) -> None:
    if key not in _warned:
        _warned.add(key)
        print(f"bruce: warning: {text}", file=sys.stderr, flush=True)


def apply_ros_env_defaults(env: MutableMapping[str, str] | None = None) -> MutableMapping[str, str]:
    env = os.environ if env is None else env
    opt_in = env.get(NETWORK_OPT_IN, "")
    if not network_opt_in(env):
        if opt_in.lower() not in FALSE_VALUES:
            _warn_once((NETWORK_OPT_IN, opt_in),
                       f"{NETWORK_OPT_IN}={opt_in!r} is not a true value (1, true, yes, on): "
                       "discovery stays on this machine")
        current = env.get(DISCOVERY_RANGE, "")
        if current == "" or current.upper() == LOCAL_RANGE:
            env[DISCOVERY_RANGE] = LOCAL_RANGE
        else:
            _warn_once((DISCOVERY_RANGE, current),
                       f"{DISCOVERY_RANGE}={current} set in the environment is respected although "
                       f"{NETWORK_OPT_IN} is not set to a true value: DDS discovery may leave this machine")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    return env


SHM_DIR = Path("/dev/shm")
SHM_PREFIX = "fastrtps_"  # Fast DDS's shared-memory segments and ports: NAME, NAME_el (its lock), sem.NAME_mutex
SHM_LOCK_SUFFIX = "_el"


def clean_stale_shm(shm_dir: Path = SHM_DIR) -> int:
    """Remove the shared-memory files that Fast DDS processes killed without a clean exit left behind (what
    Fast DDS's ``fastdds shm clean`` does): a segment or port whose lock file ``NAME_el`` no live process holds
    (an exclusive ``flock`` on it succeeds) goes, with its lock file and its ``sem.NAME_mutex``. Files in use are
    never touched. Returns the number of files removed. Without it, files accumulate over killed runs (451 files,
    39 MB here once, after many killed test graphs)."""
    removed = 0
    try:
        names = os.listdir(shm_dir)
    except OSError:
        return 0
    for lock_name in names:
        if not (lock_name.startswith(SHM_PREFIX) and lock_name.endswith(SHM_LOCK_SUFFIX)):
            continue
        base = lock_name[:-len(SHM_LOCK_SUFFIX)]
        try:
            fd = os.open(shm_dir / lock_name, os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # held (shared) by every live user of the file
        except OSError:
            os.close(fd)
            continue
        try:  # remove while holding the lock, the lock file last
            for name in (base, f"sem.{base}_mutex", lock_name):
                try:
                    os.unlink(shm_dir / name)
                    removed += 1
                except FileNotFoundError:
                    pass
                except OSError:
                    break
        finally:
            os.close(fd)
    return removed


def to_ros_time(t: float):
    """Seconds -> builtin_interfaces/Time (imported lazily)."""
    from builtin_interfaces.msg import Time

    sec, nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def from_ros_time(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9
