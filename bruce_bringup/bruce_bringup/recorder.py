"""MCAP bags shaped like rosbag2's (there is no rosbag2 here): `bruce record` and `bruce play`.

A bag is a directory ``BAG/`` with ``BAG_0.mcap`` (profile ``ros2``, ``ros2msg`` schemas
with their RIHS01 type hashes, CDR messages, the publishers' QoS in the channel metadata
``offered_qos_profiles``, zstd chunks) and ``metadata.yaml`` beside it, as rosbag2 writes
them, so `ros2 bag info/play` and independent readers (the `rosbags` package, Foxglove)
open it. Messages are recorded from raw (serialized) subscriptions: nothing is decoded.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
import time
from pathlib import Path

from bruce_description.rosenv import apply_ros_env_defaults

PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
              "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


def _share_dir(pkg: str) -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(pkg))


def msg_text(type_name: str) -> str:
    """The .msg text of ``pkg/msg/Type`` (installed under share/pkg/msg/)."""
    pkg, _, name = type_name.split("/")
    return (_share_dir(pkg) / "msg" / f"{name}.msg").read_text()


def _field_types(text: str, pkg: str) -> list[str]:
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line.split()[0] or (len(line.split()) > 2 and line.split()[2].startswith("=")):
            continue
        typ = re.sub(r"\[.*\]$", "", line.split()[0])
        typ = re.sub(r"<=\d+$", "", typ)
        if typ in PRIMITIVES:
            continue
        if typ == "Header":
            typ = "std_msgs/Header"
        if "/" not in typ:
            typ = f"{pkg}/{typ}"
        p, n = typ.split("/")[0], typ.split("/")[-1]
        out.append(f"{p}/msg/{n}")
    return out


def schema_text(type_name: str) -> str:
    """ros2msg schema: the type's .msg, then every dependency (depth first, once) after a
    line of 80 '=' and ``MSG: pkg/Type``."""
    seen, order = {type_name}, []

    def visit(t):
        for dep in _field_types(msg_text(t), t.split("/")[0]):
            if dep not in seen:
                seen.add(dep)
                order.append(dep)
                visit(dep)

    visit(type_name)
    parts = [msg_text(type_name).rstrip("\n")]
    for dep in order:
        pkg, _, name = dep.split("/")
        parts.append(f"{SEPARATOR}\nMSG: {pkg}/{name}\n{msg_text(dep).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


def type_hash(type_name: str) -> str:
    import json

    pkg, _, name = type_name.split("/")
    try:
        data = json.loads((_share_dir(pkg) / "msg" / f"{name}.json").read_text())
    except (OSError, ValueError):
        return ""
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == type_name:
            return entry.get("hash_string", "")
    return ""


def message_class(type_name: str):
    pkg, sub, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{sub}"), name)


def qos_yaml(infos) -> tuple[str, object]:
    """(offered_qos_profiles YAML as rosbag2 writes it, the QoS to subscribe with): reliable
    only if every publisher offers reliable, transient-local only if every one does."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    entries, reliable, transient = [], True, True
    for info in infos:
        q = info.qos_profile
        reliable &= q.reliability == ReliabilityPolicy.RELIABLE
        transient &= q.durability == DurabilityPolicy.TRANSIENT_LOCAL
        entries.append(
            f"- history: {int(q.history)}\n  depth: {int(q.depth)}\n  reliability: {int(q.reliability)}\n"
            f"  durability: {int(q.durability)}\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
            f"  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: {int(q.liveliness)}\n"
            f"  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
            f"  avoid_ros_namespace_conventions: false")
    qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE if reliable and infos else ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL if transient and infos else DurabilityPolicy.VOLATILE)
    return "\n".join(entries), qos


class BagRecorder:
    """Records ``topics`` (None: every topic seen, rediscovered every second) into ``bag_dir``."""

    def __init__(self, node, bag_dir: Path, topics: list[str] | None = None, chunk_size: int = 1 << 20):
        from mcap.writer import CompressionType, Writer

        self.node = node
        self.dir = Path(bag_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.path = self.dir / f"{self.dir.name}_0.mcap"
        self._fh = open(self.path, "wb")
        self.writer = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self.writer.start(profile="ros2", library="bruce record")
        self.wanted = None if topics is None else {t if t.startswith("/") else "/" + t for t in topics}
        self.channels: dict[str, dict] = {}
        self.counts: dict[str, int] = {}
        self.t_first = None
        self.t_last = None
        self.subs = []
        self.closed = False

    def discover(self) -> None:
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.channels or (self.wanted is not None and topic not in self.wanted):
                continue
            if self.wanted is None and topic in ("/rosout", "/parameter_events"):
                continue
            infos = self.node.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            type_name = types[0]
            try:
                cls = message_class(type_name)
                schema = schema_text(type_name)
            except (ImportError, AttributeError, OSError) as exc:
                self.node.get_logger().warning(f"cannot record {topic} ({type_name}): {exc}")
                self.channels[topic] = {"skip": True}
                continue
            offered, qos = qos_yaml(infos)
            sid = self.writer.register_schema(name=type_name, encoding="ros2msg", data=schema.encode())
            thash = type_hash(type_name)
            cid = self.writer.register_channel(topic=topic, message_encoding="cdr", schema_id=sid,
                                               metadata={"offered_qos_profiles": offered, "topic_type_hash": thash})
            self.channels[topic] = {"id": cid, "type": type_name, "offered": offered, "hash": thash}
            self.counts[topic] = 0
            self.subs.append(self.node.create_subscription(cls, topic, self._callback(topic, cid), qos, raw=True))

    def _callback(self, topic: str, cid: int):
        def cb(data: bytes) -> None:
            if self.closed:
                return
            now = time.time_ns()
            n = self.counts[topic]
            self.writer.add_message(channel_id=cid, log_time=now, publish_time=now, data=data, sequence=n)
            self.counts[topic] = n + 1
            if self.t_first is None:
                self.t_first = now
            self.t_last = now
        return cb

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for s in self.subs:
            self.node.destroy_subscription(s)
        self.writer.finish()
        self._fh.close()
        self._write_metadata()

    def _write_metadata(self) -> None:
        t0 = self.t_first or time.time_ns()
        dur = (self.t_last or t0) - t0
        lines = ["rosbag2_bagfile_information:", "  version: 9", "  storage_identifier: mcap",
                 f"  duration:\n    nanoseconds: {dur}", f"  starting_time:\n    nanoseconds_since_epoch: {t0}",
                 f"  message_count: {self.total}", "  topics_with_message_count:"]
        for topic, ch in self.channels.items():
            if ch.get("skip"):
                continue
            offered = ch["offered"].replace('"', '\\"').replace("\n", "\\n")
            lines += ["    - topic_metadata:", f"        name: {topic}", f"        type: {ch['type']}",
                      "        serialization_format: cdr", f'        offered_qos_profiles: "{offered}"',
                      f"        type_description_hash: {ch['hash']}", f"      message_count: {self.counts[topic]}"]
        lines += ['  compression_format: ""', '  compression_mode: ""', "  relative_file_paths:",
                  f"    - {self.path.name}", "  files:", f"    - path: {self.path.name}",
                  f"      starting_time:\n        nanoseconds_since_epoch: {t0}",
                  f"      duration:\n        nanoseconds: {dur}", f"      message_count: {self.total}",
                  "  custom_data: ~", "  ros_distro: jazzy"]
        (self.dir / "metadata.yaml").write_text("\n".join(lines) + "\n")


def record_main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bruce record", description="record topics into a rosbag2-style MCAP bag")
    ap.add_argument("-o", "--output", type=Path, required=True, help="bag directory (created)")
    ap.add_argument("topics", nargs="*", help="topics (default: every topic)")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    ap.add_argument("--use-sim-time", action="store_true", help="(accepted for launch symmetry; stamps are wall time)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    apply_ros_env_defaults()
    from bruce_description import ros_runtime

    stop = ros_runtime.init([])
    from rclpy.node import Node

    node = Node("bruce_record")
    rec = BagRecorder(node, args.output, args.topics or None)
    ex = ros_runtime.make_executor()
    ex.add_node(node)
    t0 = time.monotonic()
    next_discover = next_print = t0
    try:
        while not stop.is_set():
            now = time.monotonic()
            if now >= next_discover:
                rec.discover()
                next_discover = now + 1.0
            if now >= next_print and not args.quiet:
                next_print = now + 1.0
                print(f"\rbruce record: {rec.total} messages on {len(rec.counts)} topics, {now - t0:.0f} s",
                      end="", flush=True)
            if args.duration is not None and now - t0 >= args.duration:
                break
            ex.spin_once(timeout_sec=0.05)
    finally:
        rec.close()
        if not args.quiet:
            print(f"\nbruce record: {rec.total} messages -> {rec.path}", flush=True)
        ros_runtime.shutdown(ex, node)
    return 0


def read_bag(bag: Path, topics=None):
    """(topic, type name, log_time ns, CDR bytes) of every message, in log-time order."""
    from mcap.reader import make_reader

    bag = Path(bag)
    path = bag if bag.suffix == ".mcap" else sorted(bag.glob("*.mcap"))[0]
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
            yield channel.topic, schema.name, message.log_time, message.data


def bag_topics(bag: Path) -> dict:
    """{topic: type name} from the bag's summary."""
    from mcap.reader import make_reader

    bag = Path(bag)
    path = bag if bag.suffix == ".mcap" else sorted(bag.glob("*.mcap"))[0]
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    return {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}


def play_main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bruce play", description="replay a bag at its recorded timing")
    ap.add_argument("bag", type=Path)
    ap.add_argument("--topics", nargs="*", default=None)
    ap.add_argument("--rate", type=float, default=1.0)
    ap.add_argument("--delay", type=float, default=2.0, help="wait up to this long for a subscriber on every "
                    "topic (discovery) before the first message [s]")
    args = ap.parse_args(argv)
    apply_ros_env_defaults()
    from bruce_description import ros_runtime
    from bruce_description.ros_runtime import reliable_qos

    stop = ros_runtime.init([])
    from rclpy.node import Node

    node = Node("bruce_play")
    pubs = {}
    for topic, type_name in bag_topics(args.bag).items():
        if args.topics is None or topic in args.topics:
            pubs[topic] = node.create_publisher(message_class(type_name), topic, reliable_qos())
    t_wait = time.monotonic() + args.delay
    while time.monotonic() < t_wait and not all(p.get_subscription_count() > 0 for p in pubs.values()):
        stop.wait(0.02)
    stop.wait(0.2)  # matched: let the reliable handshake settle
    t_bag0 = t_wall0 = None
    n = 0
    try:
        for topic, _type_name, t_ns, data in read_bag(args.bag, args.topics):
            if stop.is_set():
                break
            if t_bag0 is None:
                t_bag0, t_wall0 = t_ns, time.monotonic()
            delay = t_wall0 + (t_ns - t_bag0) * 1e-9 / args.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            pubs[topic].publish(data)  # serialized CDR, published as is
            n += 1
    finally:
        for p in pubs.values():  # reliable: let the last messages be acknowledged before exiting
            ros_runtime.wait_acked(p, 2.0)
        print(f"bruce play: {n} messages on {len(pubs)} topics", flush=True)
        node.destroy_node()
        import rclpy

        rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    return record_main(argv)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
