"""bruce record: a rosbag2-style MCAP that loses nothing at 1 kHz and that an independent
reader (rosbags) decodes to the published values; bruce play republishes it."""

import signal
import subprocess
import sys
import textwrap
import time

import pytest

from .conftest import spin_until

pytestmark = pytest.mark.ros

PUBLISHER = textwrap.dedent("""
    import sys, time
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from bruce_msgs.msg import ControllerStatus
    rclpy.init()
    n = Node("stream")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    js = n.create_publisher(JointState, "joint_states", qos)
    st = n.create_publisher(ControllerStatus, "controller_status", qos)
    t_end = time.monotonic() + 30
    while (js.get_subscription_count() == 0 or st.get_subscription_count() == 0) and time.monotonic() < t_end:
        rclpy.spin_once(n, timeout_sec=0.05)
    time.sleep(0.5)
    N = int(sys.argv[1])
    t0 = time.monotonic()
    for i in range(N):
        m = JointState(name=["a", "b"], position=[float(i), 0.5 * i], velocity=[1.0, 2.0], effort=[])
        m.header.stamp.sec, m.header.stamp.nanosec = i // 1000, (i % 1000) * 1000000
        js.publish(m)
        if i % 50 == 0:
            st.publish(ControllerStatus(node="test", mode=2, tick_time_us=float(i), reason=f"tick {i}"))
        delay = t0 + (i + 1) * 0.001 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    time.sleep(1.0)
    print("published", N, flush=True)
""")


def test_records_1khz_for_10_s_without_loss_and_rosbags_reads_it(ros_domain, tmp_path):
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "run"
    rec = subprocess.Popen([sys.executable, "-m", "bruce_bringup.recorder", "-o", str(bag), "/joint_states",
                            "/controller_status", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           text=True)
    script = tmp_path / "pub.py"
    script.write_text(PUBLISHER)
    n = 10_000
    try:
        pub = subprocess.run([sys.executable, str(script), str(n)], capture_output=True, text=True, timeout=120)
        assert "published" in pub.stdout, pub.stdout + pub.stderr
    finally:
        rec.send_signal(signal.SIGINT)
        out, _ = rec.communicate(timeout=30)
    assert rec.returncode == 0, out
    assert (bag / "metadata.yaml").exists()
    with AnyReader([bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns["/joint_states"].msgtype == "sensor_msgs/msg/JointState"
        seq, status = [], []
        for conn, _t, raw in reader.messages(connections=reader.connections):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/joint_states":
                seq.append(msg.position[0])
                assert msg.position[1] == 0.5 * msg.position[0] and list(msg.name) == ["a", "b"]
            else:
                status.append((msg.tick_time_us, msg.reason))
    assert seq == [float(i) for i in range(n)]  # every message, in order, identical values
    assert status == [(float(i), f"tick {i}") for i in range(0, n, 50)]


def test_play_republishes_a_recorded_bag(rclpy_node, tmp_path):
    from sensor_msgs.msg import JointState

    from bruce_description.ros_runtime import reliable_qos

    bag = tmp_path / "small"
    rec = subprocess.Popen([sys.executable, "-m", "bruce_bringup.recorder", "-o", str(bag), "/joint_states",
                            "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    script = tmp_path / "pub.py"
    script.write_text(PUBLISHER.replace('st.get_subscription_count() == 0', 'False'))
    try:
        subprocess.run([sys.executable, str(script), "1000"], capture_output=True, text=True, timeout=120)
    finally:
        rec.send_signal(signal.SIGINT)
        rec.communicate(timeout=30)
    got = []
    # a deep queue: on a loaded machine the probe may stall for more than 0.1 s (keep-last 100 would drop)
    rclpy_node.create_subscription(JointState, "joint_states", lambda m: got.append(m.position[0]),
                                   reliable_qos(5000))
    time.sleep(0.5)
    play = subprocess.Popen([sys.executable, "-c", "from bruce_bringup.recorder import play_main; "
                             f"raise SystemExit(play_main(['{bag}']))"], stdout=subprocess.PIPE, text=True)
    assert spin_until(rclpy_node, lambda: bool(got) and got[-1] == 999.0, 60.0), got[-3:]
    play.wait(timeout=30)
    assert got == [float(i) for i in range(1000)]  # the player waits for discovery: nothing lost
