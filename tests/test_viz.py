"""bruce_viz: /tf from the URDF's kinematics, footstep markers, the Foxglove layout, the graph's viewers
(bruce-state-publisher's /robot_description and /tf, bruce-foxglove's WebSocket) on the simulated robot."""

from __future__ import annotations

import asyncio
import json
import math
import socket
import struct
import time

import numpy as np
import pytest

from bruce_description import generate
from bruce_description import model as desc
from bruce_viz import config, layout, markers
from bruce_viz.robot import KinematicTree, urdf_text

from . import conftest

LEAF_FRAMES = [f"{tag}_{s}" for s in desc.SIDES for tag in ("toe", "heel", "sole", "ankle")] + ["imu"]
GRAPH_DEADLINE_S = 40.0  # from the launch to the condition (five processes start on two cores)
VIEWER_STARTUP_S = 10.0  # a viewer process up and advertising after the launch (Python start-up on two loaded cores)


# --- without ROS --------------------------------------------------------------------------------------
def _compose(transforms):
    """{child: (parent, 4x4)} -> pose of each frame in the root, by walking up the parents."""
    import pinocchio as pin

    table = {c: (p, pin.SE3(pin.Quaternion(q[3], q[0], q[1], q[2]).matrix(), np.asarray(t)))
             for p, c, t, q in transforms}

    def pose(frame):
        if frame not in table:
            return pin.SE3.Identity()
        parent, m = table[frame]
        return pose(parent) * m
    return pose


def test_tf_of_the_urdf_is_the_models_forward_kinematics():
    import pinocchio as pin

    tree = KinematicTree(urdf_text())
    assert tree.root == "base_link" and set(tree.joint_names) == set(desc.JOINT_NAMES)
    robot = desc.RobotModel()
    model, data = robot.pin_model, robot.pin_data()
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = pin.neutral(model)
        q[7:] = rng.uniform(model.lowerPositionLimit[7:], model.upperPositionLimit[7:])
        by_name = dict(zip(desc.JOINT_NAMES, q[7:]))
        pose = _compose(tree.movable_transforms([by_name[j] for j in tree.joint_names]) + tree.fixed_transforms())
        pin.framesForwardKinematics(model, data, q)  # base at the origin: oMf is the pose in base_link
        for f in LEAF_FRAMES + [f"{j}_link_{s}" for s in desc.SIDES for j in generate.LEG_JOINTS]:
            err = np.abs(pose(f).homogeneous - data.oMf[robot.frame_id(f)].homogeneous).max()
            assert err < 1e-9, (f, err)
    for _p, _c, _t, quat in tree.fixed_transforms():
        assert quat[3] >= 0 and abs(np.linalg.norm(quat) - 1.0) < 1e-12


def test_tf_written_in_place_is_the_message_rclpy_serializes():
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import serialize_message

    from bruce_viz.tfcdr import TfCdr
    from tf2_msgs.msg import TFMessage

    pairs = [("odom", "base_link"), ("hip_roll_link_r", "knee_pitch_link_r")]
    poses = [(1.0, -2.0, 0.4245, 0.0, 0.0, 0.3826834, 0.9238795), (0.2049, 0.0, 0.0, 0.5, -0.5, 0.5, 0.5)]
    w = TfCdr(pairs)
    expected = TFMessage()
    for k, ((parent, child), pose) in enumerate(zip(pairs, poses)):
        assert w.set(k, 17 + k, 250_000_000 * k, pose)
        t = TransformStamped(child_frame_id=child)
        t.header.frame_id, t.header.stamp.sec, t.header.stamp.nanosec = parent, 17 + k, 250_000_000 * k
        tr, r = t.transform.translation, t.transform.rotation
        tr.x, tr.y, tr.z, r.x, r.y, r.z, r.w = pose
        expected.transforms.append(t)
    assert w.data() == serialize_message(expected)
    before = w.data()
    assert not w.set(1, 18, 0, (math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))  # refused, nothing written
    assert w.data() == before


def _plan(valid=True, footholds=((0.10, -0.07, 0.0), (0.20, 0.07, 0.0))):
    from geometry_msgs.msg import Point, Vector3

    from bruce_msgs.msg import FootstepPlan

    plan = FootstepPlan(valid=valid, stance_side=FootstepPlan.STANCE_LEFT, step_duration=0.23, elapsed=0.05,
                        nominal_duration=0.24, step_count=3)
    plan.header.frame_id = "odom"
    plan.stance_foot = Point(x=0.0, y=0.07, z=0.0)
    plan.footholds = [Point(x=x, y=y, z=z) for x, y, z in footholds]
    plan.dcm_offsets = [Vector3(x=0.01, y=0.02 * (-1) ** k, z=0.0) for k in range(len(footholds))]
    return plan


def _numbers(m):
    p, o, s, c = m.pose.position, m.pose.orientation, m.scale, m.color
    return [p.x, p.y, p.z, o.x, o.y, o.z, o.w, s.x, s.y, s.z, c.r, c.g, c.b, c.a] + [
        v for pt in m.points for v in (pt.x, pt.y, pt.z)]


def test_footstep_markers_draw_the_plan():
    from visualization_msgs.msg import Marker

    out = markers.plan_markers(_plan()).markers
    assert out[0].action == Marker.DELETEALL  # a shorter plan leaves nothing behind
    by_ns = {}
    for m in out[1:]:
        assert m.header.frame_id == "odom" and m.action == Marker.ADD
        by_ns.setdefault(m.ns, []).append(m)
    assert sorted(by_ns) == ["dcm_targets", "footholds", "path", "stance", "timing"]
    holds = by_ns["footholds"]
    assert [(m.pose.position.x, m.pose.position.y) for m in holds] == [(0.10, -0.07), (0.20, 0.07)]
    assert holds[0].color.r > holds[0].color.b  # stance left: p1 is the right foot's (red), p2 the left's
    assert holds[1].color.b > holds[1].color.r
    dcm = by_ns["dcm_targets"]
    assert dcm[0].pose.position.x == pytest.approx(0.11) and dcm[0].pose.position.y == pytest.approx(-0.05)
    assert len(by_ns["path"][0].points) == 3
    assert "T* 0.230 s" in by_ns["timing"][0].text
    assert [m.action for m in markers.plan_markers(_plan(valid=False)).markers] == [Marker.DELETEALL]
    broken = markers.plan_markers(_plan(footholds=((0.1, -0.07, 0.0), (math.nan, 0.07, 0.0)))).markers
    assert all(math.isfinite(v) for m in broken for v in _numbers(m))  # never a NaN on the wire
    assert len([m for m in broken if m.ns == "footholds"]) == 1


def _field_exists(type_name: str, path: str) -> bool:
    """``path`` like 'footholds[0].x' is a field of the ROS message type ``pkg/msg/Type``."""
    import importlib
    import re

    pkg, _, name = type_name.split("/")
    cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
    for part in path.split("."):
        field, index = re.fullmatch(r"(\w+)(\[\d+\])?", part).groups()
        if cls is None or field not in cls.get_fields_and_field_types():
            return False
        ftype = cls.get_fields_and_field_types()[field]
        if index:
            seq = re.fullmatch(r"sequence<([^,>]+)(,\s*\d+)?>|([^\[]+)\[\d*\]", ftype)
            if not seq:
                return False
            ftype = seq.group(1) or seq.group(3)
        if "/" in ftype:
            p, n = ftype.split("/")
            cls = getattr(importlib.import_module(f"{p}.msg"), n)
        else:
            cls = None  # a primitive: must be the last part
    return True


def test_layout_file_is_generated_and_shows_existing_topics_and_fields():
    assert layout.LAYOUT_PATH.read_text() == layout.render()
    doc = json.loads(layout.LAYOUT_PATH.read_text())
    types = {("/" + t).replace("//", "/"): ty for t, ty in config.GRAPH_TOPICS.items()}
    panels = doc["configById"]

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(doc["layout"])) == sorted(panels)
    assert {p.split("!")[0] for p in panels} >= {"3D", "Plot", "DiagnosticSummary"}
    three_d = panels["3D!bruce"]
    assert {"/robot_description", "/footstep_markers"} <= set(three_d["topics"]) <= set(types)
    assert three_d["fixedFrame"] == "odom" and three_d["followTf"] == "base_link"
    plotted = [s["value"] for k, p in panels.items() if k.startswith("Plot!") for s in p["paths"]]
    assert any("dcm" in v for v in plotted) and any("footholds" in v for v in plotted)
    assert any("step_duration" in v for v in plotted) and any("joint_states" in v for v in plotted)
    for value in plotted:
        topic, _, path = value.partition(".")
        assert topic in types, value
        assert _field_exists(types[topic], path), value
    assert panels["DiagnosticSummary!bruce"]["topicToRender"] in types
    assert panels["RawMessages!status"]["topicPath"] in types
    assert not _field_exists("bruce_msgs/msg/RobotState", "dcm.w")  # the check can fail


def test_every_advertised_graph_topic_has_an_installed_schema():
    from bruce_viz.foxglove_bridge import schema_for

    for topic, type_name in config.GRAPH_TOPICS.items():
        cls, schema = schema_for(type_name)
        assert cls.__name__ == type_name.split("/")[-1], topic
        assert "=" * 80 in schema or "/" not in schema.split("\n", 1)[0], topic
    _cls, tf_schema = schema_for("tf2_msgs/msg/TFMessage")
    assert tf_schema.startswith("geometry_msgs/TransformStamped[] transforms\n")
    assert "MSG: geometry_msgs/Transform\n" in tf_schema and "MSG: builtin_interfaces/Time\n" in tf_schema


def test_every_profile_runs_the_state_publisher_and_foxglove_on_request():
    from bruce_bringup.graph import GraphOptions, graph_specs

    for profile in ("sim", "hw", "fake-hw"):
        specs = {s.name: s for s in graph_specs(GraphOptions(profile=profile, namespace="r1",
                                                            extra_ros_args=["-p", "control_rate_hz:=1000"]))}
        assert "state_publisher" in specs and "foxglove" not in specs
        cmd = specs["state_publisher"].command()
        assert "bruce_viz.state_publisher" in cmd and "__ns:=/r1" in cmd
        assert "control_rate_hz:=1000" not in cmd  # the controllers' -p values would fail its schema
        assert list(specs)[0] == "state_publisher"  # stopped first: it only watches
        bridge = {s.name: s for s in graph_specs(GraphOptions(profile=profile, foxglove=True))}["foxglove"]
        cmd = bridge.command()
        assert cmd[cmd.index("--host") + 1] == "127.0.0.1" and cmd[cmd.index("--port") + 1] == "8765"
        assert ("--sim-time" in cmd) == (profile == "sim") and cmd.index("--port") < cmd.index("--ros-args")
    bridge = {s.name: s for s in graph_specs(GraphOptions(foxglove=True, foxglove_host="0.0.0.0",
                                                          foxglove_port=9000))}["foxglove"].command()
    assert bridge[bridge.index("--host") + 1] == "0.0.0.0" and bridge[bridge.index("--port") + 1] == "9000"
    assert "state_publisher" not in {s.name for s in graph_specs(GraphOptions(state_publisher=False))}


# --- the graph: sim (lockstep) + joint-PD hold + estimator + state publisher + Foxglove bridge ------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    """The hold profile in lockstep with the bridge, recorded to a bag (the recorder takes every topic)."""
    import yaml

    from bruce_bringup.graph import GraphOptions, graph_specs
    from bruce_bringup.launcher import Launcher

    domain = next(conftest._domains) % conftest.DOMAIN_RANGE + 1  # as the ros_domain fixture picks them
    port = _free_port()
    tmp = tmp_path_factory.mktemp("viz_graph")
    bag = tmp / "bag"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROS_DOMAIN_ID", str(domain))
        mp.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        specs = graph_specs(GraphOptions(profile="sim", lockstep=True, hold=True, foxglove=True, foxglove_port=port,
                                         record=bag))
        launcher = Launcher(specs, log_dir=tmp / "logs", quiet=True)
        t_start = time.monotonic()
        launcher.start()
        # a second state publisher on /joint_states + /odom (source:=joint_states; the graph's default is
        # /robot_state), its outputs under *_rs
        from bruce_viz.config import STATE_PUBLISHER_PARAMS

        values = {q.name: q.default for q in STATE_PUBLISHER_PARAMS} | {"source": "joint_states"}
        (tmp / "rs.yaml").write_text(yaml.safe_dump({"/**": {"ros__parameters": values}}))
        rs = conftest.NodeProcess("bruce_viz.state_publisher", tmp / "rs.yaml",
                                  "-r", "__node:=bruce_state_publisher_rs", "-r", "/tf:=/tf_rs",
                                  "-r", "/tf_static:=/tf_static_rs", "-r", "robot_description:=robot_description_rs",
                                  "-r", "footstep_markers:=footstep_markers_rs")
        try:
            yield {"port": port, "launcher": launcher}
        finally:
            # The recorder (started first) finds new topics every DISCOVER_PERIOD_S; the viewers stop first. If the
            # tests were quicker than the viewers' start-up plus a discovery period, the latched topics would miss
            # the bag (seen once in CI): give the graph that long before stopping it.
            from bruce_tools.recorder import DISCOVER_PERIOD_S

            time.sleep(max(0.0, t_start + VIEWER_STARTUP_S + 2 * DISCOVER_PERIOD_S - time.monotonic()))
            rs_code, rs_out = rs.stop()
            codes = launcher.shutdown()
    assert rs_code == 0, rs_out
    assert codes.get("state_publisher") == 0 and codes.get("foxglove") == 0, codes
    # the viewers' topics are in the bag (the latched ones although the recorder started first)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts.get("/robot_description", 0) >= 1 and counts.get("/tf_static", 0) >= 1, counts
    assert counts.get("/tf", 0) >= 10, counts


def _probe():
    import rclpy
    from rclpy.node import Node

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    return ctx, Node("test_viz_probe", context=ctx)


@pytest.mark.ros
def test_state_publisher_gives_the_urdf_and_a_tf_tree_rooted_at_odom(graph):
    import rclpy
    from std_msgs.msg import String

    from bruce_viz.polling import latched
    from tf2_msgs.msg import TFMessage

    ctx, node = _probe()
    got = {"urdf": None, "tf": {}, "static": {}}

    def on_tf(store):
        def cb(msg):
            for t in msg.transforms:
                tr, r = t.transform.translation, t.transform.rotation
                store[t.child_frame_id] = (t.header.frame_id, t.child_frame_id, (tr.x, tr.y, tr.z),
                                           (r.x, r.y, r.z, r.w))
        return cb

    def rooted_at_odom(child):
        seen = set()
        while child in got["tf"] and child not in seen:
            seen.add(child)
            child = got["tf"][child][0]
        return child == "odom"

    def soles(side):
        pose = _compose(list(got["tf"].values()) + list(got["static"].values()))
        return pose(f"toe_{side}").translation, pose(f"heel_{side}").translation

    def on_the_ground():  # once the estimator has its height (before, /odom has the base at the origin)
        return all(abs(z) < 0.02 for s in "lr" for z in (soles(s)[0][2], soles(s)[1][2]))

    def ready():
        return (got["urdf"] is not None and len(got["static"]) >= 9 and sum(rooted_at_odom(c) for c in got["tf"]) >= 11
                and on_the_ground())

    node.create_subscription(String, "robot_description", lambda m: got.__setitem__("urdf", m.data), latched())
    node.create_subscription(TFMessage, "/tf", on_tf(got["tf"]), 10)
    node.create_subscription(TFMessage, "/tf_static", on_tf(got["static"]), latched())
    try:
        ok = conftest.spin_until(node, ready, GRAPH_DEADLINE_S)
        grounded = {s: soles(s) for s in "lr"} if got["tf"] and got["static"] else None
        assert ok, (got["urdf"] is not None, sorted(got["tf"]), sorted(got["static"]), grounded,
                    graph["launcher"].dead())
        assert got["urdf"] == urdf_text()
        pairs = {(p, c) for p, c, _t, _q in got["tf"].values()}
        assert ("odom", "base_link") in pairs and len(pairs) >= 11
        assert {(f"ankle_pitch_link_{s}", f"{tag}_{s}") for s in "lr" for tag in ("toe", "heel", "sole")} <= {
            (p, c) for p, c, _t, _q in got["static"].values()}
        assert all(math.isfinite(v) for p, c, t, q in got["tf"].values() for v in (*t, *q))
        for s in "lr":  # the robot stands on its soles: toe ahead of heel by the foot's length, both on the ground
            toe, heel = soles(s)
            assert np.linalg.norm(toe - heel) == pytest.approx(generate.TOE_X - generate.HEEL_X, abs=1e-6)
            assert toe[0] > heel[0]
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


@pytest.mark.ros
def _tf_tree(topic: str, graph) -> tuple[dict, list]:
    """Child -> parent of every frame on ``topic`` once 11 are rooted at odom, and the base heights seen."""
    import rclpy

    from tf2_msgs.msg import TFMessage

    ctx, node = _probe()
    tf, base_z = {}, []

    def on_tf(msg):
        for t in msg.transforms:
            tf[t.child_frame_id] = t.header.frame_id
            if t.child_frame_id == "base_link":
                base_z.append(t.transform.translation.z)

    def rooted_at_odom(child):
        for _ in range(len(tf) + 1):
            if child == "odom":
                return True
            child = tf.get(child)
        return False

    node.create_subscription(TFMessage, topic, on_tf, 10)
    try:
        ok = conftest.spin_until(node, lambda: len(base_z) >= 5 and sum(map(rooted_at_odom, list(tf))) >= 11,
                                 GRAPH_DEADLINE_S)
        assert ok, (tf, base_z[:5], graph["launcher"].dead())
        assert tf["base_link"] == "odom" and all(map(rooted_at_odom, tf))
        return tf, base_z
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_state_publisher_on_robot_state_has_the_base_only_when_the_estimate_is_valid(graph):
    """The default source: the estimator's /robot_state; never the origin of an estimator still initialising,
    the base stands at its height."""
    _tf, base_z = _tf_tree("/tf", graph)
    assert all(0.3 < z < 0.55 for z in base_z), base_z[:10]


def test_state_publisher_on_joint_states_gives_the_same_tree(graph):
    """source:=joint_states, the robot_state_publisher way: the leg joints from /joint_states, the base from /odom."""
    tf, base_z = _tf_tree("/tf_rs", graph)
    assert len(tf) >= 11 and all(math.isfinite(z) for z in base_z)


async def _foxglove_session(port: int, wanted: set[str], deadline: float):
    """Connect, collect the advertised channels, subscribe to ``wanted`` once all are advertised, and
    return (serverInfo, channels by topic, {topic: [payload, ...]}) when every one of them has sent a message."""
    import websockets

    while True:
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],
                                          max_size=None, open_timeout=5)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.2)
    channels, received, sub_topic, info = {}, {}, None, {}
    async with ws:
        while time.monotonic() < deadline:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.1, min(1.0, deadline - time.monotonic())))
            except asyncio.TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "serverInfo":
                    info.update(msg)
                if msg.get("op") == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
                if sub_topic is None and wanted <= set(channels):
                    sub_topic = {i: t for i, t in enumerate(sorted(wanted))}
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": i, "channelId": channels[t]["id"]} for i, t in sub_topic.items()]}))
            elif frame[0] == 0x01 and sub_topic is not None:  # message data: sub id, log time, payload
                sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
                received.setdefault(sub_topic[sub_id], []).append(bytes(frame[13:]))
                if set(received) == wanted and len(received["/joint_states"]) >= 3:
                    break
    return info, channels, received


@pytest.mark.ros
def test_foxglove_bridge_advertises_ros2_schemas_and_forwards_cdr(graph):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from tf2_msgs.msg import TFMessage

    wanted = {"/tf", "/joint_states", "/robot_description"}
    info, channels, received = asyncio.run(_foxglove_session(graph["port"], wanted,
                                                             time.monotonic() + GRAPH_DEADLINE_S))
    assert "time" in info.get("capabilities", []), info  # the sim profile: the robot's time (/clock)
    assert wanted <= set(channels), sorted(channels)
    assert set(received) == wanted, {t: len(v) for t, v in received.items()}
    for topic in ("/tf", "/tf_static", "/robot_description", "/joint_states", "/robot_state", "/footstep_plan",
                  "/controller_status", "/diagnostics", "/odom", "/cmd_vel", "/footstep_markers"):
        c = channels[topic]
        assert c["encoding"] == "cdr" and c["schemaEncoding"] == "ros2msg", c
        assert c["schemaName"] == config.GRAPH_TOPICS.get(topic) or c["schemaName"] == config.GRAPH_TOPICS.get(
            topic.lstrip("/")), c
    assert channels["/tf"]["schemaName"] == "tf2_msgs/msg/TFMessage"
    assert channels["/tf"]["schema"].startswith("geometry_msgs/TransformStamped[] transforms")
    # the payloads are the publishers' CDR, as they were
    js = deserialize_message(received["/joint_states"][-1], JointState)
    assert tuple(js.name) == desc.JOINT_NAMES and len(js.position) == desc.N_JOINTS
    assert deserialize_message(received["/robot_description"][0], String).data == urdf_text()
    tf = deserialize_message(received["/tf"][-1], TFMessage)
    assert len(tf.transforms) >= 10 and all(t.child_frame_id for t in tf.transforms)
