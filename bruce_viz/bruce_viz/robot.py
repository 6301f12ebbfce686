"""The robot_state_publisher's arithmetic, without ROS: a URDF's joint tree, and the parent -> child
transform of every joint from Pinocchio's forward kinematics (movable joints) or the URDF (fixed ones).

Pinocchio's model is built from the URDF with a fixed base (base_link is its universe frame): its frame
placements are then the links' poses in base_link, and the transform of a joint is the pose of its child
link in its parent link. Joints are matched by name (Pinocchio's URDF parser orders them its own way).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bruce_description import generate


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    type: str
    parent: str
    child: str


def urdf_text(urdf_file: str | Path = "") -> str:
    """The URDF to publish: ``urdf_file``, else the committed file, else the generator's output (the same
    text: a test keeps them equal)."""
    if urdf_file:
        return Path(urdf_file).read_text()
    if generate.URDF_PATH.exists():
        return generate.URDF_PATH.read_text()
    return generate.generate_urdf()


def parse_joints(text: str) -> tuple[str, list[UrdfJoint]]:
    """(root link, joints in the file's order)."""
    root = ET.fromstring(text)
    joints = [UrdfJoint(j.get("name"), j.get("type"), j.find("parent").get("link"), j.find("child").get("link"))
              for j in root.findall("joint")]
    links = [e.get("name") for e in root.findall("link")]
    roots = sorted(set(links) - {j.child for j in joints})
    if len(roots) != 1:
        raise ValueError(f"the URDF has {len(roots)} root links ({roots}): one expected")
    return roots[0], joints


def quat_xyzw(rot: np.ndarray) -> tuple[float, float, float, float]:
    """A rotation matrix as a unit quaternion (x, y, z, w), w >= 0."""
    import pinocchio as pin

    q = pin.Quaternion(np.asarray(rot, dtype=float))
    q.normalize()
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    return (-x, -y, -z, -w) if w < 0 else (x, y, z, w)


class KinematicTree:
    """Transforms of a URDF's joints: ``movable_poses`` (per movable joint, from the joint angles) and
    ``fixed_transforms``; a pose is (x, y, z, qx, qy, qz, qw) of the child link in the parent link."""

    def __init__(self, text: str):
        import pinocchio as pin

        self._pin = pin
        self.root, joints = parse_joints(text)
        self.model = m = pin.buildModelFromXML(text)
        self.data = m.createData()
        self.movable = [j for j in joints if j.type != "fixed"]
        self.fixed = [j for j in joints if j.type == "fixed"]
        self.joint_names = tuple(j.name for j in self.movable)
        for j in self.movable:
            if not m.existJointName(j.name) or m.joints[m.getJointId(j.name)].nq != 1:
                raise ValueError(f"joint {j.name}: only one-degree-of-freedom joints are supported")
        self._ids = [m.getJointId(j.name) for j in self.movable]
        self._q_index = np.array([m.joints[i].idx_q for i in self._ids])
        self._frame = {name: m.getFrameId(name, pin.FrameType.BODY) for j in joints
                       for name in (j.parent, j.child) if name != self.root}
        # a joint whose parent link is its parent joint's body and whose child link is its own body (every joint
        # of a chain of movable joints) is Pinocchio's liMi; any other needs the links' frame placements
        self._direct = all(self._on_joint(j.parent, m.parents[i]) and self._on_joint(j.child, i)
                           for j, i in zip(self.movable, self._ids))
        self.q = pin.neutral(m)

    def _on_joint(self, link: str, joint_id: int) -> bool:
        if link == self.root:
            return joint_id == 0
        f = self.model.frames[self._frame[link]]
        return f.parentJoint == joint_id and f.placement.isIdentity(1e-12)

    def _pose(self, link: str):
        if link == self.root:
            return self._pin.SE3.Identity()
        return self.data.oMf[self._frame[link]]

    def movable_poses(self, positions) -> list[np.ndarray]:
        """``positions``: the movable joints' angles in ``joint_names`` order."""
        pin = self._pin
        self.q[self._q_index] = positions
        if self._direct:
            pin.forwardKinematics(self.model, self.data, self.q)
            return [pin.SE3ToXYZQUAT(self.data.liMi[i]) for i in self._ids]
        pin.framesForwardKinematics(self.model, self.data, self.q)
        return [pin.SE3ToXYZQUAT(self._pose(j.parent).actInv(self._pose(j.child))) for j in self.movable]

    def movable_transforms(self, positions) -> list[tuple[str, str, np.ndarray, tuple]]:
        return [(j.parent, j.child, p[:3].copy(), tuple(float(v) for v in p[3:]))
                for j, p in zip(self.movable, self.movable_poses(positions))]

    def fixed_transforms(self) -> list[tuple[str, str, np.ndarray, tuple]]:
        self._pin.framesForwardKinematics(self.model, self.data, self._pin.neutral(self.model))
        out = []
        for j in self.fixed:
            m = self._pose(j.parent).actInv(self._pose(j.child))
            out.append((j.parent, j.child, np.array(m.translation), quat_xyzw(m.rotation)))
        return out
