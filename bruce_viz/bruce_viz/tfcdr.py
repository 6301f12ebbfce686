"""A tf2_msgs/TFMessage kept as CDR bytes and updated in place: no Python message per publish.

Filling 11 TransformStamped through rclpy's checked setters and converting the message at publish costs
about 0.3 ms; here the frame names never change, so the serialized message has the same layout every
time. It is serialized once by rclpy with sentinel values, the byte offsets of each transform's stamp and
of its 7 numbers (translation, rotation: contiguous in CDR) are found from the sentinels, and each update
writes only those bytes. ``data()`` is what ``Publisher.publish`` sends as a serialized message.
"""

from __future__ import annotations

import math
import struct

_STAMP = struct.Struct("<iI")
_POSE = struct.Struct("<7d")


class TfCdr:
    def __init__(self, pairs: list[tuple[str, str]]):
        from geometry_msgs.msg import TransformStamped
        from rclpy.serialization import serialize_message

        from tf2_msgs.msg import TFMessage

        msg = TFMessage()
        sentinels = []
        for k, (parent, child) in enumerate(pairs):
            t = TransformStamped()
            t.header.frame_id, t.child_frame_id = parent, child
            t.header.stamp.sec, t.header.stamp.nanosec = 1_234_567 + k, 987_654_321 - k
            values = [4321.0625 + 16.0 * k + 0.125 * i for i in range(7)]
            tr, r = t.transform.translation, t.transform.rotation
            tr.x, tr.y, tr.z, r.x, r.y, r.z, r.w = values
            sentinels.append((t.header.stamp.sec, t.header.stamp.nanosec, values))
            msg.transforms.append(t)
        buf = bytearray(serialize_message(msg))
        if buf[:2] != b"\x00\x01":
            raise ValueError(f"unexpected CDR encapsulation {bytes(buf[:4])!r} (little-endian CDR expected)")
        self.offsets = []
        for sec, nsec, values in sentinels:
            stamp, pose = _STAMP.pack(sec, nsec), _POSE.pack(*values)
            if buf.count(stamp) != 1 or buf.count(pose) != 1:
                raise ValueError("TFMessage layout: a sentinel is not unique")
            self.offsets.append((buf.find(stamp), buf.find(pose)))
        self.buf = buf
        self.pairs = list(pairs)
        for k in range(len(pairs)):  # start from identities at time 0
            self.set(k, 0, 0, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))

    def set(self, k: int, sec: int, nanosec: int, pose) -> bool:
        """Transform ``k``: stamp and (x, y, z, qx, qy, qz, qw). Refuses (False) anything not finite."""
        if not all(math.isfinite(v) for v in pose):
            return False
        o_stamp, o_pose = self.offsets[k]
        _STAMP.pack_into(self.buf, o_stamp, sec, nanosec)
        _POSE.pack_into(self.buf, o_pose, *pose)
        return True

    def data(self) -> bytes:
        return bytes(self.buf)
