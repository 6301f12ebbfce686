"""A message's joint arrays in the robot's joint order. No rclpy.

A sensor_msgs/JointState names its joints: any order, other joints besides. Its position, velocity and
effort arrays are each empty or as long as the names. ``JointOrder`` finds the robot's joints in the names
(once for a list of names it has seen last) and takes them from the arrays; a message without one of the
joints, or with an array of another length than its names, raises ``JointOrderError`` with the reason (the
caller rejects the message and counts it).
"""

from __future__ import annotations

import numpy as np

from .model import JOINT_NAMES


class JointOrderError(ValueError):
    """The message's joints or arrays do not give every wanted joint."""


class JointOrder:
    def __init__(self, wanted=JOINT_NAMES):
        self.wanted = tuple(wanted)
        self._names = None
        self._index: np.ndarray | None = None
        self._missing: list[str] = []

    def index(self, names) -> np.ndarray:
        """Each wanted joint's position in ``names``. A raw CDR reader hands the same list object again while the
        names do not change (bruce_common.cdr.NamedArrays): then nothing is searched."""
        if names is not self._names and (self._names is None or list(names) != list(self._names)):
            where: dict = {}
            for i, n in enumerate(names):
                where.setdefault(n, i)  # a name given twice: its first values
            self._missing = [j for j in self.wanted if j not in where]
            self._index = None if self._missing else np.array([where[j] for j in self.wanted])
        self._names = names
        if self._index is None:
            raise JointOrderError(f"joint states without the robot's joints {self._missing}")
        return self._index

    def take(self, names, *arrays) -> tuple[np.ndarray, ...]:
        """Each array (as long as the names) in the wanted order, as float arrays."""
        index = self.index(names)
        n = len(names)
        out = []
        for a in arrays:
            if len(a) != n:
                raise JointOrderError(f"joint states with {len(a)} values for {n} names")
            out.append(np.asarray(a, dtype=float)[index])
        return tuple(out)
