"""bruce record: a rosbag2-style MCAP that loses nothing at 1 kHz and that an independent
reader (rosbags) decodes to the published values; bruce play republishes it."""

import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
import uuid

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
    from rclpy.duration import Duration
    rclpy.init()
    n = Node("stream")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    js = n.create_publisher(JointState, "joint_states", qos)
    st = n.create_publisher(ControllerStatus, "controller_status", qos)
    t_end = time.monotonic() + 30
    while (js.get_subscription_count() == 0 or st.get_subscription_count() == 0) and time.monotonic() < t_end:
        rclpy.spin_once(n, timeout_sec=0.05)
    N = int(sys.argv[1])
    for i in range(N):
        m = JointState(name=["a", "b"], position=[float(i), 0.5 * i], velocity=[1.0, 2.0], effort=[])
        m.header.stamp.sec, m.header.stamp.nanosec = i // 1000, (i % 1000) * 1000000
        js.publish(m)
        if i % 50 == 0:
            st.publish(ControllerStatus(node="test", mode=2, tick_time_us=float(i), reason=f"tick {i}"))
        if i == 0:  # matched both ways once every reader acknowledged the first message: the stream starts
            for p in (js, st):
                assert p.wait_for_all_acked(Duration(seconds=30)), "the first message was not acknowledged"
            t0 = time.monotonic()
        delay = t0 + (i + 1) * 0.001 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    for p in (js, st):  # every message is in the recorder's reader before this process goes
        assert p.wait_for_all_acked(Duration(seconds=30)), "not acknowledged"
    print("published", N, flush=True)
""")


class _RecorderOutput:
    """A recorder's output as it comes (its progress line ends in \\r, so it is read in bytes)."""

    def __init__(self, proc: subprocess.Popen):
        self.proc, self.text = proc, ""
        self._thread = threading.Thread(target=self._pump, daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        for chunk in iter(lambda: os.read(self.proc.stdout.fileno(), 4096), b""):
            self.text += chunk.decode(errors="replace")

    def recorded(self) -> int:
        """The recorder's own count of the messages it has written (its progress line, once a second)."""
        counts = re.findall(r"bruce record: (\d+) messages", self.text)
        return int(counts[-1]) if counts else -1

    def stop(self) -> tuple[int, str]:
        """SIGINT; the exit code and the whole output."""
        self.proc.send_signal(signal.SIGINT)
        code = self.proc.wait(timeout=30)
        self._thread.join(timeout=30)
        return code, self.text


def _start_counting_recorder(bag, *topics) -> _RecorderOutput:
    return _RecorderOutput(subprocess.Popen([sys.executable, "-m", "bruce_tools.recorder", "-o", str(bag),
                                             *topics], stdout=subprocess.PIPE, stderr=subprocess.STDOUT))


def test_records_1khz_for_10_s_without_loss_and_rosbags_reads_it(ros_domain, tmp_path):
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "run"
    rec = _start_counting_recorder(bag, "/joint_states", "/controller_status")
    script = tmp_path / "pub.py"
    script.write_text(PUBLISHER)
    n = 10_000
    try:
        pub = subprocess.run([sys.executable, str(script), str(n)], capture_output=True, text=True, timeout=120)
        assert "published" in pub.stdout, pub.stdout + pub.stderr
        # stopped once it has written every message (the publisher's last ones are acknowledged by now)
        _wait(lambda: rec.recorded() >= n + n // 50, "the recorder to write every message")
    finally:
        code, out = rec.stop()
    assert code == 0, out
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

    from bruce_common.ros_runtime import reliable_qos

    bag = tmp_path / "small"
    rec = _start_counting_recorder(bag, "/joint_states")
    script = tmp_path / "pub.py"
    script.write_text(PUBLISHER.replace('st.get_subscription_count() == 0', 'False'))
    try:
        pub = subprocess.run([sys.executable, str(script), "1000"], capture_output=True, text=True, timeout=120)
        assert "published" in pub.stdout, pub.stdout + pub.stderr
        _wait(lambda: rec.recorded() >= 1000, "the recorder to write every message")
    finally:
        code, out = rec.stop()
    assert code == 0, out
    got = []
    # a deep queue: on a loaded machine the probe may stall for more than 0.1 s (keep-last 100 would drop)
    rclpy_node.create_subscription(JointState, "joint_states", lambda m: got.append(m.position[0]),
                                   reliable_qos(5000))
    # no settling time here: the player itself waits for this subscriber (--delay: the deadline of that wait)
    play = subprocess.Popen([sys.executable, "-c", "from bruce_tools.recorder import play_main; "
                             f"raise SystemExit(play_main(['{bag}', '--delay', '30']))"], stdout=subprocess.PIPE,
                            text=True)
    assert spin_until(rclpy_node, lambda: bool(got) and got[-1] == 999.0, 60.0), got[-3:]
    play.wait(timeout=30)
    assert got == [float(i) for i in range(1000)]  # the player waits for discovery: nothing lost


# --- a killed recorder: the bag survives (fault injection) ---------------------------------------

LOSS_BOUND_S = 1.0  # a bag killed at any moment loses at most this much of the last messages
KILL_TIMEOUT_S = 30.0  # deadlines of the conditions the kills wait for (never reached when all is well)
POLL_S = 0.002
KILL_N = 5000  # 5 s at 1 kHz
PROGRESS_EVERY = 100
STATUS_EVERY = 50

# the index in position[0], the wall time of publishing in the stamp; waits for K recorders on both
# topics; the topics under a unique prefix (other graphs on this machine may share the domain id)
KILL_PUBLISHER = textwrap.dedent("""
    import sys, time
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from bruce_msgs.msg import ControllerStatus
    from rclpy.duration import Duration
    rclpy.init()
    n = Node("stream")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    N, K, EVERY, STATUS = (int(a) for a in sys.argv[1:5])
    js = n.create_publisher(JointState, sys.argv[5] + "/joint_states", qos)
    st = n.create_publisher(ControllerStatus, sys.argv[5] + "/controller_status", qos)
    t_end = time.monotonic() + 30
    while (js.get_subscription_count() < K or st.get_subscription_count() < K) and time.monotonic() < t_end:
        rclpy.spin_once(n, timeout_sec=0.05)
    for i in range(N):
        m = JointState(name=["a", "b"], position=[float(i), 0.5 * i], velocity=[1.0, 2.0], effort=[])
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
        js.publish(m)
        if i % STATUS == 0:
            st.publish(ControllerStatus(node="test", mode=2, tick_time_us=float(i), reason=f"tick {i}"))
        if i == 0:  # matched both ways once every reader acknowledged the first message: the stream starts
            for p in (js, st):
                assert p.wait_for_all_acked(Duration(seconds=30)), "the first message was not acknowledged"
            t0 = time.monotonic()
        if i % EVERY == 0:
            print("sent", i, flush=True)
        delay = t0 + (i + 1) * 0.001 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    print("published", N, flush=True)
""")


def _start_recorder(bag, *topics):
    return subprocess.Popen([sys.executable, "-m", "bruce_tools.recorder", "-o", str(bag), *topics, "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait(predicate, what: str, timeout: float = KILL_TIMEOUT_S) -> None:
    t_end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < t_end, f"timed out waiting for {what}"
        time.sleep(POLL_S)


def _read_with_rosbags(bag):
    """[(topic, message)] as the independent reader decodes them."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        return [(conn.topic, reader.deserialize(raw, conn.msgtype))
                for conn, _t, raw in reader.messages(connections=reader.connections)]


def _read_killed_bag(bag):
    """Read directly; if the reader refuses the file, `bruce bag reindex` and read again.
    Returns (messages, whether reindex was needed)."""
    from bruce_tools.recorder import bag_main

    try:
        return _read_with_rosbags(bag), False
    except Exception:  # noqa: BLE001 - whatever the reader raises on a file without its end
        assert bag_main(["reindex", str(bag)]) == 0
        return _read_with_rosbags(bag), True


def test_a_sigkilled_recorder_loses_at_most_the_last_second(ros_domain, tmp_path):
    """SIGKILL at four moments (before any message; right after its first chunk is on disk; at an
    arbitrary point of the stream; the instant its file grows, i.e. while or right after it wrote a
    chunk): rosbags reads every message published up to 1 s before the kill, directly or after
    `bruce bag reindex`, and nothing else; bruce play's reader (mcap) agrees."""
    from bruce_tools.recorder import read_bag

    prefix = f"/kill_test_{uuid.uuid4().hex[:12]}"
    js_topic, st_topic = f"{prefix}/joint_states", f"{prefix}/controller_status"
    # killed the moment its bag file exists (recording a topic nobody publishes)
    early = _start_recorder(tmp_path / "early", f"{prefix}/nothing")
    try:
        _wait(lambda: (tmp_path / "early" / "early_0.mcap").exists(), "the early recorder's bag file")
    finally:
        early.kill()
        early.communicate(timeout=30)
    assert _read_killed_bag(tmp_path / "early")[0] == []

    names = ("first_chunk", "mid_stream", "growing")
    recs = {n: _start_recorder(tmp_path / n, js_topic, st_topic) for n in names}
    script = tmp_path / "pub.py"
    script.write_text(KILL_PUBLISHER)
    pub = subprocess.Popen([sys.executable, str(script), str(KILL_N), str(len(names)), str(PROGRESS_EVERY),
                            str(STATUS_EVERY), prefix], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sent = [-1]

    def pump():
        for line in pub.stdout:
            if line.startswith("sent "):
                sent[0] = int(line.split()[1])

    threading.Thread(target=pump, daemon=True).start()
    size = {n: lambda n=n: (tmp_path / n / f"{n}_0.mcap").stat().st_size for n in names}
    t_kill = {}

    def kill(n):
        t_kill[n] = time.time_ns()
        recs[n].kill()

    try:
        _wait(lambda: sent[0] >= 0, "the first message")
        s0 = size["first_chunk"]()
        _wait(lambda: size["first_chunk"]() > s0, "the first chunk on disk")
        kill("first_chunk")
        _wait(lambda: sent[0] >= KILL_N // 2, "half of the stream")
        kill("mid_stream")
        s0 = size["growing"]()
        _wait(lambda: size["growing"]() != s0, "the file to grow")
        kill("growing")
    finally:
        for p in (*recs.values(), pub):
            if p.poll() is None:
                p.kill()
            p.communicate(timeout=30)
    for n in names:
        msgs, reindexed = _read_killed_bag(tmp_path / n)
        assert {topic for topic, _m in msgs} == {js_topic, st_topic}, n
        seq = [m.position[0] for topic, m in msgs if topic == js_topic]
        stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for topic, m in msgs if topic == js_topic]
        status = [m.tick_time_us for topic, m in msgs if topic == st_topic]
        assert seq == [float(i) for i in range(len(seq))], n  # from the first message, none missing, in order
        assert all(m.position[1] == 0.5 * m.position[0] for topic, m in msgs if topic == js_topic)
        assert status == [float(i) for i in range(0, STATUS_EVERY * len(status), STATUS_EVERY)], n
        lost_s = (t_kill[n] - stamps[-1]) * 1e-9  # every message published before the last one is in
        print(f"{n}: {len(seq)} messages, the last published {lost_s:.3f} s before the kill"
              f"{', after reindex' if reindexed else ', read directly'}")
        assert lost_s <= LOSS_BOUND_S, (n, lost_s)
        assert len(list(read_bag(tmp_path / n))) == len(msgs), n  # bruce play reads the same bag


def test_record_refuses_an_existing_output(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("precious\n")
    out = subprocess.run([sys.executable, "-m", "bruce_tools.recorder", "-o", str(bag), "--duration", "0", "--quiet"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode != 0
    assert len(out.stderr.strip().splitlines()) == 1 and "already exists" in out.stderr, out.stderr
    assert (bag / "metadata.yaml").read_text() == "precious\n" and sorted(p.name for p in bag.iterdir()) == [
        "metadata.yaml"]


def test_sighup_finishes_the_bag(ros_domain, tmp_path):
    """The terminal of `bruce record` closed: the bag is finished (summary written) as on Ctrl-C."""
    from mcap.reader import make_reader

    bag = tmp_path / "hup"
    rec = _start_recorder(bag, f"/hup_test_{uuid.uuid4().hex[:12]}/nothing")
    try:
        _wait(lambda: (bag / "metadata.yaml").exists(), "the bag")
        rec.send_signal(signal.SIGHUP)
        out, _ = rec.communicate(timeout=KILL_TIMEOUT_S)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.communicate(timeout=KILL_TIMEOUT_S)
    assert rec.returncode == 0, out
    with open(bag / "hup_0.mcap", "rb") as fh:
        assert make_reader(fh).get_summary() is not None


def _string_cdr(text: str) -> bytes:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    return serialize_message(String(data=text))


def test_every_crash_state_of_the_file_is_read_directly_or_after_reindex(tmp_path):
    """The file as a kill leaves it, at any byte: between chunks it is a complete MCAP that rosbags
    reads as it is (with the metadata.yaml of that moment); while a chunk is being written it is a
    prefix of the data section, and reindex recovers every complete chunk before the cut (a direct
    read of such a file may refuse it, never return anything wrong)."""
    from mcap.reader import make_reader

    from bruce_tools.recorder import METADATA, BagWriter, TopicInfo, bag_main, schema_text

    n_chunks, per_chunk, tail = 4, 25, 50  # tail: Data End (13) + Footer (29) + magic (8) bytes
    w = BagWriter(tmp_path / "bag", chunk_period_s=float("inf"))
    cid = w.add_topic(TopicInfo("/chatter", "std_msgs/msg/String", "", ""), schema_text("std_msgs/msg/String"))

    def snapshot():
        return w.path.read_bytes(), (w.dir / METADATA).read_bytes()

    between = [snapshot()]  # the files between chunks (after 0, 1, ... chunks)
    for k in range(n_chunks):
        for i in range(k * per_chunk, (k + 1) * per_chunk):
            w.write(cid, 1_000_000_000 + i, _string_cdr(f"m{i}"))
        if k < n_chunks - 1:
            w.flush()
            between.append(snapshot())
    w.close()
    final = w.path.read_bytes()

    def expect(n):
        return [f"m{i}" for i in range(n)]

    def bag_of(name, data, metadata=None):
        bag = tmp_path / name
        bag.mkdir()
        (bag / "bag_0.mcap").write_bytes(data)
        if metadata is not None:
            (bag / METADATA).write_bytes(metadata)
        return bag

    assert [m.data for _t, m in _read_with_rosbags(w.dir)] == expect(n_chunks * per_chunk)
    with open(w.path, "rb") as fh:
        chunk_ends = [c.chunk_start_offset + c.chunk_length for c in make_reader(fh).get_summary().chunk_indexes]
    assert len(chunk_ends) == n_chunks
    for k, (data, metadata) in enumerate(between):  # killed between chunks: read as it is
        assert final.startswith(data[:-tail]) and data[-tail:] != final[len(data) - tail:len(data)], k
        assert [m.data for _t, m in _read_with_rosbags(bag_of(f"between{k}", data, metadata))] == expect(
            k * per_chunk), k

    starts = [len(data) - tail for data, _m in between]  # where each chunk was written
    cuts = {0, 1, 7, 8, 9, 16, len(final) - 1, len(final)}  # an empty file, the magic, the header, the summary
    for start, end in zip(starts, chunk_ends):
        cuts |= {start + d for d in (1, 8, 9, 10, 40)} | {(start + end) // 2, end - 1, end, end + 1, end + 30}
    for cut in sorted(c for c in cuts if c <= len(final)):
        bag = bag_of(f"cut{cut}", final[:cut])
        try:
            got = [m.data for _t, m in _read_with_rosbags(bag)]
        except Exception:  # noqa: BLE001 - refusing the file is fine: reindex is the way then
            got = None
        assert got is None or got == expect(len(got)), cut
        assert bag_main(["reindex", str(bag)]) == 0, cut
        complete = sum(end <= cut for end in chunk_ends)
        assert [m.data for _t, m in _read_with_rosbags(bag)] == expect(complete * per_chunk), cut


def test_reindex_skips_a_corrupt_chunk_and_refuses_what_is_not_a_bag(tmp_path, capsys):
    from mcap.reader import make_reader

    from bruce_tools.recorder import BagWriter, TopicInfo, bag_main, schema_text

    n_chunks, per_chunk = 3, 20
    w = BagWriter(tmp_path / "bag", chunk_period_s=float("inf"))
    cid = w.add_topic(TopicInfo("/chatter", "std_msgs/msg/String", "", ""), schema_text("std_msgs/msg/String"))
    for i in range(n_chunks * per_chunk):
        w.write(cid, 1_000_000_000 + i, _string_cdr(f"m{i}"))
        if (i + 1) % per_chunk == 0 and i + 1 < n_chunks * per_chunk:
            w.flush()
    w.close()
    with open(w.path, "rb") as fh:
        second = make_reader(fh).get_summary().chunk_indexes[1]
    data = bytearray(w.path.read_bytes())
    data[second.chunk_start_offset + second.chunk_length - 1] ^= 0xFF  # a flipped bit in its compressed data
    w.path.write_bytes(bytes(data))
    assert bag_main(["reindex", str(w.dir)]) == 0
    assert "skipped 1 corrupt chunks" in capsys.readouterr().out
    kept = [*range(per_chunk), *range(2 * per_chunk, 3 * per_chunk)]  # the first and the third chunk
    assert [m.data for _t, m in _read_with_rosbags(w.dir)] == [f"m{i}" for i in kept]

    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.mcap").write_text("not a bag\n")
    assert bag_main(["reindex", str(other)]) != 0
    assert bag_main(["reindex", str(tmp_path / "missing")]) != 0
    assert (other / "notes.mcap").read_text() == "not a bag\n" and not (other / "metadata.yaml").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("bruce bag reindex: ") for line in err), err
