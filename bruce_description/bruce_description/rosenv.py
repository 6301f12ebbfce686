"""Environment defaults of every entry point (no rclpy import).

DDS discovery stays on this machine unless the user opts in explicitly with a true value
of ``BRUCE_NETWORK_DISCOVERY`` (1, true, yes, on; any case) for a robot on a real network.
Any other value (0, false, no, empty, a typo) keeps ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.
A range the user set explicitly to something else than LOCALHOST is respected, with a
warning on stderr, never silently replaced. ``scripts/env.sh`` applies the same rule.
"""

from __future__ import annotations

import os
import sys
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


def to_ros_time(t: float):
    """Seconds -> builtin_interfaces/Time (imported lazily)."""
    from builtin_interfaces.msg import Time

    sec, nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def from_ros_time(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9
