"""BEAR protocol, transmission, driver core, bus thread, read-only check and sensing board against
the fake chain (no DDS). The fake behaves like the real BEAR where a driver can get it wrong
(bear_protocol.md, Corrections): ping data, the bit-3 latch, mode written alone, limits that
make a command ignored, the watchdog only in mode 0, an undocumented force-gain unit."""

import math
import struct
import threading
import time

import numpy as np
import pytest

from bruce_bear_driver import protocol as bp
from bruce_bear_driver.bus_loop import BusLoop
from bruce_bear_driver.config import DRIVER_PARAMS, NODE_NAME
from bruce_bear_driver.driver import DAMPING, ESTOP, FAULT, RUNNING, STANDBY, BearDriver, StartupError
from bruce_bear_driver.fake_bus import (
    FIRMWARE_VERSION,
    SAVED_CFG,
    FakeBearChain,
    Faults,
    LoopbackTransport,
    PtyServer,
    sensor_frame,
)
from bruce_bear_driver.sensor_board import ImuAverager, SensorFrameParser, SensorReader
from bruce_bear_driver.transmission import Transmission
from bruce_common.params import resolve
from bruce_description import model as desc
from bruce_description.joint_command import MODE_DAMPING, MODE_DIRECT_FORCE, ActuatorCommand

N = desc.N_JOINTS
IDS = list(range(1, 11))
Cfg, Stat = bp.Cfg, bp.Stat


# --- packets -----------------------------------------------------------------------------------
def test_packets_match_hand_computed_bytes():
    # ping id 1: 1 + 2 + 1 = 4 -> 255 - 4 = 0xFB
    assert bp.instruction(1, bp.PING) == bytes.fromhex("FFFF010201FB")
    # read present_position of id 3: 3 + 3 + 2 + 9 = 17 -> 0xEE
    assert bp.instruction(3, bp.READ_STAT, bytes([0x09])) == bytes.fromhex("FFFF03030209EE")
    # a no-error status reply of id 1: 1 + 2 + 0x80 = 131 -> 0x7C
    assert bp.status_packet(1, 0x80) == bytes.fromhex("FFFF0102807C")
    # write goal_iq = 1.0 A to id 2: float32 LE of 1.0 = 00 00 80 3F
    pkt = bp.instruction(2, bp.WRITE_STAT, bp.write_params([(bp.Stat.GOAL_IQ, 1.0)], bp.Stat.INTEGER))
    assert pkt[:6] == bytes.fromhex("FFFF02070303") and pkt[6:10] == bytes.fromhex("0000803F")
    assert pkt[-1] == 255 - (2 + 7 + 3 + 3 + 0x80 + 0x3F) % 256


class ScriptedTransport:
    """pyserial-like: every write is answered with the next scripted reply."""

    def __init__(self, replies):
        self.replies = list(replies)
        self.rx = bytearray()
        self.written = []

    def write(self, data):
        self.written.append(bytes(data))
        if self.replies:
            self.rx += self.replies.pop(0)
        return len(data)

    def read(self, n=1):
        out = bytes(self.rx[:n])
        del self.rx[:n]
        return out

    @property
    def in_waiting(self):
        return len(self.rx)

    def reset_input_buffer(self):
        self.rx.clear()


def test_ping_reply_with_four_data_bytes_is_accepted():
    # a real BEAR's ping status: FF FF 01 06 80 | 01 06 02 00 | CHK, 1 + 6 + 0x80 + 1 + 6 + 2 = 144 -> 0x6F
    bus = bp.BearBus(ScriptedTransport([bytes.fromhex("FFFF010680010602006F")]), timeout_s=0.01, retries=0)
    reply = bus.ping(1)
    assert reply is not None and reply.error == 0x80 and reply.data == bytes.fromhex("01060200")
    assert reply.version == 0x00020601
    # and an empty one (other firmware) too: any length
    bus = bp.BearBus(ScriptedTransport([bytes.fromhex("FFFF0102807C")]), timeout_s=0.01, retries=0)
    assert bus.ping(1).data == b""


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


def test_current_is_clamped_below_the_limit():
    tx = Transmission(i_max=30.0, i_margin=0.1)
    iq, n = tx.iq(np.array([20.0, -20.0] + [0.0] * 8))
    assert np.allclose(iq[:2], [29.9, -29.9]) and n == 2


# --- the fake behaves like the real BEAR -------------------------------------------------------------
def fake_bus(chain, **kw):
    return bp.BearBus(LoopbackTransport(chain), timeout_s=kw.pop("timeout_s", 0.0005), retries=kw.pop("retries", 1))


def test_fake_torque_enable_3_latches_bit_3_until_0_is_written():
    chain = FakeBearChain()
    bus = fake_bus(chain)
    te = lambda: chain.motors[2].stat[Stat.TORQUE_ENABLE]  # noqa: E731
    bus.write(2, [(Stat.TORQUE_ENABLE, bp.TORQUE_DAMPING)])
    assert bus.ping(2).error & bp.ERR_ESTOP and te() == bp.TORQUE_DAMPING
    bus.write(2, [(Stat.TORQUE_ENABLE, bp.TORQUE_ENABLED)])  # 1 after 3 does not re-enable
    assert bus.ping(2).error & bp.ERR_ESTOP and te() == bp.TORQUE_DAMPING
    bus.write(2, [(Stat.TORQUE_ENABLE, bp.TORQUE_DISABLED)])  # only 0 clears
    assert bus.ping(2).error == bp.ERR_ALWAYS and te() == bp.TORQUE_DISABLED
    bus.write(2, [(Stat.TORQUE_ENABLE, bp.TORQUE_ENABLED)])
    assert te() == bp.TORQUE_ENABLED
    chain.faults.estop = True  # a held E-stop: 0 does not clear it
    assert bus.ping(2).error & bp.ERR_ESTOP
    bus.write(2, [(Stat.TORQUE_ENABLE, bp.TORQUE_DISABLED)])
    assert bus.ping(2).error & bp.ERR_ESTOP
    chain.faults.estop = False  # released: still latched until 0
    assert bus.ping(2).error & bp.ERR_ESTOP
    bus.write(2, [(Stat.TORQUE_ENABLE, bp.TORQUE_DISABLED)])
    assert bus.ping(2).error == bp.ERR_ALWAYS


def test_fake_takes_mode_and_watchdog_only_when_written_alone():
    chain = FakeBearChain()
    bus = fake_bus(chain)
    bus.write(1, [(Cfg.MODE, 3), (Cfg.LIMIT_I_MAX, 20.0), (Cfg.WATCHDOG_TIMEOUT, 5000)], cfg=True)
    m = chain.motors[1]
    assert m.cfg[Cfg.MODE] == SAVED_CFG[Cfg.MODE] and m.cfg[Cfg.WATCHDOG_TIMEOUT] == SAVED_CFG[Cfg.WATCHDOG_TIMEOUT]
    assert m.cfg[Cfg.LIMIT_I_MAX] == 20.0  # the others in the packet are written
    bus.write(1, [(Cfg.MODE, 3)], cfg=True)
    assert bus.read(1, [Cfg.MODE], cfg=True)[1] == [3.0]


def test_fake_watchdog_acts_only_in_torque_mode():
    chain = FakeBearChain()
    bus = fake_bus(chain)
    for mid, mode in ((1, bp.MODE_TORQUE), (2, bp.MODE_DIRECT_FORCE)):
        bus.write(mid, [(Cfg.MODE, mode)], cfg=True)
        bus.write(mid, [(Cfg.WATCHDOG_TIMEOUT, 10000)], cfg=True)  # 10 ms
        bus.write(mid, [(Stat.TORQUE_ENABLE, bp.TORQUE_ENABLED)])
    for _ in range(20):  # 20 ms without a packet
        chain.advance(0.001)
    assert chain.motors[1].latched and bus.ping(1).error & bp.ERR_ESTOP
    assert not chain.motors[2].latched and chain.motors[2].stat[Stat.TORQUE_ENABLE] == bp.TORQUE_ENABLED


def test_fake_ignores_goals_beyond_its_limits():
    chain = FakeBearChain()
    bus = fake_bus(chain)
    m = chain.motors[1]
    bus.write(1, [(Stat.GOAL_IQ, 5.0), (Stat.GOAL_VELOCITY, 1.0)])
    assert m.stat[Stat.GOAL_IQ] == 5.0 and m.ignored == 0
    bus.write(1, [(Stat.GOAL_IQ, 1.0), (Stat.GOAL_VELOCITY, SAVED_CFG[Cfg.LIMIT_VEL_MAX] + 1.0)])
    assert m.stat[Stat.GOAL_IQ] == 5.0 and m.ignored == 1  # the whole command is ignored
    bus.bulk([1], [], [Stat.GOAL_IQ], [(SAVED_CFG[Cfg.LIMIT_I_MAX] + 1.0,)])
    assert m.stat[Stat.GOAL_IQ] == 5.0 and m.ignored == 2


# --- driver against the fake -------------------------------------------------------------------
class Clock:
    def __init__(self):
        self.t = 0.0
        self.on_sleep = None

    def __call__(self):
        return self.t

    def sleep(self, dt):
        self.t += dt
        if self.on_sleep is not None:
            self.on_sleep(self.t)


def params(**kw):
    return resolve(NODE_NAME, DRIVER_PARAMS, kw, require_all=False)


class LoggingTransport(LoopbackTransport):
    """LoopbackTransport that keeps every packet written (for the start-up sequence)."""

    def __init__(self, chain, clock):
        super().__init__(chain, clock)
        self.sent = []

    def write(self, data):
        self.sent.append(bytes(data))
        return super().write(data)


def make(faults=None, unit="torque", transport=None, **kw):
    chain = FakeBearChain(faults=faults, force_gain_unit=unit)
    clock = Clock()
    t = (transport or LoggingTransport)(chain, clock)
    bus = bp.BearBus(t, timeout_s=0.0005, retries=1)
    drv = BearDriver(bus, params(**kw), clock=clock, sleep=clock.sleep)
    return chain, bus, drv, clock


def command(q=None, tau=None, kp=20.0, kd=1.0, mode=MODE_DIRECT_FORCE, dq=None):
    return ActuatorCommand(mode, np.zeros(N) if q is None else q, np.zeros(N) if dq is None else dq,
                           np.zeros(N) if tau is None else tau, np.full(N, kp), np.full(N, kd))


def run(chain, drv, clock, cycles, cmd=None, dt=0.001):
    for _ in range(cycles):
        if cmd is not None:
            drv.set_command(cmd, clock.t)
        drv.cycle()
        chain.advance(dt)
        clock.t += dt


def decode(packet):
    """(motor id, instruction, [(register, raw value)]) of an instruction packet."""
    p = packet[5:-1]
    return packet[2], packet[4], [(p[k], p[k + 1:k + 5]) for k in range(0, len(p) - 4, 5)]


def test_startup_writes_mode_alone_then_gains_and_limits_and_reads_them_back():
    chain, bus, drv, _clock = make()
    drv.startup()
    assert drv.state == STANDBY
    p = drv.p
    for k, m in enumerate(chain.motors[i] for i in IDS):  # the fake's registers, not the driver's idea of them
        assert m.cfg[Cfg.MODE] == bp.MODE_DIRECT_FORCE and m.stat[Stat.TORQUE_ENABLE] == bp.TORQUE_DISABLED
        assert [m.cfg[r] for r in (Cfg.P_ID, Cfg.I_ID, Cfg.D_ID)] == pytest.approx(p["id_gains"])
        assert [m.cfg[r] for r in (Cfg.P_IQ, Cfg.I_IQ, Cfg.D_IQ)] == pytest.approx(p["iq_gains"])
        assert [m.cfg[r] for r in (Cfg.P_VEL, Cfg.I_VEL, Cfg.D_VEL)] == pytest.approx(p["velocity_gains"])
        assert [m.cfg[r] for r in (Cfg.P_POS, Cfg.I_POS, Cfg.D_POS)] == pytest.approx(p["position_gains"])
        assert [m.cfg[r] for r in (Cfg.P_FORCE, Cfg.I_FORCE, Cfg.D_FORCE)] == pytest.approx([0.0, 0.0, 1.0])
        assert m.cfg[Cfg.LIMIT_POS_MIN] == pytest.approx(p["motor_position_min"][k])
        assert m.cfg[Cfg.LIMIT_POS_MAX] == pytest.approx(p["motor_position_max"][k])
        assert m.cfg[Cfg.LIMIT_VEL_MAX] == pytest.approx(p["motor_velocity_max"])
        assert m.cfg[Cfg.LIMIT_I_MAX] == pytest.approx(p["i_max"])
    # the order on the wire, per step for every motor
    steps = []
    for pkt in bus.t.sent:
        mid, inst, pairs = decode(pkt)
        regs = tuple(r for r, _ in pairs)
        if inst == bp.WRITE_CFG and Cfg.MODE in regs:
            assert regs == (Cfg.MODE,), "mode must be written alone"
        label = {bp.PING: "ping", bp.READ_CFG: "read_cfg", bp.BULK_COMM: "bulk"}.get(inst)
        if inst == bp.WRITE_STAT:
            label = f"te{struct.unpack('<I', pairs[0][1])[0]}"
        elif inst == bp.WRITE_CFG:
            label = {Cfg.MODE: "mode", Cfg.P_ID: "loop_gains", Cfg.P_FORCE: "force_gains",
                     Cfg.LIMIT_POS_MIN: "limits"}[regs[0]]
        if not steps or steps[-1] != label:
            steps.append(label)
    assert steps == ["ping", "te0", "ping", "mode", "read_cfg", "mode", "read_cfg", "mode", "read_cfg", "mode",
                     "read_cfg", "mode", "read_cfg", "mode", "read_cfg", "mode", "read_cfg", "mode", "read_cfg",
                     "mode", "read_cfg", "mode", "read_cfg", "loop_gains", "force_gains", "limits", "read_cfg",
                     "bulk"]
    assert not any(m.ignored for m in chain.motors.values())


def test_mode_is_read_back_and_rewritten_or_start_up_refuses():
    chain, _bus, drv, _clock = make(faults=Faults(ignore_mode_writes={3: 1}))
    drv.startup()  # the first write was not taken: read back, written again
    assert drv.state == STANDBY and chain.motors[3].cfg[Cfg.MODE] == bp.MODE_DIRECT_FORCE
    chain, _bus, drv, _clock = make(faults=Faults(ignore_mode_writes={3: 99}))
    with pytest.raises(StartupError, match=r"id 3 \(hip_roll_r\): mode reads back 0"):
        drv.startup()


def test_missing_motor_is_a_clear_startup_error():
    chain, _bus, drv, _clock = make(faults=Faults(vanished={4}))
    with pytest.raises(StartupError, match=r"id 4 \(knee_pitch_r\)"):
        drv.startup()


def test_estop_pressed_at_startup_released_then_armed():
    chain, bus, drv, clock = make(faults=Faults(estop=True), estop_wait_s=5.0, estop_poll_hz=10.0)
    release_at = 0.35

    def release(t):
        if t >= release_at:
            chain.faults.estop = False

    clock.on_sleep = release
    drv.startup()  # waits (on the fake clock), writing 0 until the latch clears
    assert drv.state == STANDBY and release_at <= clock.t < release_at + 0.2
    assert any(s == ESTOP for _t, s, _r in drv.stats.state_changes)
    assert all(not m.latched for m in chain.motors.values())
    run(chain, drv, clock, 5, command())
    assert drv.state == RUNNING
    assert all(m.stat[Stat.TORQUE_ENABLE] == bp.TORQUE_ENABLED for m in chain.motors.values())


def test_estop_held_at_startup_times_out_within_the_wait():
    chain, _bus, drv, clock = make(faults=Faults(estop=True), estop_wait_s=1.0, estop_poll_hz=10.0)
    with pytest.raises(StartupError, match="E-stop still engaged after 1.0 s"):
        drv.startup()
    assert 1.0 <= clock.t <= 1.0 + 0.1 + 1e-9


def test_tracks_a_joint_target_through_the_transmission():
    chain, _bus, drv, clock = make()
    drv.startup()
    q_goal = np.array([0.1, 0.3, -0.1, -0.6, 0.3, -0.1, 0.3, 0.1, -0.6, 0.3])
    run(chain, drv, clock, 1500, command(q_goal, kp=20.0, kd=1.0))
    assert drv.state == RUNNING
    assert np.allclose(drv.reading.q, q_goal, atol=2e-3)


@pytest.mark.parametrize("unit", ["torque", "current"])
def test_commanded_stiffness_is_exact_whatever_the_force_gain_unit(unit):
    chain, _bus, drv, clock = make(unit=unit)
    drv.startup()
    load = 1.0  # N m on motor 1 (hip yaw = -b1: -1 N m on the joint)
    chain.motors[1].load = load
    kp = 20.0
    run(chain, drv, clock, 2000, command(kp=kp, kd=1.0))
    # static equilibrium of the joint PD alone: kp (0 - q) - load = 0
    assert drv.reading.q[0] == pytest.approx(-load / kp, abs=5e-4)
    assert np.allclose(drv.reading.q[1:], 0.0, atol=5e-4)


def test_feedforward_torque_reaches_the_motors_as_iq():
    chain, _bus, drv, clock = make()
    drv.startup()
    tau = np.linspace(-2.0, 2.0, N)
    cmd = command(tau=tau, kp=0.0, kd=0.0)
    drv.set_command(cmd, clock.t)
    drv.cycle()
    assert np.allclose(chain.registers(Stat.GOAL_IQ), drv.tx.motor_torque(tau) / 0.35, atol=1e-5)


def test_damping_is_mode_3_with_torque_enabled_and_fresh_commands_run_again():
    chain, _bus, drv, clock = make(command_timeout_s=0.02)
    drv.startup()
    tau = np.full(N, 0.5)
    run(chain, drv, clock, 50, command(tau=tau, kp=0.0, kd=0.0))
    assert drv.state == RUNNING
    t_last = clock.t - 0.001
    while drv.state == RUNNING and clock.t < 1.0:
        run(chain, drv, clock, 1)
    assert drv.state == DAMPING
    assert clock.t - t_last <= 0.02 + 0.002
    for m in chain.motors.values():  # damping: no latch, torque on, zero goals, -D v from the motor itself
        assert not m.latched and m.stat[Stat.TORQUE_ENABLE] == bp.TORQUE_ENABLED
        assert m.stat[Stat.GOAL_IQ] == 0.0 and m.stat[Stat.GOAL_VELOCITY] == 0.0
        assert chain.torque(m, m.pos, 2.0) == pytest.approx(-drv.p["damping_kd"] * 2.0)
    run(chain, drv, clock, 5, command(tau=tau, kp=0.0, kd=0.0))  # fresh commands: running again
    assert drv.state == RUNNING
    assert np.allclose(chain.registers(Stat.GOAL_IQ), drv.tx.motor_torque(tau) / 0.35, atol=1e-5)
    assert all(m.stat[Stat.TORQUE_ENABLE] == bp.TORQUE_ENABLED for m in chain.motors.values())
    run(chain, drv, clock, 300, command(tau=tau, kp=0.0, kd=0.0))  # past several torque_enable polls
    assert drv.state == RUNNING, drv.reason


def test_damping_command_damps():
    chain, _bus, drv, clock = make()
    drv.startup()
    run(chain, drv, clock, 5, command())
    run(chain, drv, clock, 2, ActuatorCommand(mode=MODE_DAMPING))
    assert drv.state == DAMPING


def test_command_beyond_a_limit_is_clamped_so_the_bear_takes_it():
    chain, _bus, drv, clock = make(velocity_max=200.0)
    drv.startup()
    tau = np.zeros(N)
    tau[0] = 50.0  # hip yaw: -50 N m on motor 1 = -143 A, far over i_max
    run(chain, drv, clock, 3, command(tau=tau, kp=0.0, kd=0.0))
    m1 = chain.motors[1]
    assert m1.stat[Stat.GOAL_IQ] == pytest.approx(-(drv.p["i_max"] - drv.p["i_margin"]))
    assert drv.stats.clamped_current > 0
    # a motor moving faster than limit_velocity_max: the goal velocity written stays inside it
    m1.stat[Stat.PRESENT_VELOCITY] = drv.p["motor_velocity_max"] + 10.0
    tau[0] = -1.0
    drv.set_command(command(tau=tau, kp=0.0, kd=0.0), clock.t)
    drv.cycle()  # reads the fast motor
    drv.cycle()  # goals from that reading
    limit = drv.p["motor_velocity_max"] - drv.p["velocity_margin"]
    assert m1.stat[Stat.GOAL_VELOCITY] == pytest.approx(limit)
    assert m1.stat[Stat.GOAL_IQ] == pytest.approx(1.0 / 0.35)  # taken
    # dq_ref beyond the limit is not written as a goal velocity either
    run(chain, drv, clock, 3, command(kp=0.0, kd=0.0, dq=np.full(N, 80.0)))
    assert not any(m.ignored for m in chain.motors.values())


def test_one_percent_corrupted_replies_are_detected_and_survived():
    chain, bus, drv, clock = make(faults=Faults(corrupt_rate=0.01), max_failed_cycles=9)
    drv.startup()
    run(chain, drv, clock, 2000, command())
    assert drv.state == RUNNING
    assert bus.stats.bad_checksum > 50  # ~1 % of 10 replies x 2000 cycles
    # a cycle fails when both attempts hit a corrupted reply: p = (1 - 0.99^10)^2 = 0.9 % -> ~18 of 2000
    assert drv.stats.failed_cycles < 40


def test_vanished_motor_faults_to_damping_then_rearms():
    chain, _bus, drv, clock = make(max_failed_cycles=9)
    drv.startup()
    run(chain, drv, clock, 20, command(tau=np.full(N, 0.5), kp=0.0, kd=0.0))
    chain.faults.vanished = {7}
    run(chain, drv, clock, 9, command())
    assert drv.state == RUNNING  # nine failures are tolerated
    run(chain, drv, clock, 1, command())
    assert drv.state == FAULT
    for m in chain.motors.values():
        assert m.stat[Stat.TORQUE_ENABLE] == bp.TORQUE_ENABLED and m.stat[Stat.GOAL_IQ] == 0.0 and not m.latched
    assert not drv.arm()  # still missing
    chain.faults.vanished = set()
    assert drv.arm() and drv.state == STANDBY
    run(chain, drv, clock, 3, command())
    assert drv.state == RUNNING


def test_estop_stops_all_writes_until_released_and_rearmed():
    chain, _bus, drv, clock = make()
    drv.startup()
    run(chain, drv, clock, 20, command())
    chain.faults.estop = True
    run(chain, drv, clock, 2, command())
    assert drv.state == ESTOP
    goals = chain.registers(Stat.GOAL_IQ)
    writes = chain.bulk_writes
    run(chain, drv, clock, 50, command(tau=np.ones(N), kp=0.0, kd=0.0))
    assert np.array_equal(chain.registers(Stat.GOAL_IQ), goals) and chain.bulk_writes == writes  # nothing written
    assert drv.state == ESTOP
    assert not drv.arm() and "still engaged" in drv.reason  # held: the 0 does not clear the latch
    chain.faults.estop = False
    run(chain, drv, clock, 200, command())
    assert drv.state == ESTOP  # released, but latched in the motors until the re-arm writes 0
    assert drv.arm() and drv.state == STANDBY
    run(chain, drv, clock, 3, command())
    assert drv.state == RUNNING
    assert all(m.stat[Stat.TORQUE_ENABLE] == bp.TORQUE_ENABLED for m in chain.motors.values())


def test_overtemperature_damps():
    chain, _bus, drv, clock = make(temperature_max=80.0, estop_poll_hz=100.0)
    drv.startup()
    run(chain, drv, clock, 10, command())
    chain.faults.overheat = {3}
    run(chain, drv, clock, 200, command())
    assert drv.stats.damping_entries >= 1 and "C" in [r for _t, s, r in drv.stats.state_changes if s == DAMPING][0]


def test_velocity_limit_damps():
    chain, _bus, drv, clock = make(velocity_max=2.0, encoder_filter_weight=0.0)
    drv.startup()
    run(chain, drv, clock, 10, command())
    chain.motors[1].stat[Stat.PRESENT_VELOCITY] = 5.0
    run(chain, drv, clock, 1, command())
    assert drv.state == DAMPING and "velocity limit" in drv.reason


def test_position_limit_clamps_the_target():
    chain, _bus, drv, clock = make()
    drv.startup()
    q = np.zeros(N)
    q[3] = 1.0  # knee_pitch_r above its 0.0 limit
    drv.set_command(command(q), clock.t)
    drv.cycle()
    goal_b = chain.registers(Stat.GOAL_POSITION)
    assert drv.tx.joint_position(goal_b)[3] == pytest.approx(0.0, abs=1e-6)


def test_shutdown_always_writes_damping_without_the_latch():
    chain, _bus, drv, clock = make()
    drv.startup()
    run(chain, drv, clock, 10, command(tau=np.full(N, 0.5), kp=0.0, kd=0.0))
    drv.shutdown()
    for m in chain.motors.values():
        assert m.stat[Stat.TORQUE_ENABLE] == bp.TORQUE_ENABLED and not m.latched
        assert m.stat[Stat.GOAL_IQ] == 0.0 and m.stat[Stat.GOAL_VELOCITY] == 0.0


def test_encoder_filter_weights_the_old_sample_on_position_velocity_and_iq():
    chain, _bus, drv, clock = make(encoder_filter_weight=0.9)
    drv.startup()  # the first reading is taken as is (all zero)
    m = chain.motors[1]  # hip yaw: q = -b1
    m.stat[Stat.PRESENT_POSITION], m.stat[Stat.PRESENT_VELOCITY], m.stat[Stat.PRESENT_IQ] = 1.0, 2.0, 3.0
    r = drv.cycle()
    assert r.q[0] == pytest.approx(-0.1) and r.dq[0] == pytest.approx(-0.2)
    assert r.tau[0] == pytest.approx(-0.1 * 3.0 * 0.35)
    r = drv.cycle()  # 0.9 * 0.1 + 0.1 * 1
    assert r.q[0] == pytest.approx(-0.19) and r.dq[0] == pytest.approx(-0.38)
    chain, _bus, drv, clock = make(encoder_filter_weight=0.0)  # off
    drv.startup()
    chain.motors[1].stat[Stat.PRESENT_POSITION] = 1.0
    assert drv.cycle().q[0] == pytest.approx(-1.0)


BULK_REPLY_SIZE = len(bp.status_packet(10, bp.ERR_ALWAYS, bytes(12)))  # 3 registers read


class StaleReplyTransport(LoggingTransport):
    """With ``inject``, each bulk's replies are preceded by motor 10's reply to the previous
    bulk: a reply that came late, after that transaction had timed out."""

    previous = None
    inject = False

    def write(self, data):
        n = super().write(data)
        if data[4] == bp.BULK_COMM:
            fresh = bytes(self.rx)
            if self.inject and self.previous:
                self.rx = bytearray(self.previous + fresh)
            self.previous = fresh[-BULK_REPLY_SIZE:]
        return n


def test_a_late_reply_from_an_earlier_transaction_is_not_taken():
    chain, bus, drv, clock = make(transport=StaleReplyTransport, encoder_filter_weight=0.0)
    drv.startup()
    chain.motors[10].stat[Stat.PRESENT_POSITION] = 0.5  # what the late reply says
    drv.cycle()
    bus.t.inject = True
    chain.motors[10].stat[Stat.PRESENT_POSITION] = 0.25  # now
    drv.cycle()
    assert drv.reading.q[9] == pytest.approx(-0.25)  # left ankle = -(b9 + b10): the fresh reply, not the late one
    assert bus.stats.stale >= 1


class TruncatingTransport(LoggingTransport):
    """The next ``truncate`` bulk reply streams lose their last bytes (a partial reply)."""

    truncate = 0

    def write(self, data):
        n = super().write(data)
        if self.truncate and data[4] == bp.BULK_COMM:
            self.truncate -= 1
            del self.rx[-3:]
        return n


def test_a_partial_reply_is_retried_and_never_trusted():
    chain, bus, drv, clock = make(transport=TruncatingTransport)
    drv.startup()
    bus.t.truncate = 1
    assert drv.cycle() is not None  # the retry got it
    assert bus.stats.timeouts >= 1 and bus.stats.retries >= 1
    bus.t.truncate = 2  # both attempts partial: the cycle fails, counted, no exception
    assert drv.cycle() is None and drv.stats.failed_cycles == 1


class SlowWriteTransport(LoggingTransport):
    """Raises pyserial's write timeout for the next ``fail`` writes."""

    fail = 0

    def write(self, data):
        if self.fail:
            self.fail -= 1
            serial = pytest.importorskip("serial")
            raise serial.SerialTimeoutException("Write timeout")
        return super().write(data)


def test_serial_write_timeout_is_retried_and_counted():
    chain, bus, drv, clock = make(transport=SlowWriteTransport, max_failed_cycles=3)
    drv.startup()
    run(chain, drv, clock, 5, command())
    bus.t.fail = 1
    assert drv.cycle() is not None  # retried within the transaction: the cycle did not fail
    assert bus.stats.write_timeouts == 1 and drv.stats.failed_cycles == 0 and drv.state == RUNNING
    bus.t.fail = 10 ** 6  # a port that stays blocked: cycles fail (bounded), the driver faults, nothing raises
    for _ in range(5):
        assert drv.cycle() is None
    assert drv.state == FAULT and bus.stats.write_failures > 0
    bus.t.fail = 0


def test_bulk_over_a_pty_with_pyserial():
    serial = pytest.importorskip("serial")
    chain = FakeBearChain()
    server = PtyServer(chain).start()
    try:
        port = serial.Serial(server.port, 8_000_000, timeout=0.0005, write_timeout=0.01)
        bus = bp.BearBus(port, timeout_s=0.05, retries=2)
        reply = bus.ping(5)
        assert reply.error == 0x80 and reply.version == FIRMWARE_VERSION
        chain.motors[5].stat[Stat.PRESENT_POSITION] = 0.75
        got = bus.bulk(IDS, [Stat.PRESENT_POSITION], [Stat.GOAL_IQ], [(0.5,)] * 10)
        assert got is not None and got[5][1][0] == pytest.approx(0.75)
        assert chain.motors[9].stat[Stat.GOAL_IQ] == pytest.approx(0.5)
        port.close()
    finally:
        server.close()


# --- the bus thread -----------------------------------------------------------------------------
def test_bus_loop_publishes_the_newest_reading_at_its_rate():
    chain, _bus, drv, clock = make()
    drv.startup()
    seen = []
    loop = BusLoop(drv, threading.Lock(), bus_rate_hz=1000.0, publish_rate_hz=500.0,
                   publish=lambda r: seen.append(r is drv.reading), clock=clock,
                   sleep=lambda dt: (chain.advance(dt), clock.sleep(dt)))
    loop.run(max_cycles=200)
    assert drv.stats.cycles == 200 and loop.published == 100
    assert all(seen)  # the reading of that very cycle
    loop = BusLoop(drv, threading.Lock(), 1000.0, 1000.0, publish=lambda r: None, clock=clock,
                   sleep=clock.sleep)
    loop.run(max_cycles=50)
    assert loop.published == 50


def test_bus_loop_reports_its_longest_publish_gap_and_where_it_went():
    """/diagnostics' stall counters: a publish that blocks 30 ms once (a reliable writer waiting for acks, DDS
    discovery) shows as publish_ms_max 30 and a publish gap of 30 ms plus the period, then a new window starts."""
    chain, _bus, drv, clock = make()
    drv.startup()
    calls = {"n": 0}

    def publish(_reading):
        calls["n"] += 1
        if calls["n"] == 20:
            clock.sleep(0.030)

    loop = BusLoop(drv, threading.Lock(), 1000.0, 1000.0, publish=publish, clock=clock,
                   sleep=lambda dt: (chain.advance(dt), clock.sleep(dt)))
    loop.run(max_cycles=50)
    stalls = loop.take_stalls()
    assert stalls["publish_ms_max"] == pytest.approx(30.0, abs=1e-6)
    assert stalls["lock_wait_ms_max"] < 1e-6 and stalls["sleep_overshoot_ms_max"] < 1e-6
    gap = loop.publish_gaps.take()
    assert 0.030 < gap < 0.030 + 2 * 1e-3 + 1e-9  # the blocked publish, and the next cycle's period at most
    assert loop.take_stalls()["publish_ms_max"] == 0.0 and loop.publish_gaps.take() == 0.0  # a new window


def test_gap_meter_gives_the_longest_gap_of_its_window():
    from bruce_common.timing import GapMeter

    t = iter([0.0, 1.0, 3.5, 4.0, 4.2])
    g = GapMeter(clock=lambda: next(t))
    for _ in range(4):
        g.tick()
    assert g.take() == pytest.approx(2.5) and g.take() == 0.0
    g.tick()
    assert g.take() == pytest.approx(0.2)  # across the window's edge: from the last tick of the previous one


class FailingReadTransport(LoggingTransport):
    """read() raises once (a USB dongle unplugged for a moment), then works again."""

    fail = False

    def read(self, n=1):
        if self.fail:
            self.fail = False
            raise OSError("device reports readiness to read but returned no data")
        return super().read(n)


def test_bus_thread_exception_writes_damping():
    chain, bus, drv, clock = make(transport=FailingReadTransport)
    drv.startup()
    run(chain, drv, clock, 10, command(tau=np.full(N, 0.5), kp=0.0, kd=0.0))
    errors = []
    loop = BusLoop(drv, threading.Lock(), 1000.0, 500.0, publish=lambda r: None, log_error=errors.append,
                   clock=clock, sleep=clock.sleep)
    drv.set_command(command(tau=np.full(N, 0.5), kp=0.0, kd=0.0), clock.t + 1.0)
    bus.t.fail = True
    loop.run(max_cycles=100)  # returns at the exception
    assert loop.error is not None and "bus thread failed" in errors[0]
    assert drv.state == FAULT and drv.stats.cycles == 10
    for m in chain.motors.values():
        assert m.stat[Stat.TORQUE_ENABLE] == bp.TORQUE_ENABLED and m.stat[Stat.GOAL_IQ] == 0.0 and not m.latched


def test_bus_thread_stops_and_joins():
    chain, _bus, drv, _clock = make()
    drv.clock = time.monotonic
    drv.startup()
    loop = BusLoop(drv, threading.Lock(), 1000.0, 500.0, publish=lambda r: None).start()
    assert loop.alive
    assert loop.stop(timeout_s=2.0) and not loop.alive


# --- the read-only check ------------------------------------------------------------------------
def test_check_reads_every_motor_and_never_writes(capsys, tmp_path):
    pytest.importorskip("serial")
    from bruce_bear_driver.check import ReadOnlyBus, main

    chain = FakeBearChain(faults=Faults(vanished={6}))
    chain.motors[2].latch()
    server = PtyServer(chain).start()
    try:
        rc = main(["--port", server.port, "--timeout", "0.05", "--retries", "1"])
    finally:
        server.close()
    out = capsys.readouterr().out
    assert rc == 1  # motor 6 missing, motor 2 in E-stop
    assert set(chain.instructions) <= bp.READ_ONLY_INSTRUCTIONS and chain.bulk_writes == 0
    assert chain.instructions[bp.PING] >= 10 and chain.instructions[bp.READ_CFG] >= 9
    for mid in IDS:
        assert any(line.split()[:1] == [str(mid)] for line in out.splitlines()), mid
    assert "MISSING" in out and "E-stop (error bit 3) set" in out
    assert "mode 0 -> 3" in out and "limit_velocity_max 10 -> 50" in out  # what start-up would change
    assert all(m.cfg[Cfg.MODE] == SAVED_CFG[Cfg.MODE] for m in chain.motors.values())  # nothing changed
    bus = ReadOnlyBus(ScriptedTransport([]))
    for refused in (lambda: bus.write(1, [(Stat.TORQUE_ENABLE, 1)]), lambda: bus.bulk([1], [], [3], [(0.0,)]),
                    lambda: bus.send(bp.instruction(1, bp.SAVE_CFG))):
        with pytest.raises(PermissionError):
            refused()
    assert bus.t.written == []


# --- sensing board --------------------------------------------------------------------------------
# AA 55 | LEN 1E | seq 07 | t_us 0x00012345 | gyro 0.5, -1.0, 2.0 | accel 0.25, 0.0, 9.5 | contacts 09 | CHK
# float32 LE: 0.5 = 00 00 00 3F, -1.0 = 00 00 80 BF, 2.0 = 00 00 00 40, 0.25 = 00 00 80 3E,
# 9.5 = 1.1875 * 2^3 = 0x41180000 -> 00 00 18 41. Checksum over LEN..contacts:
# 30 + 7 + (0x45 + 0x23 + 0x01) + 0x3F + (0x80 + 0xBF) + 0x40 + (0x80 + 0x3E) + (0x18 + 0x41) + 9 = 876;
# 876 mod 256 = 108; 255 - 108 = 147 = 0x93
HAND_FRAME = bytes.fromhex("AA55 1E 07 45230100 0000003F 000080BF 00000040 0000803E 00000000 00001841 09 93"
                           .replace(" ", ""))


def test_sensor_frame_matches_hand_computed_bytes():
    out = SensorFrameParser().feed(HAND_FRAME)
    assert len(out) == 1
    seq, t_us, gyro, accel, contacts = out[0]
    assert seq == 7 and t_us == 0x12345
    assert list(gyro) == [0.5, -1.0, 2.0] and list(accel) == [0.25, 0.0, 9.5]
    assert list(contacts) == [True, False, False, True]  # bit 0 left toe, bit 3 right heel
    # the fake board writes exactly these bytes
    assert sensor_frame(7, 0x12345, [0.5, -1.0, 2.0], [0.25, 0.0, 9.5], [True, False, False, True]) == HAND_FRAME
    bad = bytearray(HAND_FRAME)
    bad[-1] ^= 0x01
    p = SensorFrameParser()
    assert p.feed(bytes(bad)) == [] and p.bad_checksum == 1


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


def test_imu_messages_carry_the_mean_of_the_frames_and_the_newest_contacts():
    avg = ImuAverager(publish_rate_hz=500.0)
    msgs = []
    for k in range(10):  # frames at 1 kHz
        avg.add(np.array([k, 0.0, 0.0]), np.array([0.0, 0.0, 9.0 + k]), [k % 2 == 0, False, False, k % 2 == 1])
        msg = avg.due(0.001 * k)
        if msg is not None:
            msgs.append(msg)
    assert [m.frames for m in msgs] == [1, 2, 2, 2, 2]
    assert msgs[1].gyro[0] == pytest.approx(1.5) and msgs[1].accel[2] == pytest.approx(10.5)  # frames 1, 2
    assert list(msgs[1].contacts) == [True, False, False, False]  # frame 2's


class FramePort:
    """A pyserial-like port that returns one frame per read, forever."""

    in_waiting = 0

    def __init__(self):
        self.seq = 0

    def read(self, n):
        self.seq += 1
        return sensor_frame(self.seq, self.seq * 1000, [0.1, 0.2, 0.3], [0.0, 0.0, 9.81], [True] * 4)


def test_sensor_reader_thread_stops_and_joins_before_its_publisher_goes():
    published = threading.Event()
    destroyed = []

    def publish(msg):
        assert not destroyed, "published after the node was destroyed"
        published.set()

    reader = SensorReader(FramePort(), 500.0, publish).start()
    assert published.wait(timeout=5.0)
    assert reader.stop(timeout_s=2.0) and not reader.thread.is_alive()
    destroyed.append(True)  # what node_main does next
    assert reader.error is None and reader.frames > 0


@pytest.mark.parametrize("on_stand", [True, False])
def test_the_fake_robot_hangs_on_its_stand_until_the_controller_commands_a_torque(on_stand):
    """Like the real robot at start-up: held at the stand pose (feet down, sensors live) while the driver's start-up
    damping (no current goal) runs, released by the first current goal; off the stand it collapses in the same
    second (that robot could never be asked to stand: the estimate was not valid before it fell)."""
    from bruce_bear_driver.fake_robot import STAND_RELEASE_IQ, FakeRobot
    from bruce_bear_driver.protocol import Stat

    from .conftest import PARAMS

    robot = FakeRobot(PARAMS, on_stand=on_stand)
    try:
        z0 = robot.sim.ground_truth().base_pos[2]
        steps = round(1.0 / robot.period)
        for _ in range(steps):  # 1 s of the robot's time with no current goal (the driver damping)
            robot.step()
        drop = z0 - robot.sim.ground_truth().base_pos[2]
        if not on_stand:
            assert drop > 0.03, drop  # collapsed
            return
        assert robot.on_stand and drop < 0.005 and math.degrees(robot.sim.torso_tilt()) < 2.0, drop
        assert all(robot.sim.sensors().contacts)  # on its feet: the estimator gets a standing robot
        next(iter(robot.chain.motors.values())).stat[Stat.GOAL_IQ] = 2.0 * STAND_RELEASE_IQ
        robot.step()
        assert not robot.on_stand  # the controller has it now
    finally:
        robot.close()
