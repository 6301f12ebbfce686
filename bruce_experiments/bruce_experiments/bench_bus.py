"""`bruce bench bus`: the BEAR driver node on the fake robot (two processes, pty bytes):
bulk-cycle time p50/p99 at 1 kHz, the node's CPU cost, and the wire-time floor of one cycle
at the bus baud rate, side by side. JSON out."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bruce_bear_driver.driver import READ_REGS, WRITE_REGS
from bruce_bear_driver.protocol import bulk_packet, status_packet, wire_time_s
from bruce_common.params import default_params_dir


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def wire_floor(n_motors: int = 10, baud: float = 8_000_000) -> dict:
    out = len(bulk_packet(list(range(1, n_motors + 1)), READ_REGS, WRITE_REGS, [(0.0, 0.0, 0.0)] * n_motors))
    back = n_motors * len(status_packet(1, 0x80, bytes(4 * len(READ_REGS))))
    return {"bytes_out": out, "bytes_in": back, "wire_time_us": wire_time_s(out + back, baud) * 1e6}


def run(out_dir: Path, seconds: float = 20.0, params_dir=None) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    params = Path(params_dir) if params_dir else default_params_dir()
    link = Path(tempfile.mkdtemp(prefix="bruce_bench_bus_"))
    env = dict(os.environ)
    fake = subprocess.Popen([sys.executable, "-m", "bruce_bear_driver.fake_robot", "--link-dir", str(link)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    drv = subprocess.Popen([sys.executable, "-m", "bruce_bear_driver.node", "--ros-args", "--params-file",
                            str(params / "bear_driver.yaml"), "-p", f"port:={link / 'bear'}", "-p",
                            "diagnostics_rate_hz:=1.0", "-p", "bus_timeout_s:=0.01", "-p", "ping_attempts:=100"],
                           env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    rclpy.init()
    node = Node("bruce_bench_bus")
    last = {}

    def on_diag(arr):
        for st in arr.status:
            if st.name.endswith(": bus"):
                last.update({kv.key: kv.value for kv in st.values})

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    try:
        t_end = time.monotonic() + 60.0
        while not last and time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not last:
            raise RuntimeError("the driver node did not report on /diagnostics")
        print(f"bench bus: driver running; measuring {seconds:.0f} s", flush=True)
        cyc0, cpu0, t0 = int(last["cycles"]), _cpu_s(drv.pid), time.monotonic()
        next_print = t0 + 5.0
        while time.monotonic() - t0 < seconds:
            rclpy.spin_once(node, timeout_sec=0.1)
            if time.monotonic() >= next_print:
                next_print += 5.0
                print(f"  {time.monotonic() - t0:.0f} s: cycle p50 {last['cycle_us_p50']} us, "
                      f"p99 {last['cycle_us_p99']} us", flush=True)
        wall = time.monotonic() - t0
        cpu = _cpu_s(drv.pid) - cpu0
        cycles = int(last["cycles"]) - cyc0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in (drv, fake):
            p.terminate()
            p.wait(timeout=10)
    floor = wire_floor()
    result = {
        "seconds": round(wall, 1),
        "bus_rate_hz": round(cycles / wall, 1),
        "cycle_us_p50": float(last["cycle_us_p50"]),
        "cycle_us_p99": float(last["cycle_us_p99"]),
        "failed_cycles": int(last["failed_cycles"]), "retries": int(last["retries"]),
        "driver_cpu_percent": round(100.0 * cpu / wall, 1),
        "wire_floor": floor,
        "note": "cycle time = write + the fake's Python reply + parse; the fake runs on the same 2 cores",
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "bus.json").write_text(json.dumps(result, indent=2))
    print(f"bench bus: {result['bus_rate_hz']:.0f} cycles/s, cycle p50 {result['cycle_us_p50']:.0f} us / p99 "
          f"{result['cycle_us_p99']:.0f} us (wire floor {floor['wire_time_us']:.0f} us for {floor['bytes_out']} + "
          f"{floor['bytes_in']} bytes at 8 Mbaud), driver CPU {result['driver_cpu_percent']:.0f} % of a core "
          f"-> {out_dir / 'bus.json'}")
    return result
