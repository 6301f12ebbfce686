"""Generate the BRUCE MJCF from the link table (bruce_description/data/bruce_links.csv).

The CSV (V1.6 model) gives, per link, mass, CoM, inertia about the CoM in the
link frame, and the URDF-style joint that carries it (origin xyz + fixed-axis
rpy, rotation about the child frame's z axis). This script turns it into the
one robot model of the project, ``mjcf/bruce.xml``, loaded by MuJoCo and by
Pinocchio alike. Modelling choices (documented in the README):

* Arms are lumped into the torso (rigid, arms-down posture ``ARM_POSTURE``),
  so nv = 6 + 10 like the paper's torso + two 5-DoF legs.
* Line feet: two contact spheres (toe, heel) per foot, a sole site under each
  for the controller's contact frames, and a touch-sensor site around each.
* Actuators are affine "general" actuators that the sim drives as the BEAR's
  joint PD + feed-forward law, clamped at the 10.5 N m torque limit.
* Torso and leg links carry collision capsules (so a fall hits the ground);
  the feet touch the ground only through the toe and heel spheres.
* Rotor inertia (0.00182 kg m^2 reflected) as joint armature; joint limits from
  the control software; actuator torque limit 10.5 N m.
* A ``stand`` keyframe: knees bent, soles on z = 0, CoM over the mid-foot.

The same table also gives ``urdf/bruce.urdf`` (``generate_urdf``) for the ROS tools
(``/robot_description``, RViz, Foxglove): the same links, masses, inertias, joint
origins, axes and limits, the arms lumped into the torso as in the MJCF, the MJCF's
sites (IMU, toe, heel, sole, ankle) as massless links on fixed joints, and boxes and
cylinders for visual geometry. URDF has no rotor armature. A test checks that
Pinocchio builds the same model from both files.

Run ``bruce-generate-mjcf`` (or ``python -m bruce_description.generate``) after
changing the table (it writes both files); a test checks the committed files are up to date.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

PKG_ROOT = Path(__file__).resolve().parent
CSV_PATH = PKG_ROOT / "data" / "bruce_links.csv"
MJCF_PATH = PKG_ROOT / "mjcf" / "bruce.xml"
URDF_PATH = PKG_ROOT.parent / "urdf" / "bruce.urdf"

LEG_JOINTS = ("hip_yaw", "hip_pitch", "hip_roll", "knee_pitch", "ankle_pitch")
JOINT_LIMITS = {  # rad, from the published control software (reference table)
    "hip_yaw": (-math.pi / 2, math.pi / 2),
    "hip_pitch": (-0.40, 2.50),
    "hip_roll": (-math.pi / 4, math.pi / 4),
    "knee_pitch": (-2.50, 0.00),
    "ankle_pitch": (-1.50, 1.50),
}
TORQUE_LIMIT = 10.5  # N m, 30 A peak x 0.35 N m/A
GRAVITY = 9.81  # m/s^2, written into the MJCF's <option>: the one value every model and core uses
ARMATURE = 0.00182  # kg m^2, reflected rotor inertia
# Arms-down posture used to lump the arms into the torso (rad).
ARM_POSTURE = {
    "shoulder_pitch_r": 0.0, "shoulder_roll_r": 1.4, "elbow_pitch_r": 0.0,
    "shoulder_pitch_l": 0.0, "shoulder_roll_l": -1.4, "elbow_pitch_l": 0.0,
}
# Foot geometry (ankle axis to contact points), metres, world-aligned at q = 0.
TOE_X, HEEL_X, SOLE_DROP, CONTACT_RADIUS = 0.050, -0.035, 0.0245, 0.005
TOUCH_SITE_RADIUS = 0.009
# Stand keyframe: ankle height below the base origin (m).
STAND_ANKLE_Z = -0.40


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF convention: fixed-axis X then Y then Z, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def matrix_to_quat_wxyz(r: np.ndarray) -> np.ndarray:
    tr = np.trace(r)
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q) * (1 if q[0] >= 0 else -1)


class Link:
    def __init__(self, row: dict):
        f = lambda k: float(row[k])  # noqa: E731
        self.name = row["link"]
        self.mass = f("mass_kg")
        self.com = np.array([f("com_x"), f("com_y"), f("com_z")])
        ixx, ixy, ixz, iyy, iyz, izz = (f(k) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
        self.inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        self.joint = row["joint"] or None
        self.parent = row["parent"] or None
        self.origin = np.array([f("origin_x"), f("origin_y"), f("origin_z")])
        self.rot = rpy_to_matrix(f("origin_roll"), f("origin_pitch"), f("origin_yaw"))
        self.axis = np.array([f("axis_x"), f("axis_y"), f("axis_z")])
        self.rpy = (f("origin_roll"), f("origin_pitch"), f("origin_yaw"))


def load_links(path: Path = CSV_PATH) -> dict[str, Link]:
    with open(path, newline="") as fh:
        return {row["link"]: Link(row) for row in csv.DictReader(fh)}


def link_pose_in_base(links: dict[str, Link], name: str, q: dict[str, float]):
    """Pose (R, p) of a link frame in the base frame for joint angles q."""
    chain = []
    while name != "base_link":
        chain.append(links[name])
        name = links[name].parent
    r, p = np.eye(3), np.zeros(3)
    for link in reversed(chain):
        p = p + r @ link.origin
        r = r @ link.rot @ rot_z(q.get(link.joint, 0.0))
    return r, p


def lumped_torso(links: dict[str, Link]):
    """Mass, CoM and inertia about the CoM (base frame) of torso + arms."""
    parts = [links["base_link"]] + [lk for lk in links.values() if lk.joint in ARM_POSTURE]
    masses, coms, inertias = [], [], []
    for link in parts:
        r, p = link_pose_in_base(links, link.name, ARM_POSTURE)
        masses.append(link.mass)
        coms.append(p + r @ link.com)
        inertias.append(r @ link.inertia @ r.T)
    m = sum(masses)
    c = sum(mi * ci for mi, ci in zip(masses, coms)) / m
    inertia = np.zeros((3, 3))
    for mi, ci, ii in zip(masses, coms, inertias):
        d = ci - c
        inertia += ii + mi * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, inertia


def stand_posture(links: dict[str, Link]):
    """Sagittal 2-link IK: soles flat, ankle at STAND_ANKLE_Z below the base, the
    whole-body CoM above the mid-foot. Returns (joint angles, base height)."""
    thigh = np.linalg.norm(links["knee_pitch_link_r"].origin)
    shank = np.linalg.norm(links["ankle_pitch_link_r"].origin)
    hip = links["hip_yaw_link_r"].origin
    mid_foot = 0.5 * (TOE_X + HEEL_X)
    dx = 0.0  # ankle x relative to the hip
    for _ in range(50):
        dz = STAND_ANKLE_Z - hip[2]
        dist = math.hypot(dx, dz)
        cos_knee = (thigh**2 + shank**2 - dist**2) / (2 * thigh * shank)
        knee = -(math.pi - math.acos(max(-1.0, min(1.0, cos_knee))))
        # Angle of the hip-ankle line from straight down, positive forward (about -y).
        alpha = math.atan2(dx, -dz)
        beta = math.asin(shank * math.sin(-knee) / dist)
        hip_pitch = alpha + beta
        ankle = -(hip_pitch + knee)
        q = {}
        for side in "rl":
            q.update({f"hip_yaw_{side}": 0.0, f"hip_pitch_{side}": hip_pitch,
                      f"hip_roll_{side}": 0.0, f"knee_pitch_{side}": knee,
                      f"ankle_pitch_{side}": ankle})
        com = whole_body_com(links, q)
        ankle_x = hip[0] + dx
        err = com[0] - (ankle_x + mid_foot)
        if abs(err) < 1e-9:
            break
        dx += err
    base_height = -STAND_ANKLE_Z + SOLE_DROP
    return q, base_height


def whole_body_com(links: dict[str, Link], q: dict[str, float]) -> np.ndarray:
    m, c, _ = lumped_torso(links)
    total, acc = m, m * c
    for link in links.values():
        if link.joint is None or link.joint in ARM_POSTURE:
            continue
        r, p = link_pose_in_base(links, link.name, q)
        total += link.mass
        acc = acc + link.mass * (p + r @ link.com)
    return acc / total


def _fmt(values) -> str:
    return " ".join(f"{v:.10g}" for v in np.asarray(values, dtype=float).ravel())


def _inertial(mass: float, com: np.ndarray, inertia: np.ndarray) -> str:
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    return f'<inertial pos="{_fmt(com)}" mass="{mass:.10g}" fullinertia="{_fmt(full)}"/>'


def generate(links: dict[str, Link] | None = None) -> str:
    links = links or load_links()
    m_t, c_t, i_t = lumped_torso(links)
    q_stand, base_height = stand_posture(links)
    out = []
    w = out.append
    w('<?xml version="1.0"?>')
    w("<!-- GENERATED by bruce_description/generate.py from data/bruce_links.csv. Do not edit. -->")
    w('<mujoco model="bruce">')
    w('  <compiler angle="radian" autolimits="true"/>')
    w(f'  <option timestep="0.0005" integrator="implicitfast" gravity="0 0 {-GRAVITY}"/>')
    w("  <default>")
    w(f'    <joint armature="{ARMATURE}" damping="0" limited="true"/>')
    w('    <geom contype="0" conaffinity="0" group="1" rgba="0.75 0.75 0.78 1"/>')
    w('    <default class="foot_contact">')
    w(f'      <geom type="sphere" size="{CONTACT_RADIUS}" contype="1" conaffinity="0" group="3"'
      ' condim="3" friction="1.0 0.005 0.0001" rgba="0.2 0.2 0.2 1"/>')
    w("    </default>")
    w('    <default class="body_collision">')
    w('      <geom contype="1" conaffinity="0"/>')
    w("    </default>")
    w("  </default>")
    w("  <worldbody>")
    w(f'    <body name="base_link" pos="0 0 {base_height:.10g}">')
    w('      <freejoint name="floating_base"/>')
    w(f"      {_inertial(m_t, c_t, i_t)}")
    w('      <geom name="torso" class="body_collision" type="box" size="0.045 0.07 0.09" pos="0.02 0 0.07"/>')
    w('      <site name="imu" pos="0 0 0" size="0.01"/>')

    def emit_leg(side: str):
        depth = 3
        names = [f"{j}_link_{side}" for j in LEG_JOINTS]
        for name in names:
            link = links[name]
            quat = matrix_to_quat_wxyz(link.rot)
            pad = "  " * depth
            w(f'{pad}<body name="{name}" pos="{_fmt(link.origin)}" quat="{_fmt(quat)}">')
            lo, hi = JOINT_LIMITS[link.joint[:-2]]
            w(f'{pad}  <joint name="{link.joint}" axis="{_fmt(link.axis)}" range="{lo:.10g} {hi:.10g}"'
              f' actuatorfrcrange="{-TORQUE_LIMIT} {TORQUE_LIMIT}"/>')
            w(f"{pad}  {_inertial(link.mass, link.com, link.inertia)}")
            child = names.index(name) + 1
            if child < len(names) and np.linalg.norm(links[names[child]].origin) > 1e-6:
                end = links[names[child]].origin
                w(f'{pad}  <geom class="body_collision" type="capsule" size="0.012" fromto="0 0 0 {_fmt(end)}"/>')
            depth += 1
        # Ankle frame at q = 0: x points down, y forward, z = -y_world (see README).
        pad = "  " * depth
        toe = np.array([SOLE_DROP - CONTACT_RADIUS, TOE_X, 0.0])
        heel = np.array([SOLE_DROP - CONTACT_RADIUS, HEEL_X, 0.0])
        w(f'{pad}<geom name="foot_visual_{side}" type="capsule" size="0.008"'
          f' fromto="{_fmt(heel)} {_fmt(toe)}"/>')
        for tag, x in (("toe", TOE_X), ("heel", HEEL_X)):
            centre = np.array([SOLE_DROP - CONTACT_RADIUS, x, 0.0])
            sole = np.array([SOLE_DROP, x, 0.0])
            w(f'{pad}<geom name="{tag}_{side}" class="foot_contact" pos="{_fmt(centre)}"/>')
            w(f'{pad}<site name="{tag}_{side}" pos="{_fmt(sole)}" size="0.003"/>')
            w(f'{pad}<site name="{tag}_touch_{side}" type="sphere" pos="{_fmt(centre)}"'
              f' size="{TOUCH_SITE_RADIUS}" group="4"/>')
        w(f'{pad}<site name="ankle_{side}" pos="0 0 0" size="0.004"/>')
        w(f'{pad}<site name="sole_{side}" pos="{SOLE_DROP} {0.5 * (TOE_X + HEEL_X):.10g} 0" size="0.003"/>')
        for d in range(depth - 1, 2, -1):
            w("  " * d + "</body>")

    emit_leg("r")
    emit_leg("l")
    w("    </body>")
    w("  </worldbody>")
    w("  <actuator>")
    for side in "rl":
        for j in LEG_JOINTS:
            name = f"{j}_{side}"
            # BEAR direct-force law as an affine MuJoCo actuator (see bruce_sim.physics):
            # force = ctrl + biasprm[1] q + biasprm[2] dq, clamped to the torque limit.
            w(f'    <general name="{name}" joint="{name}" gaintype="fixed" gainprm="1" biastype="affine"'
              f' biasprm="0 0 0" ctrllimited="false" forcerange="{-TORQUE_LIMIT} {TORQUE_LIMIT}"/>')
    w("  </actuator>")
    w("  <sensor>")
    w('    <gyro name="imu_gyro" site="imu"/>')
    w('    <accelerometer name="imu_accel" site="imu"/>')
    for side in "lr":
        for tag in ("toe", "heel"):
            w(f'    <touch name="{tag}_{side}" site="{tag}_touch_{side}"/>')
    w("  </sensor>")
    qpos = [0.0, 0.0, base_height, 1.0, 0.0, 0.0, 0.0]
    for side in "rl":
        qpos += [q_stand[f"{j}_{side}"] for j in LEG_JOINTS]
    w("  <keyframe>")
    w(f'    <key name="stand" qpos="{_fmt(qpos)}"/>')
    w("  </keyframe>")
    w("</mujoco>")
    return "\n".join(out) + "\n"


# URDF ------------------------------------------------------------------------
# Placeholder joint velocity limit: URDF requires one, the link table has none (not a robot fact).
URDF_VELOCITY_LIMIT = 30.0  # rad/s
IMU_ALIAS = "imu_link"  # the frame_id of /imu (sim and sensing board): an alias of the model's imu frame
URDF_COLOURS = {"torso": "0.30 0.33 0.38 1", "leg_r": "0.80 0.25 0.20 1", "leg_l": "0.20 0.40 0.80 1",
                "foot": "0.15 0.15 0.15 1", "frame": "0.9 0.9 0.2 1"}


def _urdf_inertial(mass: float, com: np.ndarray, inertia: np.ndarray) -> str:
    i = inertia
    return (f'    <inertial>\n      <origin xyz="{_fmt(com)}" rpy="0 0 0"/>\n      <mass value="{mass:.10g}"/>\n'
            f'      <inertia ixx="{i[0, 0]:.10g}" ixy="{i[0, 1]:.10g}" ixz="{i[0, 2]:.10g}" iyy="{i[1, 1]:.10g}"'
            f' iyz="{i[1, 2]:.10g}" izz="{i[2, 2]:.10g}"/>\n    </inertial>')


def _urdf_visual(geometry: str, xyz, rpy, material: str) -> str:
    return (f'    <visual>\n      <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>\n'
            f'      <geometry>{geometry}</geometry>\n      <material name="{material}"/>\n    </visual>')


def _segment_visual(end: np.ndarray, radius: float, material: str) -> str:
    """A cylinder from the link origin to ``end`` (a child joint's origin) in the link frame."""
    length = float(np.linalg.norm(end))
    d = end / length
    pitch = math.atan2(math.hypot(d[0], d[1]), d[2])  # URDF cylinders lie along z
    yaw = math.atan2(d[1], d[0])
    return _urdf_visual(f'<cylinder radius="{radius}" length="{length:.10g}"/>', 0.5 * end, (0.0, pitch, yaw),
                        material)


def generate_urdf(links: dict[str, Link] | None = None) -> str:
    """``urdf/bruce.urdf``: the kinematic tree and inertias of the MJCF (see the module docstring)."""
    links = links or load_links()
    m_t, c_t, i_t = lumped_torso(links)
    out = []
    w = out.append
    w('<?xml version="1.0"?>')
    w("<!-- GENERATED by bruce_description/generate.py from data/bruce_links.csv. Do not edit. -->")
    w("<!-- Arms lumped into the torso, line feet, rotor armature not modelled (URDF has none); joint velocity"
      f" limits are placeholders ({URDF_VELOCITY_LIMIT:g} rad/s), not robot data. -->")
    w('<robot name="bruce">')
    for name, rgba in URDF_COLOURS.items():
        w(f'  <material name="{name}"><color rgba="{rgba}"/></material>')
    w('  <link name="base_link">')
    w(_urdf_inertial(m_t, c_t, i_t))
    w(_urdf_visual('<box size="0.09 0.14 0.18"/>', (0.02, 0.0, 0.07), (0.0, 0.0, 0.0), "torso"))
    w("  </link>")

    def fixed(name: str, parent: str, xyz, size: float = 0.004) -> None:
        w(f'  <link name="{name}">')
        w(_urdf_visual(f'<sphere radius="{size}"/>', (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "frame"))
        w("  </link>")
        w(f'  <joint name="{name}_joint" type="fixed">')
        w(f'    <parent link="{parent}"/>\n    <child link="{name}"/>')
        w(f'    <origin xyz="{_fmt(xyz)}" rpy="0 0 0"/>')
        w("  </joint>")

    fixed("imu", "base_link", (0.0, 0.0, 0.0), 0.01)
    w(f'  <link name="{IMU_ALIAS}"/>')
    w(f'  <joint name="{IMU_ALIAS}_joint" type="fixed">\n    <parent link="imu"/>\n    <child link="{IMU_ALIAS}"/>'
      '\n    <origin xyz="0 0 0" rpy="0 0 0"/>\n  </joint>')
    for side in "rl":
        names = [f"{j}_link_{side}" for j in LEG_JOINTS]
        for k, name in enumerate(names):
            link = links[name]
            w(f'  <link name="{name}">')
            w(_urdf_inertial(link.mass, link.com, link.inertia))
            if k == 0:  # hip yaw: the hip's housing
                w(_urdf_visual('<box size="0.04 0.04 0.04"/>', (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), f"leg_{side}"))
            elif k == len(names) - 1:  # the foot: x points down, y forward in the ankle frame
                length = TOE_X - HEEL_X
                w(_urdf_visual(f'<box size="{2 * CONTACT_RADIUS:g} {length:.10g} 0.03"/>',
                               (SOLE_DROP - CONTACT_RADIUS, 0.5 * (TOE_X + HEEL_X), 0.0), (0.0, 0.0, 0.0), "foot"))
            elif np.linalg.norm(links[names[k + 1]].origin) > 1e-6:  # thigh, shank
                w(_segment_visual(links[names[k + 1]].origin, 0.012, f"leg_{side}"))
            w("  </link>")
            lo, hi = JOINT_LIMITS[link.joint[:-2]]
            w(f'  <joint name="{link.joint}" type="revolute">')
            w(f'    <parent link="{link.parent}"/>\n    <child link="{name}"/>')
            w(f'    <origin xyz="{_fmt(link.origin)}" rpy="{_fmt(link.rpy)}"/>')
            w(f'    <axis xyz="{_fmt(link.axis)}"/>')
            w(f'    <limit lower="{lo:.10g}" upper="{hi:.10g}" effort="{TORQUE_LIMIT:g}"'
              f' velocity="{URDF_VELOCITY_LIMIT:g}"/>')
            w("  </joint>")
        foot = names[-1]
        for tag, x in (("toe", TOE_X), ("heel", HEEL_X)):
            fixed(f"{tag}_{side}", foot, (SOLE_DROP, x, 0.0), 0.003)
        fixed(f"ankle_{side}", foot, (0.0, 0.0, 0.0))
        fixed(f"sole_{side}", foot, (SOLE_DROP, 0.5 * (TOE_X + HEEL_X), 0.0), 0.003)
    w("</robot>")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=MJCF_PATH)
    parser.add_argument("--urdf-out", type=Path, default=URDF_PATH)
    parser.add_argument("--check", action="store_true", help="exit 1 if a file is out of date")
    args = parser.parse_args(argv)
    files = ((args.out, generate()), (args.urdf_out, generate_urdf()))
    if args.check:
        return 0 if all(path.exists() and path.read_text() == text for path, text in files) else 1
    for path, text in files:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
