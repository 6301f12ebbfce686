"""The LIPM's pivot on the line foot (foothold_cop_offset): the planner measures the stance point that far behind
the sole centre, the WBC lands the swing sole that far ahead of the planned foothold, and the gait diagnostics
then find the WBC's centre of pressure on the planned foothold."""

import math

import numpy as np
import pytest

from bruce_common.params import load_node_params
from bruce_description import model as desc
from bruce_description.state import RobotStateData
from bruce_planner.config import NODE_NAME, PLANNER_PARAMS
from bruce_planner.core import LEFT, RIGHT
from bruce_planner.tick import PlannerTick


def test_sole_pivot_lies_behind_the_sole_centre_along_the_heading():
    p = desc.sole_pivot(np.array([1.0, 2.0, 0.1]), math.pi / 2, 0.012)
    np.testing.assert_allclose(p, [1.0, 2.0 - 0.012, 0.1], atol=1e-12)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0])
def test_the_planner_measures_the_stance_point_at_the_pivot(yaw):
    base = load_node_params(NODE_NAME, PLANNER_PARAMS)
    robot = desc.default_model()
    s = RobotStateData()
    q = robot.stand_qpos
    s.base_pos = q[0:3].copy()
    c, sn = math.cos(yaw), math.sin(yaw)
    s.base_rot = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
    s.q = q[7:].copy()
    soles = PlannerTick(base.replace(foothold_cop_offset=0.0), robot).feet(s)
    pivots = PlannerTick(base.replace(foothold_cop_offset=0.012), robot).feet(s)
    for side in (LEFT, RIGHT):
        # along the foot, which faces the heading at the stand posture (to 1e-9 rad: the model's rounding)
        np.testing.assert_allclose(soles[side] - pivots[side], [0.012 * c, 0.012 * sn, 0.0], atol=1e-10)


@pytest.mark.parametrize("offset", [0.0, 0.012])
def test_walking_the_wbc_centre_of_pressure_against_the_planned_foothold(offset):
    """In-process at 0.3 m/s (the planner's drag, the default): with the foothold at the sole centre the CoP of the
    WBC's forces lies about 1.2 cm behind it; with the pivot there (the default) it lies on it (within 5 mm), and the
    zero command no longer drifts forward."""
    from bruce_experiments.scenario import Scenario, metrics, run_inproc

    over = {"foothold_cop_offset": offset}
    uncal = {**over, "vel_scale": [1.0, 1.0, 1.0], "vel_offset": [0.0, 0.0, 0.0]}
    sc = Scenario(duration=5.0, commands=[(0.0, 0.3, 0.0, 0.0)], seed=0)
    m = metrics(sc, run_inproc(sc, wbc_overrides=over, planner_overrides=over))
    steps = m["gait_steps"][3:]
    assert not m["fell"] and len(steps) > 10
    sagittal = np.mean([st["cop_offset_mean"][0] for st in steps])
    if offset == 0.0:
        assert -0.016 < sagittal < -0.008, sagittal
    else:
        assert abs(sagittal) < 0.005, sagittal
    zero = Scenario(duration=6.0, commands=[(0.0, 0.0, 0.0, 0.0)], seed=0)
    drift = metrics(zero, run_inproc(zero, wbc_overrides=over, planner_overrides=uncal))["mean_velocity"][0]
    assert (drift > 0.03) if offset == 0.0 else (abs(drift) < 0.02), drift


def test_the_pivot_lies_along_the_foots_own_yaw_not_the_bodys_heading():
    """While turning the body yaws over the stance foot: the pivot stays on the foot, behind its sole centre along
    the heel-to-toe direction. A left hip yawed by 0.3 rad turns the left foot, not the right one."""
    base = load_node_params(NODE_NAME, PLANNER_PARAMS)
    robot = desc.default_model()
    s = RobotStateData()
    q = robot.stand_qpos
    s.base_pos = q[0:3].copy()
    s.base_rot = np.eye(3)
    s.q = q[7:].copy()
    s.q[desc.JOINT_NAMES.index("hip_yaw_l")] += 0.3
    tick = PlannerTick(base.replace(foothold_cop_offset=0.012), robot)
    pivots = tick.feet(s)
    soles = PlannerTick(base.replace(foothold_cop_offset=0.0), robot).feet(s)
    oMf = tick.data.oMf
    for side, expected in ((LEFT, 0.3), (RIGHT, 0.0)):
        toe, heel = (oMf[f].translation for f in tick.toe_heel[side])
        yaw = desc.foot_yaw(toe, heel)
        assert yaw == pytest.approx(expected, abs=0.02)  # the hip yaw turns that foot (the leg's pitch, a little)
        np.testing.assert_allclose(soles[side] - pivots[side], [0.012 * math.cos(yaw), 0.012 * math.sin(yaw), 0.0],
                                   atol=1e-12)
