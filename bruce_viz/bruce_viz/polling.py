"""Subscriptions that cost nothing per message: they live on a node that no executor spins.

A subscription of a spun node runs the executor (and a Python callback) for every message; at the control
rate that is 500 wake-ups a second per topic for a viewer that needs 50. Here the DDS reader keeps the
newest ``depth`` messages of its keep-last history and nothing runs when one arrives; the node's own
steady timer takes them when it wants them (``take`` the newest, ``take_all`` every one kept).
"""

from __future__ import annotations

from dataclasses import dataclass


def best_effort(depth: int = 1):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def latched(depth: int = 1):
    """Reliable, transient local: what /robot_description and /tf_static are published with."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass
class Polled:
    sub: object  # rclpy Subscription (of the unspun node)

    def take_all(self, limit: int = 10_000) -> list:
        """Every message kept since the last take, oldest first: (message or CDR bytes, info dict)."""
        out = []
        sub = self.sub
        with sub.handle:
            for _ in range(limit):
                got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    break
                out.append(got)
        return out

    def take(self):
        """The newest message kept (older ones are dropped), or None."""
        got = self.take_all()
        return got[-1][0] if got else None


class Poller:
    """Owns the unspun node (same context, namespace and remappings as the process's other nodes)."""

    def __init__(self, name: str):
        from rclpy.node import Node

        self.node = Node(name, start_parameter_services=False, enable_rosout=False)

    def subscribe(self, msg_type, topic: str, qos, raw: bool = False) -> Polled:
        sub = self.node.create_subscription(msg_type, topic, _never_called, qos, raw=raw)
        return Polled(sub)

    def unsubscribe(self, polled: Polled) -> None:
        self.node.destroy_subscription(polled.sub)

    def destroy(self) -> None:
        self.node.destroy_node()


def _never_called(_msg) -> None:  # pragma: no cover - the node is never spun
    raise AssertionError("a polled subscription's callback ran: its node was added to an executor")
