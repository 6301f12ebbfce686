"""bruce-bear-check: a read-only look at a real BEAR bus before anything drives it.

Pings each motor and reads its config and status registers (mode, limits, gains, watchdog,
errors, temperatures, voltage, torque enable, position), prints one table, and compares what
it found with what `bruce-bear-driver` writes at start-up (its parameter file). It never
sends a write: the bus object refuses any instruction other than PING, READ_STAT and READ_CFG
before it reaches the port.

Exit status: 0 all motors answer without error bits, 1 a motor is missing or reports an error
(E-stop included), 2 the port cannot be opened or the arguments are wrong.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from bruce_common.params import ParamValues
from bruce_description import model as desc

from .config import DRIVER_PARAMS, NODE_NAME
from .driver import FLOAT32_RTOL, config_packets
from .protocol import (
    ERR_ESTOP,
    ERR_WARNINGS,
    MODE_DIRECT_FORCE,
    READ_ONLY_INSTRUCTIONS,
    BearBus,
    Cfg,
    Stat,
    error_text,
)

STATUS_REGS = (Stat.TORQUE_ENABLE, Stat.PRESENT_POSITION, Stat.PRESENT_VELOCITY, Stat.PRESENT_IQ,
               Stat.INPUT_VOLTAGE, Stat.WINDING_TEMP, Stat.POWERSTAGE_TEMP, Stat.IC_TEMP, Stat.ERROR_STATUS,
               Stat.WARNING_STATUS)
CONFIG_REGS = tuple(range(Cfg.COUNT))
READ_TIMEOUT_S = 0.0005  # pyserial's per-read timeout; the transaction deadline is --timeout
INSTRUCTION_BYTE = 4  # FF FF ID LEN INST ...


class ReadOnlyBus(BearBus):
    """A BearBus that refuses to send anything but PING / READ_STAT / READ_CFG."""

    def send(self, packet: bytes) -> bool:
        inst = packet[INSTRUCTION_BYTE]
        if inst not in READ_ONLY_INSTRUCTIONS:
            raise PermissionError(f"bruce-bear-check is read-only: refused instruction {inst:#04x}")
        return super().send(packet)

    def write(self, motor_id, pairs, cfg=False):  # noqa: ARG002 - same signature, never writes
        raise PermissionError("bruce-bear-check is read-only: refused a write")

    def bulk(self, ids, read_regs, write_regs, values):  # noqa: ARG002
        raise PermissionError("bruce-bear-check is read-only: refused a bulk transaction")


def inspect(bus: BearBus, ids) -> list[dict]:
    """Per motor: {'id', 'ping': PingReply | None, 'cfg': {name: value}, 'stat': {name: value}, 'error'}."""
    rows = []
    for mid in ids:
        row = {"id": mid, "ping": bus.ping(mid), "cfg": {}, "stat": {}}
        if row["ping"] is not None:
            got = bus.read(mid, CONFIG_REGS, cfg=True)
            if got is not None:
                row["cfg"] = {Cfg.NAMES[r]: v for r, v in zip(CONFIG_REGS, got[1], strict=True)}
            got = bus.read(mid, STATUS_REGS)
            if got is not None:
                row["stat"] = {Stat.NAMES[r]: v for r, v in zip(STATUS_REGS, got[1], strict=True)}
        row["error"] = None if row["ping"] is None else row["ping"].error
        rows.append(row)
    return rows


def differences(row: dict, k: int, p: ParamValues) -> list[str]:
    """What bruce-bear-driver's start-up would change on this motor (the k-th of motor_ids)."""
    c = row["cfg"]
    if not c:
        return []
    out = []
    if int(c["mode"]) != MODE_DIRECT_FORCE:
        out.append(f"mode {int(c['mode'])} -> {MODE_DIRECT_FORCE}")
    for packet in config_packets(p, k):
        for reg, want in packet:
            have = c[Cfg.NAMES[reg]]
            if not math.isclose(have, want, rel_tol=FLOAT32_RTOL, abs_tol=FLOAT32_RTOL):
                out.append(f"{Cfg.NAMES[reg]} {have:g} -> {want:g}")
    return out


def table(rows: list[dict], names) -> str:
    head = (f"{'id':>3} {'joint':<14} {'ping':<10} {'errors':<22} {'te':>2} {'mode':>4} {'pos':>7} {'V':>5} "
            f"{'T wind':>6} {'T pwr':>6} {'T ic':>5} {'i_max':>5} {'v_max':>5} {'pos_min':>7} {'pos_max':>7} "
            f"{'kp_f':>5} {'ki_f':>5} {'kd_f':>5} {'wdog_us':>8}")
    lines = [head, "-" * len(head)]
    for row, name in zip(rows, names, strict=True):
        ping = row["ping"]
        if ping is None:
            lines.append(f"{row['id']:>3} {name:<14} {'MISSING':<10}")
            continue
        c, s = row["cfg"], row["stat"]
        version = f"{ping.version:#010x}" if ping.version is not None else f"{len(ping.data)} bytes"
        err = error_text(ping.error & 0x7F)

        def f(d, key, fmt):
            return format(d[key], fmt) if key in d else "?"

        lines.append(
            f"{row['id']:>3} {name:<14} {version:<10} {err[:22]:<22} {f(s, 'torque_enable', '>2.0f')} "
            f"{f(c, 'mode', '>4.0f')} {f(s, 'present_position', '>7.3f')} {f(s, 'input_voltage', '>5.1f')} "
            f"{f(s, 'winding_temperature', '>6.1f')} {f(s, 'powerstage_temperature', '>6.1f')} "
            f"{f(s, 'ic_temperature', '>5.1f')} {f(c, 'limit_i_max', '>5.1f')} {f(c, 'limit_velocity_max', '>5.1f')} "
            f"{f(c, 'limit_position_min', '>7.3f')} {f(c, 'limit_position_max', '>7.3f')} "
            f"{f(c, 'p_gain_force', '>5.2f')} {f(c, 'i_gain_force', '>5.2f')} {f(c, 'd_gain_force', '>5.2f')} "
            f"{f(c, 'watchdog_timeout', '>8.0f')}")
    return "\n".join(lines)


def main(argv=None) -> int:
    from bruce_common.params import ParameterError, default_params_dir, load_node_params

    ap = argparse.ArgumentParser(prog="bruce-bear-check", description=__doc__.splitlines()[0])
    ap.add_argument("--port", default=None, help="serial device (default: the driver's parameter file)")
    ap.add_argument("--baud", type=int, default=None, help="baud rate (default: the driver's parameter file)")
    ap.add_argument("--ids", type=int, nargs="+", default=None, help="motor ids (default: the driver's motor_ids)")
    ap.add_argument("--params", type=Path, default=None, help="the driver's parameter file (bear_driver.yaml)")
    ap.add_argument("--timeout", type=float, default=None, help="reply timeout [s] (default: bus_timeout_s)")
    ap.add_argument("--retries", type=int, default=None, help="retries per read (default: bus_retries)")
    args = ap.parse_args(argv)
    try:
        p = load_node_params(NODE_NAME, DRIVER_PARAMS, args.params or default_params_dir() / "bear_driver.yaml")
    except (ParameterError, OSError) as exc:
        print(f"bruce-bear-check: {exc}", file=sys.stderr)
        return 2
    port_name = args.port or p.port
    ids = args.ids or p.motor_ids
    robot_ids = list(ids) == list(p.motor_ids)  # the driver's ids: joint names and start-up values apply
    names = list(desc.JOINT_NAMES) if robot_ids else [""] * len(ids)
    try:
        import serial

        port = serial.Serial(port_name, args.baud or p.baud, timeout=READ_TIMEOUT_S,
                             write_timeout=p.write_timeout_s)
    except (OSError, ValueError) as exc:
        print(f"bruce-bear-check: cannot open {port_name}: {exc}", file=sys.stderr)
        return 2
    try:
        bus = ReadOnlyBus(port, timeout_s=args.timeout or p.bus_timeout_s,
                          retries=p.bus_retries if args.retries is None else args.retries,
                          write_timeout_s=p.write_timeout_s)
        rows = inspect(bus, ids)
    finally:
        port.close()
    print(f"bruce-bear-check: {port_name} at {args.baud or p.baud} baud, read only (nothing was written)")
    print(table(rows, names))
    ok = True
    for k, row in enumerate(rows):
        if row["ping"] is None:
            print(f"  id {row['id']}: no answer to the ping")
            ok = False
            continue
        if row["error"] & ERR_ESTOP:
            print(f"  id {row['id']}: E-stop (error bit 3) set: release it; the driver's start-up writes "
                  "torque_enable 0 to clear the latch")
        if row["error"] & 0x7F & ~ERR_WARNINGS:
            ok = False
        if robot_ids:
            changes = differences(row, k, p)
            if changes:
                print(f"  id {row['id']}: the driver's start-up will write " + "; ".join(changes))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
