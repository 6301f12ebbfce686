"""MCAP bags shaped like rosbag2's (there is no rosbag2 here): `bruce record` and `bruce play`.

A bag is a directory ``BAG/`` with ``BAG_0.mcap`` (profile ``ros2``, ``ros2msg`` schemas
with their RIHS01 type hashes, CDR messages, the publishers' QoS in the channel metadata
``offered_qos_profiles``, zstd chunks) and ``metadata.yaml`` beside it, as rosbag2 writes
them, so `ros2 bag info/play` and independent readers (the `rosbags` package, Foxglove)
open it. Messages are recorded from raw (serialized) subscriptions: nothing is decoded.

A killed recorder loses at most the last chunk period (0.25 s) of messages, plus whatever it had
not received yet: metadata.yaml is written at the start and with every chunk, chunks are closed
at least every 0.25 s (leaving a machine stall of 0.75 s before the 1 s promise breaks), and
between chunks the file ends in a footer (a complete MCAP without summary). A kill while a
chunk is being written leaves a partial record at the end: ``bruce bag reindex BAG``
(``bag_main``, like ``ros2 bag reindex``) rebuilds the file's summary and index and
metadata.yaml from the complete chunks. See BagWriter.
"""

from __future__ import annotations

import argparse
import io
import os
import re
import signal
import struct
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Schema

from bruce_common.msgtypes import message_class, schema_text, type_hash
from bruce_common.rosenv import apply_ros_env_defaults

CHUNK_PERIOD_S = 0.25  # a chunk is closed and on disk at least this often: the most a SIGKILL loses
CHUNK_SIZE = 1 << 20  # ... or once it holds this many bytes
MESSAGE_RECORD_OVERHEAD = 31  # bytes of an MCAP Message record besides its data
DISCOVER_PERIOD_S = 1.0  # topics rediscovered this often
PROGRESS_PERIOD_S = 1.0
METADATA = "metadata.yaml"
REINDEX_SUFFIX = ".reindex"  # the new file, until it replaces the old one
MCAP_MAGIC = b"\x89MCAP0\r\n"
RECORD_PREFIX = struct.Struct("<BQ")  # opcode, length of every MCAP record
EXIT_EXISTS = 1  # bruce record -o EXISTING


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


@dataclass
class TopicInfo:
    name: str
    type: str
    offered: str  # offered_qos_profiles, as in the channel metadata
    hash: str  # RIHS01 type hash, "" if unknown
    serialization: str = "cdr"


def _yaml_quoted(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def write_metadata(bag_dir: Path, files: list[tuple[str, int, int, int]], topics: list[tuple[TopicInfo, int]]) -> None:
    """metadata.yaml as rosbag2 (version 9) writes it; ``files``: (name, first ns, last ns, messages),
    ``topics``: (topic, messages). Written to a temporary file and renamed over the old one, so a
    kill at any moment leaves either the old or the new file, never a torn one."""
    total = sum(n for *_x, n in files)
    firsts = [t0 for _f, t0, _t1, n in files if n]
    lasts = [t1 for _f, _t0, t1, n in files if n]
    t0 = min(firsts) if firsts else time.time_ns()
    dur = max(lasts) - t0 if lasts else 0
    lines = ["rosbag2_bagfile_information:", "  version: 9", "  storage_identifier: mcap",
             f"  duration:\n    nanoseconds: {dur}", f"  starting_time:\n    nanoseconds_since_epoch: {t0}",
             f"  message_count: {total}", "  topics_with_message_count:" + ("" if topics else " []")]
    for info, n in topics:
        lines += ["    - topic_metadata:", f"        name: {info.name}", f"        type: {info.type}",
                  f"        serialization_format: {info.serialization}",
                  f"        offered_qos_profiles: {_yaml_quoted(info.offered)}",
                  f"        type_description_hash: {info.hash}", f"      message_count: {n}"]
    lines += ['  compression_format: ""', '  compression_mode: ""', "  relative_file_paths:"]
    lines += [f"    - {name}" for name, *_x in files]
    lines += ["  files:"]
    for name, f0, f1, n in files:
        f0 = f0 if n else t0
        lines += [f"    - path: {name}", f"      starting_time:\n        nanoseconds_since_epoch: {f0}",
                  f"      duration:\n        nanoseconds: {f1 - f0 if n else 0}", f"      message_count: {n}"]
    lines += ["  custom_data: ~", "  ros_distro: jazzy"]
    tmp = Path(bag_dir) / (METADATA + ".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, Path(bag_dir) / METADATA)


def _tail() -> bytes:
    """Data End, a Footer without summary, the closing magic: what makes the file a complete MCAP
    between two chunks (written after each chunk, truncated away before the next one)."""
    b = RecordBuilder()
    DataEnd(data_section_crc=0).write(b)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
    return b.end() + MCAP_MAGIC


class BagWriter:
    """The file side of a bag, crash-safe (no ROS): ``BAG/BAG_0.mcap`` and ``BAG/metadata.yaml``.

    * ``BAG`` must not exist (FileExistsError): a bag is never overwritten.
    * metadata.yaml is written at the start and rewritten (atomically) with every chunk.
    * Messages are collected in a chunk that is closed, zstd-compressed, written and flushed to the
      kernel at least every ``chunk_period_s`` (or when it holds ``chunk_size`` bytes); then comes a
      tail (Data End + Footer + magic), so between chunks the file is a complete MCAP without
      summary that any reader opens as it is. The tail is truncated away before the next chunk.
    * ``close()`` writes the full summary (schemas, channels, statistics, chunk indexes).

    A SIGKILL at any moment loses at most the open chunk (``chunk_period_s`` of messages); if it
    hits while a chunk is being written, the file ends in a partial record and ``reindex`` (``bruce
    bag reindex BAG``) recovers every complete chunk. Not fsynced: a power cut may lose more.
    """

    def __init__(self, bag_dir: Path, chunk_size: int = CHUNK_SIZE, chunk_period_s: float = CHUNK_PERIOD_S,
                 library: str = "bruce record"):
        from mcap.writer import CompressionType, Writer

        self.dir = Path(bag_dir)
        self.dir.mkdir(parents=True, exist_ok=False)
        self.path = self.dir / f"{self.dir.name}_0.mcap"
        self.chunk_size, self.chunk_period_s = chunk_size, chunk_period_s
        self._fh = open(self.path, "xb")
        # chunks are closed here (flush), never by the writer on its own: chunk_size without bound
        self.writer = Writer(self._fh, chunk_size=sys.maxsize, compression=CompressionType.ZSTD)
        self.writer.start(profile="ros2", library=library)
        self.topics: dict[int, TopicInfo] = {}  # channel id -> topic
        self.counts: dict[int, int] = {}
        self.t_first = self.t_last = None
        self._disk = ({}, None, None, [])  # counts, first, last, channels: what is in the file
        self._pending_bytes = self._pending_msgs = 0
        self._chunk_opened = 0.0  # monotonic time of the open chunk's first message
        self.chunks = 0
        self.closed = False
        self._tail_at = self._fh.tell()
        self._write_tail()
        self._write_metadata()

    def add_topic(self, info: TopicInfo, schema: str) -> int:
        sid = self.writer.register_schema(name=info.type, encoding="ros2msg", data=schema.encode())
        cid = self.writer.register_channel(topic=info.name, message_encoding=info.serialization, schema_id=sid,
                                           metadata={"offered_qos_profiles": info.offered,
                                                     "topic_type_hash": info.hash})
        self.topics[cid] = info
        self.counts[cid] = 0
        return cid

    def write(self, cid: int, t_ns: int, data: bytes) -> None:
        n = self.counts[cid]
        self.writer.add_message(channel_id=cid, log_time=t_ns, publish_time=t_ns, data=data, sequence=n)
        self.counts[cid] = n + 1
        if self.t_first is None:
            self.t_first = t_ns
        self.t_last = t_ns
        if not self._pending_msgs:
            self._chunk_opened = time.monotonic()
        self._pending_msgs += 1
        self._pending_bytes += len(data) + MESSAGE_RECORD_OVERHEAD
        if self._pending_bytes >= self.chunk_size:
            self.flush()

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def maybe_flush(self, now: float | None = None) -> None:
        """Close the open chunk once its first message is ``chunk_period_s`` old (call it often)."""
        now = time.monotonic() if now is None else now
        if self._pending_msgs and now - self._chunk_opened >= self.chunk_period_s:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk: old tail truncated, chunk and its message indexes written,
        metadata.yaml, new tail, each flushed to the kernel (a killed process loses none of it).
        metadata.yaml comes before the tail: a file that ends in a tail (one readers open as it
        is) always has a metadata.yaml naming every topic it holds."""
        if not self._pending_msgs or self.closed:
            return
        self._fh.truncate(self._tail_at)
        self.writer.flush()
        self._tail_at = self._fh.tell()
        self.chunks += 1
        self._pending_bytes = self._pending_msgs = 0
        # every channel registered so far went out in this chunk (the writer puts them in the chunk)
        self._disk = (dict(self.counts), self.t_first, self.t_last, list(self.topics))
        self._write_metadata()
        self._write_tail()

    def _write_tail(self) -> None:
        self._fh.write(_tail())
        self._fh.flush()
        self._fh.seek(self._tail_at)

    def _write_metadata(self) -> None:
        counts, t0, t1, cids = self._disk
        n = sum(counts.values())
        write_metadata(self.dir, [(self.path.name, t0 or 0, t1 or 0, n)],
                       [(self.topics[c], counts.get(c, 0)) for c in cids])

    def close(self) -> None:
        """metadata.yaml with every message, then the last chunk, the summary and the footer (as
        in flush, the file ends complete only once metadata.yaml names all it holds)."""
        if self.closed:
            return
        self.closed = True
        self._fh.truncate(self._tail_at)
        self._disk = (dict(self.counts), self.t_first, self.t_last, list(self.topics))
        self._write_metadata()
        self.writer.finish()
        self._fh.flush()
        self._fh.close()


class BagRecorder:
    """Records ``topics`` (None: every topic seen, rediscovered every second) into ``bag_dir``
    through a crash-safe BagWriter."""

    def __init__(self, node, bag_dir: Path, topics: list[str] | None = None, chunk_size: int = CHUNK_SIZE,
                 chunk_period_s: float = CHUNK_PERIOD_S):
        self.node = node
        self.bag = BagWriter(bag_dir, chunk_size=chunk_size, chunk_period_s=chunk_period_s)
        self.dir, self.path = self.bag.dir, self.bag.path
        self.wanted = None if topics is None else {t if t.startswith("/") else "/" + t for t in topics}
        self.channels: dict[str, dict] = {}
        self.counts: dict[str, int] = {}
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
            cid = self.bag.add_topic(TopicInfo(topic, type_name, offered, type_hash(type_name)), schema)
            self.channels[topic] = {"id": cid, "type": type_name}
            self.counts[topic] = 0
            self.subs.append(self.node.create_subscription(cls, topic, self._callback(topic, cid), qos, raw=True))

    def _callback(self, topic: str, cid: int):
        def cb(data: bytes) -> None:
            if self.closed:
                return
            self.bag.write(cid, time.time_ns(), data)
            self.counts[topic] += 1
        return cb

    def maybe_flush(self) -> None:
        self.bag.maybe_flush()

    @property
    def total(self) -> int:
        return self.bag.total

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for s in self.subs:
            self.node.destroy_subscription(s)
        self.bag.close()


def record_main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bruce record", description="record topics into a rosbag2-style MCAP bag")
    ap.add_argument("-o", "--output", type=Path, required=True, help="bag directory (created; must not exist)")
    ap.add_argument("topics", nargs="*", help="topics (default: every topic)")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    ap.add_argument("--use-sim-time", action="store_true", help="(accepted for launch symmetry; stamps are wall time)")
    ap.add_argument("--chunk-period", type=float, default=CHUNK_PERIOD_S,
                    help="close a chunk at least this often [s]: the most a killed recorder loses")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    if args.chunk_period <= 0:
        ap.error("--chunk-period must be positive")
    refusal = f"bruce record: {args.output} already exists: a bag is never overwritten (choose another -o)"
    if args.output.exists():  # checked again, atomically, when the directory is created
        print(refusal, file=sys.stderr)
        return EXIT_EXISTS
    apply_ros_env_defaults()
    from bruce_common import ros_runtime

    stop = ros_runtime.init([])
    signal.signal(signal.SIGHUP, lambda _s, _f: stop.set())  # the terminal closed: finish the bag too
    from rclpy.node import Node

    node = Node("bruce_record")
    try:
        rec = BagRecorder(node, args.output, args.topics or None, chunk_period_s=args.chunk_period)
    except FileExistsError:
        print(refusal, file=sys.stderr)
        node.destroy_node()
        import rclpy

        rclpy.try_shutdown()
        return EXIT_EXISTS
    ex = ros_runtime.make_executor()
    ex.add_node(node)
    t0 = time.monotonic()
    next_discover = next_print = t0
    try:
        while not stop.is_set():
            now = time.monotonic()
            if now >= next_discover:
                rec.discover()
                next_discover = now + DISCOVER_PERIOD_S
            if now >= next_print and not args.quiet:
                next_print = now + PROGRESS_PERIOD_S
                print(f"\rbruce record: {rec.total} messages on {len(rec.counts)} topics, {now - t0:.0f} s",
                      end="", flush=True)
            if args.duration is not None and now - t0 >= args.duration:
                break
            ex.spin_once(timeout_sec=ros_runtime.SPIN_PERIOD_S)
            rec.maybe_flush()
    finally:
        rec.close()
        if not args.quiet:
            print(f"\nbruce record: {rec.total} messages -> {rec.path}", flush=True)
        ros_runtime.shutdown(ex, node)
    return 0


class BagError(Exception):
    """A bag that cannot be reindexed (not a bag, not an MCAP file)."""


@dataclass
class Recovery:
    """What ``reindex_mcap`` found in one file."""
    path: Path
    messages: int = 0
    chunks: int = 0
    bad_chunks: int = 0  # complete but corrupt (CRC, compression): skipped
    orphans: int = 0  # messages whose channel record was lost
    kept_bytes: int = 0  # the readable prefix of the old file
    dropped_bytes: int = 0  # the incomplete record at the end (a kill while writing)
    end: str = ""  # where the scan stopped
    t_first: int | None = None
    t_last: int | None = None
    topics: dict[int, TopicInfo] = field(default_factory=dict)  # new channel id -> topic
    counts: dict[int, int] = field(default_factory=dict)


def _mcap_records(fh, size: int, rec: Recovery):
    """(opcode, body) of each complete top-level record after the header, up to the Data End or
    Footer (the summary is rebuilt, not read) or the first incomplete or invalid record."""
    while True:
        pos = fh.tell()
        prefix = fh.read(RECORD_PREFIX.size)
        if not prefix:
            rec.end = f"end of file at byte {pos} (no Data End)"
            return
        if len(prefix) < RECORD_PREFIX.size:
            rec.end = f"incomplete record at byte {pos}"
            return
        op, length = RECORD_PREFIX.unpack(prefix)
        if op == 0 or pos + RECORD_PREFIX.size + length > size:
            rec.end = f"{'invalid' if op == 0 else 'incomplete'} record at byte {pos}"
            return
        if op in (Opcode.DATA_END, Opcode.FOOTER):
            rec.end = "complete (Data End)"
            return
        body = fh.read(length)
        yield op, body
        rec.kept_bytes = fh.tell()


def _read_header(src, size: int, path: Path) -> tuple[str, str] | None:
    """(profile, library) of the MCAP Header record; None if the file ends before it is complete
    (an empty file, a partial magic or header); BagError if the file is something else."""
    magic = src.read(len(MCAP_MAGIC))
    if magic != MCAP_MAGIC[:len(magic)]:
        raise BagError(f"{path}: not an MCAP file (bad magic)")
    prefix = src.read(RECORD_PREFIX.size)
    if len(magic) < len(MCAP_MAGIC) or len(prefix) < RECORD_PREFIX.size:
        return None
    op, length = RECORD_PREFIX.unpack(prefix)
    if op != Opcode.HEADER:
        raise BagError(f"{path}: no MCAP header after the magic")
    if src.tell() + length > size:
        return None
    stream = ReadDataStream(io.BytesIO(src.read(length)))
    return stream.read_prefixed_string(), stream.read_prefixed_string()


def reindex_mcap(path: Path) -> Recovery:
    """Rewrite one MCAP file from whatever complete records it holds (schemas, channels,
    messages, chunks that decompress and pass their CRC), with a full summary and index; the
    new file replaces the old one only once it is complete (atomic rename)."""
    from mcap.stream_reader import breakup_chunk
    from mcap.writer import CompressionType, Writer

    path = Path(path)
    rec = Recovery(path)
    size = path.stat().st_size
    tmp = path.with_name(path.name + REINDEX_SUFFIX)
    with open(path, "rb") as src, open(tmp, "wb") as out:
        header = _read_header(src, size, path)
        if header is None:  # killed before its header was out: nothing to recover, an empty bag
            profile, library, rec.end = "ros2", "bruce bag reindex", "no complete header"
        else:
            profile, library = header
            rec.kept_bytes = src.tell()
        schemas: dict[int, tuple[int, str]] = {}  # old id -> (new id, type name)
        channels: dict[int, int] = {}  # old id -> new id
        try:
            w = Writer(out, chunk_size=sys.maxsize, compression=CompressionType.ZSTD)
            w.start(profile=profile, library=library)

            def take(r) -> None:
                if isinstance(r, Schema) and r.id not in schemas:
                    schemas[r.id] = (w.register_schema(name=r.name, encoding=r.encoding, data=r.data), r.name)
                elif isinstance(r, Channel) and r.id not in channels:
                    sid, type_name = schemas.get(r.schema_id, (0, ""))
                    cid = w.register_channel(topic=r.topic, message_encoding=r.message_encoding, schema_id=sid,
                                             metadata=r.metadata)
                    channels[r.id] = cid
                    rec.topics[cid] = TopicInfo(r.topic, type_name, r.metadata.get("offered_qos_profiles", ""),
                                                r.metadata.get("topic_type_hash", ""), r.message_encoding)
                    rec.counts[cid] = 0
                elif isinstance(r, Message):
                    cid = channels.get(r.channel_id)
                    if cid is None:
                        rec.orphans += 1
                        return
                    w.add_message(channel_id=cid, log_time=r.log_time, publish_time=r.publish_time, data=r.data,
                                  sequence=r.sequence)
                    rec.counts[cid] += 1
                    rec.messages += 1
                    rec.t_first = r.log_time if rec.t_first is None else min(rec.t_first, r.log_time)
                    rec.t_last = r.log_time if rec.t_last is None else max(rec.t_last, r.log_time)

            for op, body in (_mcap_records(src, size, rec) if header is not None else ()):
                stream = ReadDataStream(io.BytesIO(body))
                try:
                    if op == Opcode.CHUNK:
                        records = breakup_chunk(Chunk.read(stream), validate_crc=True)
                    elif op == Opcode.SCHEMA:
                        records = [Schema.read(stream)]
                    elif op == Opcode.CHANNEL:
                        records = [Channel.read(stream)]
                    elif op == Opcode.MESSAGE:
                        records = [Message.read(stream, len(body))]
                    else:
                        continue  # indexes, statistics, attachments, metadata: rebuilt or not kept
                except Exception:  # noqa: BLE001 - any corrupt record is skipped, whatever the decoder raises
                    rec.bad_chunks += op == Opcode.CHUNK
                    continue
                for r in records:
                    take(r)
                if op == Opcode.CHUNK:
                    w.flush()  # the old chunk boundaries
                    rec.chunks += 1
            w.finish()
        except BaseException:
            out.close()
            tmp.unlink(missing_ok=True)
            raise
    rec.dropped_bytes = size - rec.kept_bytes if not rec.end.startswith("complete") else 0
    os.replace(tmp, path)
    return rec


def _storage_files(bag_dir: Path) -> list[Path]:
    def order(p: Path):
        m = re.search(r"_(\d+)\.mcap$", p.name)
        return (int(m.group(1)) if m else -1, p.name)

    return sorted(bag_dir.glob("*.mcap"), key=order)


def reindex(bag_dir: Path) -> list[Recovery]:
    """``ros2 bag reindex`` for these bags: every MCAP file of ``bag_dir`` rebuilt from its complete
    records, then metadata.yaml from what was recovered."""
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise BagError(f"{bag_dir}: not a bag directory")
    files = _storage_files(bag_dir)
    if not files:
        raise BagError(f"{bag_dir}: no .mcap file")
    recs = [reindex_mcap(p) for p in files]
    topics: dict[tuple[str, str], list] = {}
    for r in recs:
        for cid, info in r.topics.items():
            topics.setdefault((info.name, info.type), [info, 0])[1] += r.counts[cid]
    write_metadata(bag_dir, [(r.path.name, r.t_first or 0, r.t_last or 0, r.messages) for r in recs],
                   [(info, n) for info, n in topics.values()])
    return recs


def bag_main(argv=None) -> int:
    """``bruce bag reindex BAG``: rebuild the MCAP index/summary and metadata.yaml of a bag (after a
    crash: a killed recorder, a full disk), like ``ros2 bag reindex``."""
    ap = argparse.ArgumentParser(prog="bruce bag", description="bag tools")
    sub = ap.add_subparsers(dest="command", required=True)
    ri = sub.add_parser("reindex", help="rebuild the index, summary and metadata.yaml from the complete chunks")
    ri.add_argument("bag", type=Path, help="bag directory")
    args = ap.parse_args(argv)
    try:
        recs = reindex(args.bag)
    except (BagError, OSError) as exc:
        print(f"bruce bag {args.command}: {exc}", file=sys.stderr)
        return 1
    for r in recs:
        span = (r.t_last - r.t_first) * 1e-9 if r.messages else 0.0
        lost = f"; dropped an incomplete record of {r.dropped_bytes} bytes at the end" if r.dropped_bytes else ""
        bad = f"; skipped {r.bad_chunks} corrupt chunks" if r.bad_chunks else ""
        orphans = f"; {r.orphans} messages without their channel" if r.orphans else ""
        print(f"bruce bag reindex: {r.path.name}: {r.messages} messages on {len(r.topics)} topic(s) "
              f"({span:.2f} s) in {r.chunks} chunks{lost}{bad}{orphans}", flush=True)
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
        reader = make_reader(fh)
        summary = reader.get_summary()
        if summary is None:  # a recording still running or killed between chunks: no summary yet
            return {ch.topic: schema.name for schema, ch, _m in reader.iter_messages()}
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
    from bruce_common import ros_runtime
    from bruce_common.ros_runtime import reliable_qos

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
