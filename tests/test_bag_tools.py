"""bruce plot and the demo video from a bag (a synthetic one: a robot standing, then stepping)."""

import numpy as np
import pytest

from bruce_common.msgtypes import schema_text
from bruce_description import model as desc


def _write_bag(path, n=300):
    from mcap_ros2.writer import Writer

    robot = desc.default_model()
    qpos = robot.stand_qpos
    with open(path, "wb") as fh:
        w = Writer(fh)
        sch = {t: w.register_msgdef(t, schema_text(t)) for t in
               ("bruce_msgs/msg/RobotState", "bruce_msgs/msg/FootstepPlan", "sensor_msgs/msg/JointState",
                "nav_msgs/msg/Odometry", "bruce_msgs/msg/ControllerStatus")}
        for i in range(n):
            t = i * 0.005
            stamp = {"sec": int(t), "nanosec": int(round((t % 1) * 1e9))}
            pose = {"position": {"x": 0.1 * t, "y": 0.0, "z": float(qpos[2])},
                    "orientation": {"w": float(qpos[3]), "x": float(qpos[4]), "y": float(qpos[5]),
                                    "z": float(qpos[6])}}
            q = (qpos[7:17] + 0.05 * np.sin(6 * t)).tolist()
            ns = int(t * 1e9)
            w.write_message("/controller_status", sch["bruce_msgs/msg/ControllerStatus"],
                            {"header": {"stamp": stamp}, "mode": 2}, log_time=ns, publish_time=ns)
            w.write_message("/footstep_plan", sch["bruce_msgs/msg/FootstepPlan"],
                            {"header": {"stamp": stamp}, "valid": True, "stance_side": (i // 44) % 2,
                             "step_duration": 0.22, "touchdown": i % 44 == 0, "step_count": i // 44},
                            log_time=ns, publish_time=ns)
            w.write_message("/robot_state", sch["bruce_msgs/msg/RobotState"],
                            {"header": {"stamp": stamp}, "valid": True, "base_pose": pose,
                             "joint_name": list(desc.JOINT_NAMES), "q": q, "dq": [0.0] * 10,
                             "com_position": {"x": 0.1 * t, "y": 0.0, "z": 0.36}, "dcm": {"x": 0.1 * t + 0.02}},
                            log_time=ns, publish_time=ns)
            w.write_message("/joint_states", sch["sensor_msgs/msg/JointState"],
                            {"header": {"stamp": stamp}, "name": list(desc.JOINT_NAMES), "position": q},
                            log_time=ns, publish_time=ns)
            w.write_message("/sim/ground_truth", sch["nav_msgs/msg/Odometry"],
                            {"header": {"stamp": stamp}, "pose": {"pose": pose}}, log_time=ns, publish_time=ns)
        w.finish()


def test_plot_from_a_bag(tmp_path):
    from bruce_experiments.bagplot import plot_bag

    bag = tmp_path / "b.mcap"
    _write_bag(bag)
    s = plot_bag(bag, tmp_path / "fig.png")
    assert len(s.t) == 60 and (tmp_path / "fig.png").stat().st_size > 10_000  # every 5th state
    assert len(s.touchdowns) >= 5
    assert np.allclose(np.asarray(s.com)[:, 0], 0.1 * np.asarray(s.t), atol=1e-9)


def test_video_from_a_bag(tmp_path):
    from bruce_experiments.bagplot import video_from_bag
    from bruce_sim.render import RenderUnavailable

    bag = tmp_path / "b.mcap"
    _write_bag(bag)
    try:
        gif = video_from_bag(bag, tmp_path / "v.gif", fps=20.0)
    except RenderUnavailable as exc:
        pytest.skip(str(exc))
    from PIL import Image

    im = Image.open(gif)
    assert im.n_frames >= 25  # 1.5 s at 20 fps
    frames = []
    for k in (0, im.n_frames - 1):
        im.seek(k)
        frames.append(np.asarray(im.convert("L"), dtype=float))
    assert frames[0].std() > 5.0  # something is drawn
