"""The raw CDR readers of the hot topics against rclpy's own serialization."""

import math

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from bruce_common import cdr
from bruce_description import model as desc


def _stamp(m, sec, nsec, frame):
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = sec, nsec, frame


@pytest.mark.parametrize("frame", ["", "a", "base_link_with_a_long_name"])  # every alignment of what follows
def test_joint_state_and_joint_command_read_as_rclpy_wrote_them(frame):
    from sensor_msgs.msg import JointState

    from bruce_msgs.msg import JointCommand

    rng = np.random.default_rng(len(frame))
    p, v, e = (rng.normal(size=10) for _ in range(3))
    js = JointState(name=list(desc.JOINT_NAMES), position=p.tolist(), velocity=v.tolist(), effort=e.tolist())
    _stamp(js, 12, 345678, frame)
    sec, nsec, mode, names, (rp, rv, re) = cdr.NamedArrays(3, with_u8=False).read(serialize_message(js))
    assert (sec, nsec, mode, names) == (12, 345678, None, list(desc.JOINT_NAMES))
    np.testing.assert_array_equal(np.c_[rp, rv, re], np.c_[p, v, e])
    arrays = [rng.normal(size=10) for _ in range(5)]
    arrays[2][3] = math.nan
    jc = JointCommand(mode=1, name=list(reversed(desc.JOINT_NAMES)), position=arrays[0].tolist(),
                      velocity=arrays[1].tolist(), effort=arrays[2].tolist(), kp=arrays[3].tolist(),
                      kd=arrays[4].tolist())
    _stamp(jc, -3, 7, frame)
    reader = cdr.NamedArrays(5, with_u8=True)
    for _ in range(2):  # the second read takes the cached names
        sec, nsec, mode, names, got = reader.read(serialize_message(jc))
        assert (sec, nsec, mode, names) == (-3, 7, 1, list(reversed(desc.JOINT_NAMES)))
        for a, b in zip(got, arrays):
            np.testing.assert_array_equal(a, b)


def test_names_that_change_are_read_again():
    from sensor_msgs.msg import JointState

    reader = cdr.NamedArrays(3, with_u8=False)
    a = JointState(name=["x", "y"], position=[1.0, 2.0], velocity=[0.0, 0.0], effort=[])
    b = JointState(name=["y", "x"], position=[1.0, 2.0], velocity=[0.0, 0.0], effort=[])
    assert reader.read(serialize_message(a))[3] == ["x", "y"]
    assert reader.read(serialize_message(b))[3] == ["y", "x"]


def test_imu_and_foot_contacts():
    from sensor_msgs.msg import Imu

    from bruce_msgs.msg import FootContacts

    imu = Imu()
    _stamp(imu, 5, 6, "imu_link")
    imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = 0.1, -0.2, 0.3
    imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = 1.0, 2.0, 9.81
    imu.orientation_covariance[0] = -1.0
    sec, nsec, gyro, accel = cdr.read_imu(serialize_message(imu))
    assert (sec, nsec) == (5, 6)
    np.testing.assert_array_equal(gyro, [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(accel, [1.0, 2.0, 9.81])
    fc = FootContacts(left_toe=True, left_heel=False, right_toe=False, right_heel=True)
    _stamp(fc, 1, 2, "")
    assert cdr.read_foot_contacts(serialize_message(fc)) == (1, 2, (True, False, False, True))


@pytest.mark.parametrize("mangle", [lambda b: b[:10], lambda b: b"\x01\x00" + b[2:], lambda b: b[:-9]])
def test_a_truncated_or_foreign_buffer_raises_for_the_fallback(mangle):
    from sensor_msgs.msg import JointState

    js = JointState(name=list(desc.JOINT_NAMES), position=[0.0] * 10, velocity=[0.0] * 10, effort=[0.0] * 10)
    with pytest.raises(cdr.CdrError):
        cdr.NamedArrays(3, with_u8=False).read(mangle(serialize_message(js)))


def test_the_cached_names_hold_when_the_frame_moves_them_and_a_longer_list_is_read_again():
    """The joint state's names are skipped when their bytes at the same offset are those of the last message:
    a frame_id of another length moves them (read again, right), a list that starts like the last one but is
    longer has another count (read again, right), and the arrays after them are always this message's."""
    from sensor_msgs.msg import JointState

    reader = cdr.NamedArrays(3, with_u8=False)
    cases = [("", ["a", "bb"]), ("", ["a", "bb"]), ("frame", ["a", "bb"]), ("frame", ["a", "bb", "c"]),
             ("frame", ["a", "bb", "c"]), ("", ["a", "bb", "c"])]
    for i, (frame, names) in enumerate(cases):
        n = len(names)
        js = JointState(name=names, position=[float(i)] * n, velocity=[-float(i)] * n, effort=[0.5] * n)
        _stamp(js, i, 0, frame)
        sec, _nsec, _mode, got, (pos, vel, eff) = reader.read(serialize_message(js))
        assert (sec, got) == (i, names)
        assert list(pos) == [float(i)] * n and list(vel) == [-float(i)] * n and list(eff) == [0.5] * n


def test_a_reader_of_the_first_arrays_stops_before_the_rest():
    """The estimator reads positions and velocities only: the same values as a reader of all three."""
    from sensor_msgs.msg import JointState

    js = JointState(name=list(desc.JOINT_NAMES), position=[1.0] * 10, velocity=[2.0] * 10, effort=[3.0] * 10)
    _stamp(js, 4, 5, "x")
    buf = serialize_message(js)
    *head2, (p2, v2) = cdr.NamedArrays(2, with_u8=False).read(buf)
    *head3, (p3, v3, _e3) = cdr.NamedArrays(3, with_u8=False).read(buf)
    assert head2 == head3
    np.testing.assert_array_equal(np.c_[p2, v2], np.c_[p3, v3])


@pytest.mark.parametrize("cut", [3, 15, 20, -1])
def test_a_truncated_imu_or_foot_contacts_raises_for_the_fallback(cut):
    from sensor_msgs.msg import Imu

    from bruce_msgs.msg import FootContacts

    imu, fc = Imu(), FootContacts()
    _stamp(imu, 1, 2, "imu_link")
    _stamp(fc, 1, 2, "")
    for read, buf in ((cdr.read_imu, serialize_message(imu)), (cdr.read_foot_contacts, serialize_message(fc))):
        if cut < len(buf):
            with pytest.raises(cdr.CdrError):
                read(buf[:cut])
