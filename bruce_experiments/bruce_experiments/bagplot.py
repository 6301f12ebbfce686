"""`bruce plot BAG --out PNG`: the Fig. 4-style plot (CoM, DCM, feet; adapted step duration
with stance shading) from a recorded bag: /robot_state, /footstep_plan and, if recorded,
/sim/com for the true CoM. Decoded with mcap-ros2-support (no rclpy needed)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from bruce_wbc import modes

from .scenario import Scenario, Series, plot_fig4


def series_from_bag(bag: Path, decimation: int = 5) -> Series:
    import pinocchio as pin
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from bruce_description import model as desc

    bag = Path(bag)
    path = bag if bag.suffix == ".mcap" else sorted(bag.glob("*.mcap"))[0]
    robot = desc.default_model()
    data = robot.pin_model.createData()
    soles = [robot.frame_id(desc.SOLE_FRAMES[s]) for s in "lr"]
    s = Series()
    plan, true_com, k, last_td = None, None, 0, None
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        topics = ["/robot_state", "/footstep_plan", "/sim/com", "/controller_status"]
        for _schema, channel, _m, msg in reader.iter_decoded_messages(topics=topics, log_time_order=True):
            if channel.topic == "/footstep_plan":
                if msg.touchdown and plan is not None and last_td != msg.step_count:
                    s.touchdowns.append((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, plan.step_duration))
                    last_td = msg.step_count
                plan = msg
                continue
            if channel.topic == "/sim/com":
                true_com = np.array([msg.point.x, msg.point.y, msg.point.z])
                continue
            if channel.topic == "/controller_status":
                if not s.modes or s.modes[-1][1] != msg.mode:
                    s.modes.append((s.t[-1] if s.t else 0.0, int(msg.mode)))
                continue
            k += 1
            if k % decimation or not msg.valid:
                continue
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            p, o = msg.base_pose.position, msg.base_pose.orientation
            q = np.r_[p.x, p.y, p.z, o.x, o.y, o.z, o.w, np.asarray(msg.q, dtype=float)]
            pin.framesForwardKinematics(robot.pin_model, data, q)
            c = msg.com_position
            s.t.append(t)
            s.com.append(true_com if true_com is not None else np.array([c.x, c.y, c.z]))
            s.dcm.append(np.array([msg.dcm.x, msg.dcm.y]))
            s.feet.append(np.array([data.oMf[f].translation[i] for f in soles for i in (0, 1)]))
            walking = plan is not None and s.modes and s.modes[-1][1] == modes.WALKING
            s.step_duration.append(plan.step_duration if walking else math.nan)
            s.stance.append(plan.stance_side if walking else -1)
            s.push.append(False)  # pushes are service calls: not in the bag
    return s


def plot_bag(bag: Path, out: Path) -> Series:
    s = series_from_bag(bag)
    if len(s.t) < 3:
        raise ValueError(f"{bag}: no valid /robot_state in the bag")
    plot_fig4(Scenario(), s, out, title=f"{Path(bag).name}: CoM, DCM, feet and adapted step duration")
    return s


def video_from_bag(bag: Path, out: Path, fps: float = 20.0, terrain_params: dict | None = None) -> Path:
    """Re-render a recorded run: /sim/ground_truth (base pose) + /joint_states (q) -> GIF.
    Raises bruce_sim.render.RenderUnavailable where no OpenGL platform exists."""
    import mujoco
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from bruce_description import model as desc
    from bruce_sim.render import VideoRecorder

    bag = Path(bag)
    path = bag if bag.suffix == ".mcap" else sorted(bag.glob("*.mcap"))[0]
    from bruce_common.params import load_node_params
    from bruce_sim.config import NODE_NAME as SIM
    from bruce_sim.config import SIM_PARAMS
    from bruce_sim.terrain import build_scene

    robot = desc.default_model()
    spec = robot.mj_spec()
    build_scene(spec, load_node_params(SIM, SIM_PARAMS, None, {"terrain": "flat", **(terrain_params or {})}))
    model = spec.compile()
    data = mujoco.MjData(model)
    rec = VideoRecorder(model, fps=fps, track_body=model.body(desc.BASE_BODY).id)
    q = None
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _s, channel, _m, msg in reader.iter_decoded_messages(topics=["/joint_states", "/sim/ground_truth"],
                                                                     log_time_order=True):
                if channel.topic == "/joint_states":
                    q = np.asarray(msg.position, dtype=float)
                    continue
                if q is None or len(q) != desc.N_JOINTS:
                    continue
                p, o = msg.pose.pose.position, msg.pose.pose.orientation
                data.qpos[:7] = (p.x, p.y, p.z, o.w, o.x, o.y, o.z)
                data.qpos[7:7 + desc.N_JOINTS] = q
                data.time = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                mujoco.mj_forward(model, data)
                rec.maybe_capture(data)
        return rec.save_gif(out)
    finally:
        rec.close()
