"""`bruce teleop`: keyboard teleoperation on /cmd_vel with teleop_twist_keyboard's layout.

    u i o      forward-left / forward / forward-right (turning)
    j k l      turn left / stop / turn right
    m , .      backward-left / backward / backward-right
    U I O  J K L  M < >   the same, holonomic (J / L strafe left / right)
    q / z      all speeds x 1.1 / x 0.9      w / x  linear only      e / c  yaw rate only
    space, k   stop                           1 STANDING   2 WALKING   0 DAMPING
    Ctrl-C     zero command and exit

The speed steps start at half the planner's limits and never exceed them (params/planner.yaml).
A gamepad (evdev) works with `--gamepad DEVICE` where the evdev package and a device exist:
left stick v_x / v_y, right stick yaw rate, south / east / west buttons WALKING / STANDING / DAMPING.
"""

from __future__ import annotations

import argparse
import os
import select
import sys
import time
from dataclasses import dataclass

from bruce_common.rosenv import apply_ros_env_defaults

# key -> (x, y, yaw) directions, as teleop_twist_keyboard
MOVE = {"i": (1, 0, 0), "o": (1, 0, -1), "j": (0, 0, 1), "l": (0, 0, -1), "u": (1, 0, 1), ",": (-1, 0, 0),
        ".": (-1, 0, 1), "m": (-1, 0, -1), "O": (1, -1, 0), "I": (1, 0, 0), "J": (0, 1, 0), "L": (0, -1, 0),
        "U": (1, 1, 0), "<": (-1, 0, 0), ">": (-1, -1, 0), "M": (-1, 1, 0), "k": (0, 0, 0), "K": (0, 0, 0),
        " ": (0, 0, 0)}
SPEED = {"q": (1.1, 1.1), "z": (0.9, 0.9), "w": (1.1, 1.0), "x": (0.9, 1.0), "e": (1.0, 1.1), "c": (1.0, 0.9)}
MODES = {"1": 1, "2": 2, "0": 3}  # ControllerStatus.MODE_STANDING, WALKING, DAMPING


@dataclass
class Limits:
    vx: float
    vx_back: float
    vy: float
    wz: float


class TeleopState:
    """Pure key handling: no I/O, testable."""

    def __init__(self, limits: Limits):
        self.lim = limits
        self.speed = 0.5 * limits.vx
        self.turn = 0.5 * limits.wz
        self.dirs = (0, 0, 0)

    def key(self, k: str) -> int | None:
        """Apply a key; returns a requested controller mode, if the key asks for one."""
        if k in MOVE:
            self.dirs = MOVE[k]
        elif k in SPEED:
            a, b = SPEED[k]
            self.speed = min(self.speed * a, self.lim.vx)
            self.turn = min(self.turn * b, self.lim.wz)
        elif k in MODES:
            return MODES[k]
        return None

    def command(self) -> tuple[float, float, float]:
        x, y, z = self.dirs
        vx = max(-self.lim.vx_back, min(self.lim.vx, x * self.speed))
        vy = max(-self.lim.vy, min(self.lim.vy, y * self.speed))
        wz = max(-self.lim.wz, min(self.lim.wz, z * self.turn))
        return vx, vy, wz


class Gamepad:
    """A gamepad through evdev (Linux input events): left stick = v_x / v_y, right stick x = yaw
    rate, south/east/west buttons = WALKING / STANDING / DAMPING. Needs the `evdev` package
    (pip install evdev) and read access to /dev/input/eventN."""

    BUTTONS = {"BTN_SOUTH": 2, "BTN_EAST": 1, "BTN_WEST": 3}

    def __init__(self, device: str, limits: Limits, deadzone: float = 0.1):
        try:
            import evdev
        except ImportError as exc:
            raise RuntimeError("bruce teleop --gamepad needs the evdev package (pip install evdev)") from exc
        self.ecodes = evdev.ecodes
        self.dev = evdev.InputDevice(device)
        self.lim = limits
        self.deadzone = deadzone
        self.axes = {"ABS_X": 0.0, "ABS_Y": 0.0, "ABS_RX": 0.0}
        self.ranges = {self._name(self.ecodes.ABS, code): (info.min, info.max)
                       for code, info in self.dev.capabilities(absinfo=True).get(self.ecodes.EV_ABS, [])}

    @staticmethod
    def _name(table: dict, code: int) -> str:
        name = table.get(code, "")
        return name[0] if isinstance(name, list) else name

    def _norm(self, name: str, value: int) -> float:
        lo, hi = self.ranges.get(name, (-32768, 32767))
        x = 2.0 * (value - lo) / max(hi - lo, 1) - 1.0
        return 0.0 if abs(x) < self.deadzone else max(-1.0, min(1.0, x))

    def poll(self) -> int | None:
        """Read pending events; returns a requested mode if a mode button was pressed."""
        mode = None
        while True:
            ev = self.dev.read_one()
            if ev is None:
                return mode
            if ev.type == self.ecodes.EV_ABS:
                name = self._name(self.ecodes.ABS, ev.code)
                if name in self.axes:
                    self.axes[name] = self._norm(name, ev.value)
            elif ev.type == self.ecodes.EV_KEY and ev.value == 1:
                names = self.ecodes.BTN.get(ev.code, "")
                for n in names if isinstance(names, list) else [names]:
                    if n in self.BUTTONS:
                        mode = self.BUTTONS[n]

    def command(self) -> tuple[float, float, float]:
        fwd = -self.axes["ABS_Y"]  # stick up is negative
        vx = fwd * (self.lim.vx if fwd >= 0 else self.lim.vx_back)
        return vx, -self.axes["ABS_X"] * self.lim.vy, -self.axes["ABS_RX"] * self.lim.wz


def planner_limits(params_dir=None) -> Limits:
    from bruce_common.params import load_node_params
    from bruce_planner.config import NODE_NAME, PLANNER_PARAMS

    path = None if params_dir is None else f"{params_dir}/planner.yaml"
    p = load_node_params(NODE_NAME, PLANNER_PARAMS, path)
    return Limits(p.max_vx, p.max_vx_backward, p.max_vy, p.max_wz)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bruce teleop", description=__doc__.splitlines()[0])
    ap.add_argument("--params", default=None)
    ap.add_argument("--rate", type=float, default=20.0, help="/cmd_vel publish rate [Hz]")
    ap.add_argument("--gamepad", default=None, metavar="DEVICE", help="an evdev device, e.g. /dev/input/event5")
    args = ap.parse_args(argv)
    apply_ros_env_defaults()
    from bruce_common import ros_runtime

    stop = ros_runtime.init([])
    from geometry_msgs.msg import Twist
    from rclpy.node import Node

    from bruce_common.ros_runtime import reliable_qos
    from bruce_msgs.srv import SetMode

    node = Node("bruce_teleop")
    pub = node.create_publisher(Twist, "cmd_vel", reliable_qos(10))
    set_mode = node.create_client(SetMode, "controller/set_mode")
    state = TeleopState(planner_limits(args.params))
    pad = Gamepad(args.gamepad, state.lim) if args.gamepad else None
    fd = sys.stdin.fileno()
    tty_state = None
    if os.isatty(fd):
        import termios
        import tty

        tty_state = termios.tcgetattr(fd)
        tty.setcbreak(fd)
    print(__doc__, flush=True)
    period = 1.0 / args.rate
    next_pub = time.monotonic()

    def publish(cmd):
        m = Twist()
        m.linear.x, m.linear.y, m.angular.z = cmd
        pub.publish(m)

    try:
        while not stop.is_set():
            r, _, _ = select.select([fd], [], [], 0.02)
            if r:
                ch = os.read(fd, 1).decode(errors="ignore")
                if ch in ("\x03", ""):  # Ctrl-C, or end of input
                    break
                mode = state.key(ch)
                if mode is not None and set_mode.service_is_ready():
                    set_mode.call_async(SetMode.Request(mode=mode))
                    print(f"\nrequested mode {mode}", flush=True)
            if pad is not None:
                mode = pad.poll()
                if mode is not None and set_mode.service_is_ready():
                    set_mode.call_async(SetMode.Request(mode=mode))
            rclpy_spin(node)
            if time.monotonic() >= next_pub:
                next_pub += period
                cmd = pad.command() if pad is not None else state.command()
                publish(cmd)
                print(f"\r/cmd_vel: v_x {cmd[0]:+.2f} m/s  v_y {cmd[1]:+.2f} m/s  w_z {cmd[2]:+.2f} rad/s   "
                      f"(speed {state.speed:.2f}, turn {state.turn:.2f})", end="", flush=True)
    finally:
        for _ in range(3):
            publish((0.0, 0.0, 0.0))  # zero on exit
            time.sleep(0.02)
        if tty_state is not None:
            import termios

            termios.tcsetattr(fd, termios.TCSADRAIN, tty_state)
        print("\nbruce teleop: zero command sent", flush=True)
        node.destroy_node()
        import rclpy

        rclpy.try_shutdown()
    return 0


def rclpy_spin(node) -> None:
    import rclpy

    rclpy.spin_once(node, timeout_sec=0.0)


if __name__ == "__main__":
    raise SystemExit(main())
