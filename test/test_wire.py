"""Tests of tde_control.nodes.wire: the loop's messages read and written as CDR bytes.

Oracles, none of them the code under test: ``rosbags``' CDR serializer and deserializer (an
independent implementation, little and big endian), and ``rclpy.serialization`` (the bytes a
real node sends: Fast-CDR's uninitialised padding and trailing bytes).
"""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from tde_control.nodes.wire import (
    Float64ArrayDecoder,
    Float64ArrayEncoder,
    JointStateDecoder,
    JointStateEncoder,
)

STORE = get_typestore(Stores.ROS2_JAZZY)
JS = "sensor_msgs/msg/JointState"
FMA = "std_msgs/msg/Float64MultiArray"
# Names of every length modulo 4 (string padding) and arms of 1 to 7 joints.
NAME_SETS = [
    ("a",),
    ("joint1", "joint2", "joint3"),
    ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint"),
    ("j1", "joint_22", "j333", "joint4444", "j5", "jj6", "joint_seven"),
]


def _rosbags_state(stamp_ns, names, position, velocity, effort, *, little_endian=True) -> bytes:
    Time = STORE.types["builtin_interfaces/msg/Time"]
    Header = STORE.types["std_msgs/msg/Header"]
    msg = STORE.types[JS](
        header=Header(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id=""),
        name=list(names),
        position=np.asarray(position, dtype=float),
        velocity=np.asarray(velocity, dtype=float),
        effort=np.asarray(effort, dtype=float),
    )
    return bytes(STORE.serialize_cdr(msg, JS, little_endian=little_endian))


@pytest.mark.parametrize("names", NAME_SETS)
def test_encoded_joint_states_read_back_by_rosbags_and_rclpy(names):
    rng = np.random.default_rng(len(names))
    n = len(names)
    p, v, e = rng.normal(size=(3, n))
    stamp = 1_234_567_890_123
    data = JointStateEncoder(names).encode(stamp, p, v, e)
    msg = STORE.deserialize_cdr(data, JS)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1234, 567_890_123)
    assert msg.header.frame_id == "" and list(msg.name) == list(names)
    for got, want in zip((msg.position, msg.velocity, msg.effort), (p, v, e), strict=True):
        np.testing.assert_array_equal(got, want)
    ros = deserialize_message(data, JointState)
    assert list(ros.name) == list(names) and ros.header.stamp.nanosec == 567_890_123
    np.testing.assert_array_equal(np.array(ros.effort), e)


@pytest.mark.parametrize("names", NAME_SETS)
@pytest.mark.parametrize("little_endian", [True, False])
def test_decoded_joint_states_equal_rosbags_messages_joints_mapped_by_name(names, little_endian):
    rng = np.random.default_rng(7)
    n = len(names)
    p, v, e = rng.normal(size=(3, n))
    order = list(reversed(names))  # our joints in another order than the message's
    dec = JointStateDecoder(order)
    for stamp in (0, 5_000_000, 2**31 * 10**9 - 1):
        data = _rosbags_state(stamp, names, p, v, e, little_endian=little_endian)
        got = dec.decode(data)
        assert got.stamp_ns == stamp
        np.testing.assert_array_equal(got.position, p[::-1])
        np.testing.assert_array_equal(got.velocity, v[::-1])
        np.testing.assert_array_equal(got.effort, e[::-1])
        # Native float64 whatever the message's byte order: what the laws' kernels take.
        assert all(x.dtype == np.float64 and x.dtype.isnative for x in got[1:])
        p, v, e = p + 1.0, v - 1.0, e * 2.0


def test_rclpy_serialized_states_uninitialised_padding_and_all():
    """The bytes rclpy sends (Fast-CDR), a subset of the joints, the layout kept across
    messages whose padding bytes differ."""
    dec = JointStateDecoder(["joint3", "joint1"])
    for k in range(5):
        msg = JointState(name=["joint1", "joint2", "joint3"])
        msg.header.stamp.sec, msg.header.stamp.nanosec = k, 1000 * k
        msg.position = [0.1 * k, 0.2, 0.3]
        msg.velocity = [1.0, 2.0, 3.0 + k]
        msg.effort = [-1.0, -2.0, -3.0]
        data = bytearray(serialize_message(msg))
        data[17:20] = bytes([k, 255 - k, 7 * k])  # frame_id's padding: any bytes
        got = dec.decode(bytes(data))
        assert got.stamp_ns == k * 10**9 + 1000 * k
        np.testing.assert_array_equal(got.position, [0.3, 0.1 * k])
        np.testing.assert_array_equal(got.velocity, [3.0 + k, 1.0])
        np.testing.assert_array_equal(got.effort, [-3.0, -1.0])


def test_a_new_layout_is_learnt_and_a_missing_effort_is_none():
    dec = JointStateDecoder(["b", "a"])
    first = dec.decode(_rosbags_state(1, ["a", "b"], [1, 2], [3, 4], [5, 6]))
    np.testing.assert_array_equal(first.position, [2, 1])
    longer = dec.decode(_rosbags_state(2, ["a", "xyz", "b"], [1, 2, 3], [4, 5, 6], []))
    np.testing.assert_array_equal(longer.position, [3, 1])
    np.testing.assert_array_equal(longer.velocity, [6, 4])
    assert longer.effort is None
    again = dec.decode(_rosbags_state(3, ["a", "b"], [7, 8], [9, 10], [11, 12]))
    assert again.stamp_ns == 3
    np.testing.assert_array_equal(again.effort, [12, 11])


@pytest.mark.parametrize(
    ("data", "kind"),
    [
        (b"", "malformed"),
        (b"\x00\x01\x00\x00\x01\x00", "malformed"),
        (b"\x07\x07\x00\x00" + bytes(40), "malformed"),  # not a CDR encapsulation
        (_rosbags_state(0, ["joint1", "joint2", "joint3"], [1, 2, 3], [1, 2, 3], [])[:-5],
         "malformed"),  # truncated
        (_rosbags_state(0, ["joint1", "joint2"], [1, 2], [1, 2], []), "names"),
        (_rosbags_state(0, ["joint1", "joint2", "joint3", "joint1"], [1] * 4, [1] * 4, []),
         "names"),
        (_rosbags_state(0, ["joint1", "joint2", "joint3"], [1, 2], [1, 2, 3], []), "lengths"),
        (_rosbags_state(0, ["joint1", "joint2", "joint3"], [1, 2, 3], [], []), "lengths"),
    ],
)  # fmt: skip
def test_what_cannot_be_a_state_is_reported_never_raised(data, kind):
    dec = JointStateDecoder(["joint1", "joint2", "joint3"])
    got = dec.decode(data)
    assert isinstance(got, tuple) and len(got) == 2
    assert got[0] == kind and got[1]
    # ... and a good message after it is still read
    good = dec.decode(_rosbags_state(9, ["joint1", "joint2", "joint3"], [1, 2, 3], [4, 5, 6], []))
    np.testing.assert_array_equal(good.position, [1, 2, 3])


@pytest.mark.parametrize("n", [0, 1, 3, 6])
def test_float64_arrays_both_ways(n):
    values = np.arange(n) * 1.5 - 2.0
    data = Float64ArrayEncoder(n).encode(values)
    np.testing.assert_array_equal(STORE.deserialize_cdr(data, FMA).data, values)
    np.testing.assert_array_equal(np.array(deserialize_message(data, Float64MultiArray).data),
                                  values)  # fmt: skip
    dec = Float64ArrayDecoder()
    np.testing.assert_array_equal(dec.decode(data), values)
    # A message with dimensions (an independent serializer, both endiannesses) and rclpy's.
    Dim, Layout = (
        STORE.types["std_msgs/msg/MultiArrayDimension"],
        STORE.types["std_msgs/msg/MultiArrayLayout"],
    )
    dims = Layout(dim=[Dim(label="joints", size=n, stride=n)], data_offset=0)
    for little in (True, False):
        msg = STORE.types[FMA](layout=dims, data=values + 1.0)
        got = dec.decode(bytes(STORE.serialize_cdr(msg, FMA, little_endian=little)))
        np.testing.assert_array_equal(got, values + 1.0)
    rclpy_bytes = serialize_message(Float64MultiArray(data=(values - 3.0).tolist()))
    np.testing.assert_array_equal(dec.decode(rclpy_bytes), values - 3.0)
    assert dec.data_bytes(rclpy_bytes) == (values - 3.0).astype("<f8").tobytes()


def test_a_float64_array_decoder_reports_garbage():
    dec = Float64ArrayDecoder()
    for data in (b"", b"\x00\x01\x00\x00\xff\xff\xff\xff", b"\x00\x01\x00\x00" + bytes(3)):
        kind, why = dec.decode(data)
        assert kind == "malformed" and "Float64MultiArray" in why
