"""Environment defaults of every entry point (no rclpy import).

DDS discovery stays on this machine unless the user opts out explicitly with
``BRUCE_NETWORK_DISCOVERY=1`` (for a robot on a real network).
"""

from __future__ import annotations

import os
from typing import MutableMapping

NETWORK_OPT_IN = "BRUCE_NETWORK_DISCOVERY"


def apply_ros_env_defaults(env: MutableMapping[str, str] | None = None) -> MutableMapping[str, str]:
    env = os.environ if env is None else env
    if not env.get(NETWORK_OPT_IN):
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    return env


def to_ros_time(t: float):
    """Seconds -> builtin_interfaces/Time (imported lazily)."""
    from builtin_interfaces.msg import Time

    sec, nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def from_ros_time(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9
