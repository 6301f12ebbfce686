"""The URDF (urdf/bruce.urdf) is generated from the link table and is the same rigid-body model as the MJCF.

Pinocchio builds a model from each file; joints are matched by name (its URDF parser orders the legs
differently), the MJCF's rotor armature is left out of its mass matrix (URDF has none).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from bruce_description import generate
from bruce_description import model as desc

TOL = 1e-9
FRAMES = ("base_link", "imu", *(f"{j}_link_{s}" for s in desc.SIDES for j in generate.LEG_JOINTS),
          *(f"{tag}_{s}" for s in desc.SIDES for tag in ("toe", "heel", "sole", "ankle")))


def urdf_model(text: str | None = None):
    import pinocchio as pin

    if text is None:
        return pin.buildModelFromUrdf(str(generate.URDF_PATH), pin.JointModelFreeFlyer())
    return pin.buildModelFromXML(text, pin.JointModelFreeFlyer())


def mjcf_model():
    model = desc.RobotModel().pin_model.copy()
    model.armature[:] = 0.0  # URDF has no rotor armature
    return model


def _v_index(model, name: str) -> int:
    return model.idx_vs[model.getJointId(name)]


def _random_states(mj, n: int, seed: int):
    import pinocchio as pin

    rng = np.random.default_rng(seed)
    lo, hi = mj.lowerPositionLimit[7:], mj.upperPositionLimit[7:]
    for _ in range(n):
        q = pin.neutral(mj)
        q[:3] = rng.uniform(-1.0, 1.0, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[7:] = rng.uniform(lo, hi)
        yield q, rng.normal(size=mj.nv)


def differences(ur, mj, n_states: int = 20, seed: int = 0) -> list[str]:
    """Every way the URDF model ``ur`` differs from the MJCF model ``mj`` by more than TOL."""
    import pinocchio as pin

    out = []

    def close(a, b, what):
        err = float(np.max(np.abs(np.asarray(a) - np.asarray(b))))
        if not err <= TOL:
            out.append(f"{what}: {err:.3g}")

    names = desc.JOINT_NAMES
    if sorted(ur.names[i] for i in range(2, ur.njoints)) != sorted(names):
        return [f"joints differ: {list(ur.names)}"]
    # v (and q, one-dof joints) of the URDF model in the MJCF model's order
    perm_v = np.r_[np.arange(6), [_v_index(ur, n) for n in names]]
    perm_q = np.r_[np.arange(7), [ur.idx_qs[ur.getJointId(n)] for n in names]]

    close(pin.computeTotalMass(ur), pin.computeTotalMass(mj), "total mass")
    for name in ("root_joint", *names):
        ju, jm = ur.getJointId(name), mj.getJointId("floating_base" if name == "root_joint" else name)
        iu, im = ur.inertias[ju], mj.inertias[jm]
        close(iu.mass, im.mass, f"{name} mass")
        close(iu.lever, im.lever, f"{name} CoM")
        close(iu.inertia, im.inertia, f"{name} inertia")
        close(ur.jointPlacements[ju].homogeneous, mj.jointPlacements[jm].homogeneous, f"{name} placement")
        if name != "root_joint":
            close(ur.lowerPositionLimit[ur.idx_qs[ju]], mj.lowerPositionLimit[mj.idx_qs[jm]], f"{name} lower")
            close(ur.upperPositionLimit[ur.idx_qs[ju]], mj.upperPositionLimit[mj.idx_qs[jm]], f"{name} upper")
    du, dm = ur.createData(), mj.createData()
    for k, (q, v) in enumerate(_random_states(mj, n_states, seed)):
        qu = np.empty(ur.nq)
        qu[perm_q] = q
        vu = np.empty(ur.nv)
        vu[perm_v] = v
        pin.framesForwardKinematics(ur, du, qu)
        pin.framesForwardKinematics(mj, dm, q)
        for f in FRAMES:
            if not ur.existFrame(f):
                out.append(f"frame {f} missing from the URDF")
                continue
            close(du.oMf[ur.getFrameId(f)].homogeneous, dm.oMf[mj.getFrameId(f)].homogeneous, f"state {k}: {f}")
        close(pin.centerOfMass(ur, du, qu), pin.centerOfMass(mj, dm, q), f"state {k}: CoM")
        mu = pin.crba(ur, du, qu)
        mm = pin.crba(mj, dm, q)
        mu, mm = np.triu(mu) + np.triu(mu, 1).T, np.triu(mm) + np.triu(mm, 1).T
        close(mu[np.ix_(perm_v, perm_v)], mm, f"state {k}: mass matrix")
        close(pin.rnea(ur, du, qu, vu, 0 * vu)[perm_v], pin.rnea(mj, dm, q, v, 0 * v), f"state {k}: bias forces")
    return out


def test_committed_urdf_is_generated_from_the_link_table():
    assert generate.URDF_PATH.read_text() == generate.generate_urdf()
    assert generate.main(["--check"]) == 0


def test_urdf_and_mjcf_are_the_same_rigid_body_model():
    ur, mj = urdf_model(), mjcf_model()
    assert ur.nq == mj.nq == 17 and ur.nv == mj.nv == 16
    assert differences(ur, mj) == []


@pytest.mark.parametrize("old,new", [
    ('<mass value="0.09566544"/>', '<mass value="0.09566545"/>'),  # the right knee link 1e-8 kg heavier
    ('iyy="0.016"', 'iyy="0.01600001"'),  # a thigh's inertia 1e-8 kg m^2 off
    ('<origin xyz="0.199880614 0 0"', '<origin xyz="0.199880624 0 0"'),  # a shank 1e-8 m longer
])
def test_the_agreement_check_sees_a_small_change(old, new):
    text = generate.generate_urdf()
    assert old in text
    assert differences(urdf_model(text.replace(old, new, 1)), mjcf_model(), n_states=3)


def test_urdf_tree_is_what_the_state_publisher_needs():
    root = ET.fromstring(generate.generate_urdf())
    links = {e.get("name") for e in root.findall("link")}
    joints = root.findall("joint")
    children = [j.find("child").get("link") for j in joints]
    assert len(children) == len(set(children)) == len(links) - 1  # a tree
    assert links - set(children) == {"base_link"}  # one root
    movable = {j.get("name") for j in joints if j.get("type") != "fixed"}
    assert movable == set(desc.JOINT_NAMES)
    assert {"imu", generate.IMU_ALIAS, *FRAMES} <= links
    for j in joints:
        if j.get("type") == "revolute":
            lim = j.find("limit")
            lo, hi = generate.JOINT_LIMITS[j.get("name")[:-2]]
            assert float(lim.get("lower")) == pytest.approx(lo, abs=1e-9)
            assert float(lim.get("upper")) == pytest.approx(hi, abs=1e-9)
            assert float(lim.get("effort")) == generate.TORQUE_LIMIT
    for e in root.iter("visual"):  # every link drawn is drawn with a plain shape
        assert e.find("geometry")[0].tag in ("box", "cylinder", "sphere")
