"""bruce_sim physics core: BEAR actuation, watchdog, sensors, pushes, terrains (no DDS)."""

import math

import mujoco
import numpy as np
import pytest

from bruce_common.params import ParameterError, load_node_params
from bruce_description.joint_command import MODE_DAMPING, MODE_DIRECT_FORCE, ActuatorCommand, joint_torque
from bruce_description.model import N_JOINTS
from bruce_sim.config import NODE_NAME, SIM_PARAMS, TERRAINS
from bruce_sim.physics import SimPhysics

from .conftest import PARAMS

HOLD_KP, HOLD_KD = 60.0, 1.0


def make_sim(**over):
    return SimPhysics(load_node_params(NODE_NAME, SIM_PARAMS, PARAMS / "sim.yaml", over))


def hold(sim, kp=HOLD_KP, kd=HOLD_KD):
    return ActuatorCommand(MODE_DIRECT_FORCE, sim.robot.stand_joint_positions, np.zeros(N_JOINTS),
                           np.zeros(N_JOINTS), np.full(N_JOINTS, kp), np.full(N_JOINTS, kd))


def run(sim, seconds, cmd=None, feed=True):
    for _ in range(round(seconds / sim.control_period)):
        if feed and cmd is not None:
            sim.set_command(cmd)
        sim.step()


def test_robot_stands_under_joint_pd_hold_for_10_s():
    sim = make_sim()
    cmd = hold(sim)
    tilt_max, z_min = 0.0, 1.0
    for _ in range(10):
        run(sim, 1.0, cmd)
        tilt_max = max(tilt_max, sim.torso_tilt())
        z_min = min(z_min, sim.ground_truth().base_pos[2])
    assert sim.time == pytest.approx(10.0, abs=1e-6)
    assert math.degrees(tilt_max) < 5.0
    assert z_min > 0.40
    assert sim.sensors().contacts.all()


def test_actuators_apply_the_bear_direct_force_law_with_saturation():
    sim = make_sim()
    rng = np.random.default_rng(3)
    cmd = ActuatorCommand(MODE_DIRECT_FORCE, sim.robot.stand_joint_positions + rng.normal(0, 0.3, N_JOINTS),
                          rng.normal(0, 1, N_JOINTS), rng.normal(0, 3, N_JOINTS),
                          rng.uniform(0, 80, N_JOINTS), rng.uniform(0, 3, N_JOINTS))
    sim.set_command(cmd)
    d = sim.data
    q, dq = d.qpos[7:].copy(), d.qvel[6:].copy()
    sim.step(1)
    expected = joint_torque(cmd, q, dq, damping_kd=1.0)
    np.testing.assert_allclose(d.actuator_force, expected, atol=1e-9)
    assert np.any(np.abs(expected) == 10.5)  # the random gains saturate some joints


def test_damping_mode_torque():
    sim = make_sim()
    sim.data.qvel[6:] = np.linspace(-2, 2, N_JOINTS)
    mujoco.mj_forward(sim.model, sim.data)
    sim.set_command(ActuatorCommand(mode=MODE_DAMPING))
    dq = sim.data.qvel[6:].copy()
    sim.step(1)
    np.testing.assert_allclose(sim.data.actuator_force, np.clip(-1.0 * dq, -10.5, 10.5), atol=1e-9)


def test_watchdog_drops_into_damping_when_commands_stop_and_resumes():
    sim = make_sim()
    cmd = hold(sim)
    run(sim, 1.0, cmd)
    assert not sim.damping_active
    t_last = sim.watchdog.last_command_time
    while not sim.damping_active:  # stop feeding
        sim.step()
        assert sim.time - t_last < 0.1
    latency = sim.time - t_last
    assert 0.020 - 1e-9 <= latency <= 0.020 + sim.control_period + 1e-9
    assert sim.watchdog.trips == 1
    dq = sim.data.qvel[6:].copy()
    sim.step(1)
    np.testing.assert_allclose(sim.data.actuator_force, -1.0 * dq, atol=1e-9)
    z0 = sim.ground_truth().base_pos[2]
    run(sim, 0.3)  # the robot sags under damping
    assert sim.ground_truth().base_pos[2] < z0 - 0.01
    sim.set_command(cmd)  # commands return: direct force again
    assert not sim.damping_active
    q, dq = sim.data.qpos[7:].copy(), sim.data.qvel[6:].copy()
    sim.step(1)
    np.testing.assert_allclose(sim.data.actuator_force, joint_torque(cmd, q, dq, 1.0), atol=1e-9)


def test_push_changes_momentum_by_the_impulse():
    """Free fall, no contact: the CoM velocity change equals F T / m exactly."""
    sim = make_sim()
    sim.data.qpos[2] = 2.0
    mujoco.mj_forward(sim.model, sim.data)
    sim.set_command(hold(sim))
    m = sim.model.body_subtreemass[sim.base_body]
    v0 = sim.ground_truth().com_vel.copy()
    force = np.array([12.0, -5.0, 0.0])
    sim.apply_push(force, 0.1)
    run(sim, 0.2, hold(sim))
    dv = sim.ground_truth().com_vel - v0
    np.testing.assert_allclose(dv[:2], force[:2] * 0.1 / m, rtol=1e-3)
    assert dv[2] == pytest.approx(-9.81 * sim.time, abs=2 * 9.81 * sim.params["physics_dt"])
    assert not sim.push_active


def test_small_push_is_absorbed_large_push_topples_the_pd_held_robot():
    for force, topples in ((3.0, False), (80.0, True)):
        sim = make_sim()
        cmd = hold(sim)
        run(sim, 0.5, cmd)
        sim.apply_push([-force, 0, 0], 0.1)
        run(sim, 2.5, cmd)
        assert (math.degrees(sim.torso_tilt()) > 45.0) == topples, force


def test_imu_and_foot_switches_at_rest_and_in_the_air():
    sim = make_sim()
    run(sim, 3.0, hold(sim))  # the PD-held robot rocks gently; let it settle
    s = sim.sensors()
    rot = sim.data.xmat[sim.base_body].reshape(3, 3)
    np.testing.assert_allclose(s.accel, rot.T @ np.array([0, 0, 9.81]), atol=0.1)
    np.testing.assert_allclose(s.gyro, 0, atol=1e-2)
    assert s.contacts.all()
    sim.data.qpos[2] += 0.2  # lift it
    mujoco.mj_forward(sim.model, sim.data)
    sim.step(1)
    s = sim.sensors()
    assert not s.contacts.any()
    assert np.linalg.norm(s.accel) < 9.81 / 2  # falling: no longer reads the ground's support


def test_sensor_noise_has_the_configured_statistics():
    sim = make_sim(sensor_noise=True, encoder_resolution=0.0, seed=5)
    truth = sim.data.qpos[7:].copy()
    samples = np.array([sim.sensors().q for _ in range(4000)])
    assert np.std(samples - truth) == pytest.approx(0.0005, rel=0.1)
    gyro = np.array([sim.sensors().gyro for _ in range(4000)]) - sim.data.sensordata[0:3]  # minus the true rate
    np.testing.assert_allclose(gyro.mean(0), sim.gyro_bias, atol=4 * 0.005 / math.sqrt(4000))
    q = make_sim(sensor_noise=True, encoder_noise_std=0.0, encoder_resolution=0.001).sensors().q
    np.testing.assert_allclose(q / 0.001, np.round(q / 0.001), atol=1e-9)


@pytest.mark.parametrize("terrain", TERRAINS)
def test_every_terrain_builds_and_the_robot_stands_on_it(terrain):
    sim = make_sim(terrain=terrain)
    run(sim, 1.0, hold(sim))
    assert sim.ground_truth().base_pos[2] > 0.39
    assert math.degrees(sim.torso_tilt()) < 5


def test_slats_are_seeded_and_of_the_given_height():
    a, b = make_sim(terrain="slats", terrain_seed=1), make_sim(terrain="slats", terrain_seed=1)
    c = make_sim(terrain="slats", terrain_seed=2, terrain_height=0.02)
    slat = lambda s: s.model.geom("slat_3")  # noqa: E731
    np.testing.assert_array_equal(slat(a).pos, slat(b).pos)
    assert not np.allclose(slat(a).pos, slat(c).pos)
    assert slat(c).size[2] * 2 == pytest.approx(0.02)


def test_mass_scale_scales_the_simulated_robot_only():
    nominal, heavy = make_sim(), make_sim(mass_scale=1.2)
    body = nominal.base_body
    assert heavy.model.body_subtreemass[body] == pytest.approx(1.2 * nominal.model.body_subtreemass[body])
    assert heavy.robot.total_mass == pytest.approx(nominal.robot.total_mass)


def test_unknown_terrain_is_a_startup_error_naming_the_key():
    with pytest.raises(ParameterError, match=r"bruce_sim\.terrain: 'lava'"):
        make_sim(terrain="lava")


def test_push_arguments_are_checked():
    sim = make_sim()
    with pytest.raises(ValueError, match="no body"):
        sim.apply_push([1, 0, 0], 0.1, body="tail")
    with pytest.raises(ValueError, match="finite"):
        sim.apply_push([math.nan, 0, 0], 0.1)
    with pytest.raises(ValueError, match="positive"):
        sim.apply_push([1, 0, 0], -1.0)


def test_headless_render_writes_a_gif_or_explains_why_not(tmp_path):
    from bruce_sim.render import RenderUnavailable, VideoRecorder

    sim = make_sim()
    try:
        rec = VideoRecorder(sim.model, width=160, height=120, fps=20.0)
    except RenderUnavailable as exc:
        assert "MUJOCO_GL" in str(exc)
        pytest.skip(f"no OpenGL here: {exc}")
    cmd = hold(sim)
    while sim.time < 0.3 - 1e-9:
        sim.set_command(cmd)
        sim.step()
        rec.maybe_capture(sim.data)
    path = rec.save_gif(tmp_path / "stand.gif")
    rec.close()
    assert len(rec.frames) == 7  # 0.3 s at 20 fps, the first frame at the first tick
    assert path.stat().st_size > 1000
    assert rec.frames[0].std() > 5  # not a blank image
