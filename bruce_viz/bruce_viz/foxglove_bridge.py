"""bruce-foxglove: the graph's topics live in Foxglove, on foxglove-sdk's WebSocket server.

Every topic is advertised as a channel with its ROS 2 schema (``ros2msg``: the .msg text and its
dependencies, as in a rosbag2 MCAP) and message encoding ``cdr``; the bytes a raw rclpy subscription
receives are forwarded as they are (no decoding, no re-encoding). The graph's topics (config.GRAPH_TOPICS)
are advertised from the start, any other topic whose type is installed once discovery sees it.

Cost: a ROS subscription exists only while a Foxglove client subscribes to its channel (the latched
/robot_description and /tf_static always, to re-send them to every new subscriber). The subscriptions are
polled (bruce_viz.polling): a steady timer at poll_rate_hz takes what arrived, so a 500 Hz topic costs
no wake-up per message; the control-rate streams (newest_only_topics) are forwarded decimated to the
newest message per poll. On simulated time (``--sim-time``, or the use_sim_time parameter) the server
announces the robot's time, the newest /clock (polled too), to the clients (the Time capability) and
messages carry it as their log time; otherwise their log time is the system clock's.

Bound to 127.0.0.1 unless told otherwise: --host/--port (or the parameters host/port).
"""

from __future__ import annotations

import argparse
import struct
import sys
import time
from collections import deque
from dataclasses import dataclass, field

from bruce_common import ros_runtime
from bruce_common.params import declare_and_load

from .config import BRIDGE_NODE, BRIDGE_PARAMS, GRAPH_TOPICS, LATCHED_TOPICS
from .polling import Poller, best_effort, latched

DISCOVER_PERIOD_S = 1.0
IGNORED_TOPICS = ("/rosout", "/parameter_events")
LATCHED_KEPT = 10  # messages of a latched topic re-sent to a new subscriber (one per publisher, typically)
QUEUE_DEPTH = 200  # messages a subscription keeps between two polls (all but the newest-only topics)
_TIME = struct.Struct("<iI")  # builtin_interfaces/Time after the 4-byte CDR encapsulation header


@dataclass
class Topic:
    name: str
    type: str
    channel: object  # foxglove.Channel
    latched: bool = False
    newest_only: bool = False
    cls: object = None  # the message class (a raw subscription needs it)
    sub: object = None  # polling.Polled while subscribed
    clients: set = field(default_factory=set)
    kept: deque = field(default_factory=lambda: deque(maxlen=LATCHED_KEPT))  # latched: the last messages
    resend: bool = False
    forwarded: int = 0


def schema_for(type_name: str):
    """(message class, ros2msg schema text) of ``pkg/msg/Type``; raises if the type is not installed."""
    from bruce_common.msgtypes import message_class, schema_text

    return message_class(type_name), schema_text(type_name)


class _Listener:
    """foxglove-sdk calls these on its own thread: they only queue the event for the node's timer."""

    def __init__(self, events: deque):
        self.events = events

    def on_subscribe(self, client, channel) -> None:
        self.events.append(("subscribe", client.id, channel.id))

    def on_unsubscribe(self, client, channel) -> None:
        self.events.append(("unsubscribe", client.id, channel.id))


class FoxgloveBridge:
    def __init__(self, host: str | None = None, port: int | None = None, sim_time: bool = False):
        import foxglove
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock

        self.node = n = Node(BRIDGE_NODE)
        self.log = n.get_logger()
        p = declare_and_load(n, BRIDGE_PARAMS)
        self.p = p = p.replace(**{k: v for k, v in (("host", host), ("port", port)) if v is not None})
        self.sim_time = sim_time or bool(n.get_parameter("use_sim_time").value)
        self.newest_only = {n.resolve_topic_name(t) for t in p.newest_only_topics}
        self.latched_names = {n.resolve_topic_name(t) for t in LATCHED_TOPICS}
        self.poller = Poller(BRIDGE_NODE + "_inputs")
        self.clock = self.poller.subscribe(Clock, "/clock", best_effort(1), raw=True) if self.sim_time else None
        self.robot_time_ns = 0
        self.events: deque = deque()
        self.topics: dict[str, Topic] = {}
        self.by_channel: dict[int, Topic] = {}
        self.skipped: set[str] = set()
        self.context = foxglove.Context()
        caps = [foxglove.Capability.Time] if self.sim_time else []
        self.server = foxglove.start_server(name="bruce", host=p.host, port=p.port, capabilities=caps,
                                            server_listener=_Listener(self.events), context=self.context)
        self.port = self.server.port
        for name, type_name in GRAPH_TOPICS.items():
            self.advertise(n.resolve_topic_name(name), type_name)
        steady = ros_runtime.steady_clock()
        n.create_timer(1.0 / p.poll_rate_hz, self.poll, clock=steady)
        if p.discover:
            n.create_timer(DISCOVER_PERIOD_S, self.discover, clock=steady)
        self.log.info(f"{BRIDGE_NODE}: ws://{p.host}:{self.port} ({len(self.topics)} topics advertised"
                      f"{', robot time' if self.sim_time else ''})")

    # channels ---------------------------------------------------------------
    def advertise(self, topic: str, type_name: str) -> Topic | None:
        import foxglove

        old = self.topics.get(topic)
        if old is not None:
            if old.type == type_name:
                return old
            self.log.warning(f"{topic} is {type_name}, not {old.type}: advertised again")
            self._close(old)
        try:
            cls, schema = schema_for(type_name)
        except (ImportError, AttributeError, OSError, ValueError, LookupError) as exc:
            if topic not in self.skipped:
                self.log.warning(f"{topic}: type {type_name} not installed, not advertised ({exc})")
                self.skipped.add(topic)
            return None
        channel = foxglove.Channel(topic, message_encoding="cdr", context=self.context,
                                   schema=foxglove.Schema(name=type_name, encoding="ros2msg", data=schema.encode()))
        t = Topic(topic, type_name, channel, latched=topic in self.latched_names, newest_only=topic in self.newest_only,
                  cls=cls)
        self.topics[topic] = t
        self.by_channel[channel.id()] = t
        if t.latched:
            self._subscribe(t)
        return t

    def _close(self, t: Topic) -> None:
        self._unsubscribe(t)
        t.channel.close()
        self.by_channel.pop(t.channel.id(), None)
        self.topics.pop(t.name, None)

    def discover(self) -> None:
        for topic, types in self.node.get_topic_names_and_types():
            if topic in IGNORED_TOPICS or not types:
                continue
            t = self.topics.get(topic)
            if t is None or t.type != types[0]:
                self.advertise(topic, types[0])

    # ROS side ---------------------------------------------------------------
    def _subscribe(self, t: Topic) -> None:
        if t.sub is not None:
            return
        if t.latched:
            qos = latched(LATCHED_KEPT)
        elif t.newest_only:
            qos = best_effort(1)
        else:
            qos = best_effort(QUEUE_DEPTH)
        t.sub = self.poller.subscribe(t.cls, t.name, qos, raw=True)

    def _unsubscribe(self, t: Topic) -> None:
        if t.sub is not None and not t.latched:
            self.poller.unsubscribe(t.sub)
            t.sub = None

    def _handle_events(self) -> None:
        while self.events:
            kind, client, channel_id = self.events.popleft()
            t = self.by_channel.get(channel_id)
            if t is None:
                continue
            if kind == "subscribe":
                t.clients.add(client)
                t.resend = t.latched
                self._subscribe(t)
            else:
                t.clients.discard(client)
                if not t.clients:
                    self._unsubscribe(t)

    def now_ns(self) -> int:
        """The robot's time (the newest /clock) on simulated time, else the system clock's."""
        if self.clock is None:
            return time.time_ns()
        data = self.clock.take()
        if data is not None and len(data) >= 12 and data[1] == 1:  # little-endian CDR
            sec, nsec = _TIME.unpack_from(data, 4)
            self.robot_time_ns = max(self.robot_time_ns, sec * 1_000_000_000 + nsec)
        return self.robot_time_ns

    def poll(self) -> None:
        self._handle_events()
        now = self.now_ns()
        if self.sim_time and now > 0:
            self.server.broadcast_time(now)
        for t in self.topics.values():
            if t.sub is None:
                continue
            got = t.sub.take_all()
            if t.newest_only and len(got) > 1:
                got = got[-1:]
            if t.latched:
                t.kept.extend(data for data, _info in got)
                if t.resend:
                    t.resend = False
                    got = [(data, None) for data in t.kept]
            if not t.clients:
                continue
            for data, _info in got:
                t.channel.log(data, log_time=now)
            t.forwarded += len(got)

    def on_shutdown(self) -> None:
        self.server.stop()
        self.poller.destroy()


def main(argv=None) -> int:
    argv = list(sys.argv if argv is None else argv)
    ap = argparse.ArgumentParser(prog="bruce-foxglove", description="the graph's topics on a Foxglove WebSocket")
    ap.add_argument("--host", default=None, help="bind address (default: the host parameter, 127.0.0.1)")
    ap.add_argument("--port", type=int, default=None, help="port (default: the port parameter, 8765; 0 = any)")
    ap.add_argument("--sim-time", action="store_true", help="the robot's time from /clock (the sim profile)")
    ours, _rest = ap.parse_known_args(_before_ros_args(argv[1:]))
    if ours.port is not None and not 0 <= ours.port <= 65535:
        ap.error(f"--port {ours.port}: not a port")
    return ros_runtime.node_main(lambda: FoxgloveBridge(ours.host, ours.port, ours.sim_time), BRIDGE_NODE, argv)


def _before_ros_args(args: list[str]) -> list[str]:
    return args[:args.index("--ros-args")] if "--ros-args" in args else args


if __name__ == "__main__":
    raise SystemExit(main())
