"""BEAR protocol, transmission and driver core against the fake chain (no DDS)."""

import struct

import numpy as np
import pytest

from bruce_bear_driver import protocol as bp
from bruce_bear_driver.config import DRIVER_PARAMS, NODE_NAME
from bruce_bear_driver.driver import DAMPING, ESTOP, FAULT, RUNNING, STANDBY, BearDriver, StartupError
from bruce_bear_driver.fake_bus import (
    FakeBearChain,
    Faults,
    LoopbackTransport,
    PtyServer,
    SensorFrameParser,
    sensor_frame,
)
from bruce_bear_driver.transmission import Transmission
from bruce_description import model as desc
from bruce_description.joint_command import MODE_DAMPING, MODE_DIRECT_FORCE, ActuatorCommand
from bruce_description.params import resolve

N = desc.N_JOINTS


# --- packets -----------------------------------------------------------------------------------
def test_packets_match_hand_computed_bytes():
    # ping id 1: 1 + 2 + 1 = 4 -> 255 - 4 = 0xFB
    assert bp.instruction(1, bp.PING) == bytes.fromhex("FFFF01020 1FB".replace(" ", ""))
    # read present_position of id 3: 3 + 3 + 2 + 9 = 17 -> 0xEE
    assert bp.instruction(3, bp.READ_STAT, bytes([0x09])) == bytes.fromhex("FFFF0303020 9EE".replace(" ", ""))
    # a no-error status reply of id 1: 1 + 2 + 0x80 = 131 -> 0x7C
    assert bp.status_packet(1, 0x80) == bytes.fromhex("FFFF0102807C")
    # write goal_iq = 1.0 A to id 2: float32 LE of 1.0 = 00 00 80 3F
    pkt = bp.instruction(2, bp.WRITE_STAT, bp.write_params([(bp.Stat.GOAL_IQ, 1.0)], bp.Stat.INTEGER))
    assert pkt[:6] == bytes.fromhex("FFFF02070303") and pkt[6:10] == bytes.fromhex("0000803F")
    assert pkt[-1] == 255 - (2 + 7 + 3 + 3 + 0x80 + 0x3F) % 256


def test_bulk_packet_layout():
    pkt = bp.bulk_packet([1, 2], [0x09, 0x08], [0x05], [(0.5,), (-0.5,)])
    assert pkt[2] == bp.BROADCAST_ID and pkt[4] == bp.BULK_COMM
    assert pkt[5] == 2 and pkt[6] == 0x21  # 2 motors; 2 reads, 1 write
    assert list(pkt[7:10]) == [0x09, 0x08, 0x05]
    assert pkt[10] == 1 and struct.unpack("<f", pkt[11:15])[0] == 0.5
    assert pkt[15] == 2 and struct.unpack("<f", pkt[16:20])[0] == -0.5
    assert pkt[3] == len(pkt) - 4
    assert bp.checksum(pkt[2:-1]) == pkt[-1]


def test_parser_resyncs_and_rejects_corruption():
    good = bp.status_packet(4, 0x80, struct.pack("<f", 1.25))
    bad = bytearray(good)
    bad[-1] ^= 0x01
    p = bp.PacketParser()
    pkts = p.feed(b"\x00\x13" + bytes(bad) + good[:3]) + p.feed(good[3:])
    assert len(pkts) == 1 and pkts[0].motor_id == 4 and struct.unpack("<f", pkts[0].payload)[0] == 1.25
    assert p.bad_checksum == 1


# --- transmission --------------------------------------------------------------------------------
def test_transmission_round_trips_and_power_balance():
    rng = np.random.default_rng(1)
    tx = Transmission(homing_offsets=rng.normal(size=N))
    q, dq, tau = rng.normal(size=N), rng.normal(size=N), rng.normal(size=N)
    assert np.allclose(tx.joint_position(tx.motor_position(q)), q, atol=1e-12)
    assert np.allclose(tx.joint_velocity(tx.motor_velocity(dq)), dq, atol=1e-12)
    assert np.allclose(tx.joint_torque(tx.motor_torque(tau)), tau, atol=1e-12)
    # power is the same in both spaces
    assert np.dot(tau, dq) == pytest.approx(np.dot(tx.motor_torque(tau), tx.motor_velocity(dq)), abs=1e-12)
    # the reference's right leg: pitch = (b2 - b3)/2, roll = -(b2 + b3)/2, knee = -b4, ankle = b4 + b5
    tx0 = Transmission()
    b = np.array([0.1, 0.3, 0.1, 0.2, 0.05, 0.1, 0.3, 0.1, 0.2, 0.05])
    q0 = tx0.joint_position(b)
    assert np.allclose(q0[:5], [-0.1, 0.1, -0.2, -0.2, 0.25])
    assert np.allclose(q0[5:], [-0.1, 0.1, -0.2, 0.2, -0.25])  # left: knee and ankle flipped


def test_motor_gains_split_is_exact():
    tx = Transmission()
    k = np.linspace(5.0, 50.0, N)
    diag, off = tx.motor_gains(k)
    assert np.allclose(np.diag(diag) + off, tx.A.T @ np.diag(k) @ tx.A)
    assert np.allclose(np.diag(off), 0.0)


def test_current_is_clamped_below_the_limit():
    tx = Transmission(i_max=30.0, i_margin=0.1)
    iq, n = tx.iq(np.array([20.0, -20.0] + [0.0] * 8))
    assert np.allclose(iq[:2], [29.9, -29.9]) and n == 2


# --- driver against the fake -------------------------------------------------------------------
class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def params(**kw):
    return resolve(NODE_NAME, DRIVER_PARAMS, kw, require_all=False)


def make(faults=None, **kw):
    chain = FakeBearChain(faults=faults)
    bus = bp.BearBus(LoopbackTransport(chain), timeout_s=0.0005, retries=1)
    clock = Clock()
    drv = BearDriver(bus, params(**kw), clock=clock)
    return chain, bus, drv, clock


def command(q=None, tau=None, kp=20.0, kd=1.0, mode=MODE_DIRECT_FORCE):
    return ActuatorCommand(mode, np.zeros(N) if q is None else q, np.zeros(N), np.zeros(N) if tau is None else tau,
                           np.full(N, kp), np.full(N, kd))


def run(chain, drv, clock, cycles, cmd=None, dt=0.001):
    for _ in range(cycles):
        if cmd is not None:
            drv.set_command(cmd, clock.t)
        drv.cycle()
        chain.advance(dt)
        clock.t += dt


def test_startup_enters_direct_force_with_torques_off():
    chain, _bus, drv, _clock = make()
    drv.startup()
    assert drv.state == STANDBY
    for m in chain.motors.values():
        assert m.cfg[bp.Cfg.MODE] == bp.MODE_DIRECT_FORCE and m.stat[bp.Stat.TORQUE_ENABLE] == 0


def test_missing_motor_is_a_clear_startup_error():
    chain, _bus, drv, _clock = make(faults=Faults(vanished={4}))
    with pytest.raises(StartupError, match=r"id 4 \(knee_pitch_r\)"):
        drv.startup()


def test_tracks_a_joint_target_through_the_transmission():
    chain, _bus, drv, clock = make()
    drv.startup()
    q_goal = np.array([0.1, 0.3, -0.1, -0.6, 0.3, -0.1, 0.3, 0.1, -0.6, 0.3])
    run(chain, drv, clock, 1500, command(q_goal, kp=20.0, kd=1.0))
    assert drv.state == RUNNING
    assert np.allclose(drv.reading.q, q_goal, atol=2e-3)


def test_feedforward_torque_reaches_the_motors_as_iq():
    chain, _bus, drv, clock = make()
    drv.startup()
    tau = np.linspace(-2.0, 2.0, N)
    cmd = command(tau=tau, kp=0.0, kd=0.0)
    drv.set_command(cmd, clock.t)
    drv.cycle()
    iq = np.array([chain.motors[i].stat[bp.Stat.GOAL_IQ] for i in range(1, 11)])
    assert np.allclose(iq, drv.tx.motor_torque(tau) / 0.35, atol=1e-5)


def test_stale_command_damps_within_the_timeout_plus_one_cycle():
    chain, _bus, drv, clock = make(command_timeout_s=0.02)
    drv.startup()
    run(chain, drv, clock, 50, command())
    assert drv.state == RUNNING
    t_last = clock.t - 0.001
    while drv.state == RUNNING and clock.t < 1.0:
        run(chain, drv, clock, 1)
    assert drv.state == DAMPING
    assert clock.t - t_last <= 0.02 + 0.002
    assert all(m.stat[bp.Stat.TORQUE_ENABLE] == bp.TORQUE_DAMPING for m in chain.motors.values())
    run(chain, drv, clock, 5, command())  # fresh commands re-enable
    assert drv.state == RUNNING


def test_damping_command_damps():
    chain, _bus, drv, clock = make()
    drv.startup()
    run(chain, drv, clock, 5, command())
    run(chain, drv, clock, 2, ActuatorCommand(mode=MODE_DAMPING))
    assert drv.state == DAMPING


def test_one_percent_corrupted_replies_are_detected_and_survived():
    chain, bus, drv, clock = make(faults=Faults(corrupt_rate=0.01), max_failed_cycles=9)
    drv.startup()
    run(chain, drv, clock, 2000, command())
    assert drv.state == RUNNING
    assert bus.stats.bad_checksum > 50  # ~1 % of 10 replies x 2000 cycles
    assert drv.stats.failed_cycles < 20  # the retry recovers almost every one


def test_vanished_motor_faults_to_damping_after_the_allowed_failures():
    chain, _bus, drv, clock = make(max_failed_cycles=9)
    drv.startup()
    run(chain, drv, clock, 20, command())
    chain.faults.vanished = {7}
    run(chain, drv, clock, 9, command())
    assert drv.state == RUNNING  # nine failures are tolerated
    run(chain, drv, clock, 1, command())
    assert drv.state == FAULT
    assert all(m.stat[bp.Stat.TORQUE_ENABLE] == bp.TORQUE_DAMPING for m in chain.motors.values())


def test_estop_stops_all_writes_until_released_and_rearmed():
    chain, _bus, drv, clock = make()
    drv.startup()
    run(chain, drv, clock, 20, command())
    chain.faults.estop = True
    run(chain, drv, clock, 2, command())
    assert drv.state == ESTOP
    goals = [m.stat[bp.Stat.GOAL_IQ] for m in chain.motors.values()]
    run(chain, drv, clock, 50, command(tau=np.ones(N), kp=0.0, kd=0.0))
    assert [m.stat[bp.Stat.GOAL_IQ] for m in chain.motors.values()] == goals  # nothing written
    assert drv.state == ESTOP
    chain.faults.estop = False
    run(chain, drv, clock, 200, command())
    assert drv.state == ESTOP and "released" in drv.reason  # waits for the re-arm
    assert drv.arm()
    run(chain, drv, clock, 3, command())
    assert drv.state == RUNNING


def test_overtemperature_damps():
    chain, _bus, drv, clock = make(temperature_max=80.0, estop_poll_hz=100.0)
    drv.startup()
    run(chain, drv, clock, 10, command())
    chain.faults.overheat = {3}
    run(chain, drv, clock, 200, command())
    assert drv.stats.damping_entries >= 1 and "C" in [r for _t, s, r in drv.stats.state_changes if s == DAMPING][0]


def test_velocity_limit_damps():
    chain, _bus, drv, clock = make(velocity_max=2.0)
    drv.startup()
    run(chain, drv, clock, 10, command())
    chain.motors[1].stat[bp.Stat.PRESENT_VELOCITY] = 5.0
    run(chain, drv, clock, 1, command())
    assert drv.state == DAMPING and "velocity limit" in drv.reason


def test_position_limit_clamps_the_target():
    chain, _bus, drv, clock = make()
    drv.startup()
    q = np.zeros(N)
    q[3] = 1.0  # knee_pitch_r above its 0.0 limit
    drv.set_command(command(q), clock.t)
    drv.cycle()
    goal_b = np.array([chain.motors[i].stat[bp.Stat.GOAL_POSITION] for i in range(1, 11)])
    assert drv.tx.joint_position(goal_b)[3] == pytest.approx(0.0, abs=1e-6)


def test_shutdown_always_writes_damping():
    chain, _bus, drv, clock = make()
    drv.startup()
    run(chain, drv, clock, 10, command())
    drv.shutdown()
    assert all(m.stat[bp.Stat.TORQUE_ENABLE] == bp.TORQUE_DAMPING for m in chain.motors.values())


def test_bulk_over_a_pty_with_pyserial():
    serial = pytest.importorskip("serial")
    chain = FakeBearChain()
    server = PtyServer(chain).start()
    try:
        port = serial.Serial(server.port, 8_000_000, timeout=0.0005)
        bus = bp.BearBus(port, timeout_s=0.01, retries=2)
        assert bus.ping(5) == 0x80
        chain.motors[5].stat[bp.Stat.PRESENT_POSITION] = 0.75
        got = bus.bulk(list(range(1, 11)), [bp.Stat.PRESENT_POSITION], [bp.Stat.GOAL_IQ], [(0.5,)] * 10)
        assert got is not None and got[5][1][0] == pytest.approx(0.75)
        assert chain.motors[9].stat[bp.Stat.GOAL_IQ] == pytest.approx(0.5)
        port.close()
    finally:
        server.close()


# --- sensing board --------------------------------------------------------------------------------
def test_sensor_frames_round_trip_and_corruption_is_dropped():
    f1 = sensor_frame(7, 123456, [0.1, -0.2, 0.3], [0.0, 0.5, 9.81], [True, False, False, True])
    f2 = bytearray(sensor_frame(8, 124456, [0.0] * 3, [0.0] * 3, [False] * 4))
    f2[10] ^= 0xFF
    f3 = sensor_frame(10, 125456, [0.0] * 3, [0.0] * 3, [False] * 4)
    p = SensorFrameParser()
    out = p.feed(b"\x01" + f1[:5]) + p.feed(f1[5:] + bytes(f2) + f3)
    assert len(out) == 2 and out[0][0] == 7 and out[0][1] == 123456
    assert np.allclose(out[0][2], [0.1, -0.2, 0.3], atol=1e-6) and list(out[0][4]) == [True, False, False, True]
    assert p.bad_checksum >= 1 and p.dropped_seq == 2
