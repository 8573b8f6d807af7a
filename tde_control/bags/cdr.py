"""CDR decoding of recorded messages into numpy arrays, and the readers built on it.

``sensor_msgs/msg/JointState`` (:func:`decode_joint_states`) and ``std_msgs/msg/Float64MultiArray``
(:func:`decode_float64_arrays`) have a fast path: the layout of one message is parsed, then every
message with the same layout (same length, same names, same array sizes, compared on all bytes
except padding, which rclpy leaves uninitialised) is decoded at once with numpy views over the
raw bytes. Messages with another layout seed a new layout; a message the fast parser cannot read
goes to ``rosbags``' ``deserialize_cdr`` with the embedded schema (:func:`decode_messages`, also
the decoder for every other type). ``test/test_bag.py`` checks the fast path against ``rosbags``
field by field; the cost against ``rosbags`` alone is in :mod:`tde_control.bags.mcap_reader`.

Joints are mapped by name (DESIGN.md section 4); stamps are integer nanoseconds.

Examples
--------
>>> from tde_control.bags import bag_info, read_joint_states      # doctest: +SKIP
>>> states = read_joint_states("runs/demo")                       # doctest: +SKIP
>>> states.joint("joint1").position.shape                         # doctest: +SKIP
(20001,)
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from tde_control.bags.errors import BagReadError, MessageDecodeError, UnknownSchemaError
from tde_control.bags.mcap_reader import RawTopic, read_raw_topics

__all__ = [
    "FLOAT64_MULTI_ARRAY",
    "JOINT_STATE",
    "ArraySeries",
    "JointSeries",
    "JointTrace",
    "MessageLayout",
    "align_by_stamp",
    "decode_float64_arrays",
    "decode_joint_states",
    "decode_messages",
    "first_of_each_stamp",
    "float64_array_layout",
    "joint_state_layout",
    "read_float64_arrays",
    "read_joint_states",
]

JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"


class _Cursor:
    """A plain-CDR reader (XCDR1; alignment relative to the end of the 4-byte header)."""

    __slots__ = ("buf", "e", "pos", "sig")

    def __init__(self, buf: bytes) -> None:
        if len(buf) < 4 or buf[0] != 0 or buf[1] not in (0, 1):
            raise ValueError("not a plain CDR message (encapsulation header)")
        self.buf = buf
        self.e = "<" if buf[1] == 1 else ">"
        self.pos = 4
        self.sig: list[tuple[int, int]] = [(0, 2)]  # bytes that define the layout

    def align(self, n: int) -> None:
        self.pos = 4 + ((self.pos - 4 + n - 1) & -n)

    def u32(self, significant: bool = True) -> int:
        self.align(4)
        (v,) = struct.unpack_from(self.e + "I", self.buf, self.pos)
        if significant:
            self.sig.append((self.pos, self.pos + 4))
        self.pos += 4
        return v

    def string(self) -> str:
        n = self.u32()
        if n < 1 or self.pos + n > len(self.buf):
            raise ValueError("string length out of range")
        self.sig.append((self.pos, self.pos + n))
        s = self.buf[self.pos : self.pos + n - 1].decode("utf-8")
        self.pos += n
        return s

    def f64_array(self) -> tuple[int, int]:
        """(offset, count) of a float64 sequence; the values are not significant."""
        n = self.u32()
        if n:
            self.align(8)
        off = self.pos
        self.pos += 8 * n
        if self.pos > len(self.buf):
            raise ValueError("float64 sequence beyond the end of the message")
        return off, n


class MessageLayout(NamedTuple):
    """The layout of one serialized message: what every message of the same layout shares.

    ``ranges`` are the (start, end) byte ranges that define the layout (encapsulation header,
    lengths, strings; not the values and not the padding, which rclpy leaves uninitialised),
    adjacent ones merged; ``message`` the message it was parsed from. ``arrays`` are the
    (offset, count) of each float64 sequence.
    """

    length: int
    endian: str
    ranges: tuple[tuple[int, int], ...]
    message: bytes
    names: tuple[str, ...]
    arrays: tuple[tuple[int, int], ...]

    @property
    def sig_idx(self) -> NDArray[np.intp]:
        """The bytes of :attr:`ranges` as indices."""
        return np.concatenate([np.arange(a, b, dtype=np.intp) for a, b in self.ranges])

    @property
    def template(self) -> NDArray[np.uint8]:
        """:attr:`message` as an array of bytes."""
        return np.frombuffer(self.message, np.uint8)

    def matches(self, buf: bytes) -> bool:
        """Whether the message ``buf`` has this layout (its values may differ): the one-message
        check of the nodes' 1 kHz path (tde_control.nodes.wire), ~3 us for a 3-joint state."""
        if len(buf) != self.length:
            return False
        message = self.message
        return all(buf[a:b] == message[a:b] for a, b in self.ranges)


def joint_state_layout(buf: bytes) -> MessageLayout:
    """The layout of a serialized ``sensor_msgs/msg/JointState``.

    Raises ValueError (or struct.error, UnicodeDecodeError) if ``buf`` is not one."""
    c = _Cursor(buf)
    c.pos = 12  # header.stamp: int32 sec, uint32 nanosec (values, not layout)
    c.string()  # header.frame_id
    names = tuple(c.string() for _ in range(c.u32()))
    arrays = tuple(c.f64_array() for _ in range(3))  # position, velocity, effort
    return _make_layout(buf, c, names, arrays)


def float64_array_layout(buf: bytes) -> MessageLayout:
    """The layout of a serialized ``std_msgs/msg/Float64MultiArray`` (errors as
    :func:`joint_state_layout`)."""
    c = _Cursor(buf)
    for _ in range(c.u32()):  # layout.dim[]: label, size, stride
        c.string()
        c.u32()
        c.u32()
    c.u32()  # layout.data_offset
    arrays = (c.f64_array(),)
    return _make_layout(buf, c, (), arrays)


def _make_layout(
    buf: bytes, c: _Cursor, names: tuple[str, ...], arrays: tuple[tuple[int, int], ...]
) -> MessageLayout:
    ranges: list[tuple[int, int]] = []
    for a, b in c.sig:
        if ranges and ranges[-1][1] == a:
            a = ranges.pop()[0]
        ranges.append((a, b))
    return MessageLayout(
        length=len(buf),
        endian=c.e,
        ranges=tuple(ranges),
        message=bytes(buf),
        names=names,
        arrays=arrays,
    )


def _group_by_layout(
    raw: RawTopic, parse: Any, max_layouts: int = 64
) -> tuple[list[tuple[MessageLayout, NDArray[np.intp], NDArray[np.uint8]]], list[int]]:
    """Messages grouped by identical layout: (layout, message indices, bytes (n, L)); and the
    indices the fast parser could not read."""
    data = raw.data
    lengths = np.fromiter(map(len, data), dtype=np.intp, count=len(data))
    groups, failed = [], []
    for length in np.unique(lengths).tolist():
        idx = np.nonzero(lengths == length)[0]
        joined = b"".join(data) if len(idx) == len(data) else b"".join([data[i] for i in idx])
        block = np.frombuffer(joined, np.uint8).reshape(len(idx), length)
        todo = np.ones(len(idx), dtype=bool)
        while todo.any() and len(groups) < max_layouts:
            first = int(np.argmax(todo))
            try:
                layout = parse(raw.data[idx[first]])
            except (ValueError, struct.error, UnicodeDecodeError):
                failed.append(int(idx[first]))
                todo[first] = False
                continue
            rows = np.nonzero(todo)[0]
            sig = layout.sig_idx
            match = np.all(block[np.ix_(rows, sig)] == layout.template[sig], axis=1)
            rows = rows[match]
            todo[rows] = False
            groups.append((layout, idx[rows], block[rows]))
        failed.extend(int(i) for i in idx[todo])
    return groups, sorted(failed)


def _f64(block: NDArray[np.uint8], endian: str, off: int, count: int) -> NDArray[np.float64]:
    cols = np.ascontiguousarray(block[:, off : off + 8 * count])
    return cols.view(endian + "f8").astype(np.float64).reshape(len(block), count)


def _stamps(block: NDArray[np.uint8], endian: str) -> NDArray[np.int64]:
    raw = np.ascontiguousarray(block[:, 4:12])
    sec = raw[:, :4].copy().view(endian + "i4").astype(np.int64).ravel()
    nsec = raw[:, 4:].copy().view(endian + "u4").astype(np.int64).ravel()
    return sec * 1_000_000_000 + nsec


def _check_type(raw: RawTopic, expected: str) -> None:
    if raw.type != expected:
        raise UnknownSchemaError(
            f"{raw.source}: topic {raw.topic} has type {raw.type or 'unknown'}, not {expected}"
        )
    if raw.serialization_format not in ("cdr", ""):
        raise UnknownSchemaError(
            f"{raw.source}: topic {raw.topic} is serialized as {raw.serialization_format!r}, "
            "not CDR"
        )


class JointTrace(NamedTuple):
    """One joint of a :class:`JointSeries`: 1-D arrays (N,)."""

    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    effort: NDArray[np.float64]


@dataclass(frozen=True)
class JointSeries:
    """JointState messages of one topic, joints in the requested order.

    ``stamp_ns`` (N,) are header stamps in integer ns; ``position``, ``velocity`` and
    ``effort`` are (N, n_joints), NaN where a message had no value for that field (its array
    length differs from its number of names). ``log_time_ns`` (N,) are the bag's receive times.
    """

    joints: tuple[str, ...]
    stamp_ns: NDArray[np.int64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    effort: NDArray[np.float64]
    log_time_ns: NDArray[np.int64] | None = None

    def joint(self, name: str) -> JointTrace:
        """The columns of joint ``name`` (KeyError-like BagReadError if absent)."""
        try:
            j = self.joints.index(name)
        except ValueError:
            raise BagReadError(f"no joint {name!r}; joints: {', '.join(self.joints)}") from None
        return JointTrace(self.position[:, j], self.velocity[:, j], self.effort[:, j])

    def __len__(self) -> int:
        return len(self.stamp_ns)

    def once_per_stamp(self) -> JointSeries:
        """The messages sorted by stamp, each repeated stamp kept once (its first message).

        A lock-step plant re-sends a state that got no answer (the first one every 0.1 s
        until the controller answers it) and a recorder keeps every copy it receives, as
        rosbag2 does; this is the series of distinct states (:func:`first_of_each_stamp`).
        """
        keep = first_of_each_stamp(self.stamp_ns)
        logs = None if self.log_time_ns is None else self.log_time_ns[keep]
        return JointSeries(self.joints, self.stamp_ns[keep], self.position[keep],
                           self.velocity[keep], self.effort[keep], logs)  # fmt: skip


def decode_joint_states(raw: RawTopic, joints: Sequence[str] | None = None) -> JointSeries:
    """Decode ``sensor_msgs/msg/JointState`` messages, columns mapped by name onto ``joints``.

    ``joints`` defaults to the names of the first message. Fast path over the raw bytes (see
    the module docstring); messages it cannot read are decoded by ``rosbags``.

    Raises
    ------
    UnknownSchemaError
        The topic is not a JointState topic.
    BagReadError
        A message lacks one of ``joints``, or names a joint twice.
    MessageDecodeError
        A message cannot be decoded at all.
    """
    _check_type(raw, JOINT_STATE)
    n = len(raw.data)
    groups, failed = _group_by_layout(raw, joint_state_layout)
    decode = _generic_decoder(raw) if failed else None
    slow = {i: _slow_joint_state(decode(raw.data[i], i)) for i in failed} if decode else {}
    if joints is None:
        if n == 0:
            joints = ()
        elif failed and (not groups or failed[0] < min(int(g[1].min()) for g in groups)):
            joints = slow[failed[0]][1]
        else:
            joints = min(groups, key=lambda g: int(g[1].min()))[0].names
    joints = tuple(joints)
    m = len(joints)
    stamp = np.zeros(n, dtype=np.int64)
    out = {k: np.full((n, m), np.nan) for k in ("position", "velocity", "effort")}
    for layout, rows, block in groups:
        cols = _columns(raw, layout.names, joints, int(rows[0]))
        stamp[rows] = _stamps(block, layout.endian)
        for key, (off, count) in zip(out, layout.arrays, strict=True):
            if count == len(layout.names):
                out[key][rows] = _f64(block, layout.endian, off, count)[:, cols]
    for i, (st, names, values) in slow.items():
        cols = _columns(raw, names, joints, i)
        stamp[i] = st
        for key, v in zip(out, values, strict=True):
            if len(v) == len(names):
                out[key][i] = np.asarray(v, dtype=float)[cols]
    return JointSeries(joints, stamp, out["position"], out["velocity"], out["effort"],
                       raw.log_time_ns.copy())  # fmt: skip


def _columns(raw: RawTopic, names: Sequence[str], joints: Sequence[str], i: int) -> list[int]:
    if len(set(names)) != len(names):
        raise BagReadError(
            f"{raw.source}: {raw.topic} message {i} names a joint twice: {list(names)}"
        )
    missing = [j for j in joints if j not in names]
    if missing:
        raise BagReadError(
            f"{raw.source}: {raw.topic} message {i} has no joint {missing[0]!r} "
            f"(names: {list(names)})"
        )
    return [list(names).index(j) for j in joints]


def _slow_joint_state(msg: Any) -> tuple[int, tuple[str, ...], list[Any]]:
    """Stamp, names and arrays of a JointState decoded by ``rosbags``."""
    stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
    return stamp, tuple(msg.name), [list(msg.position), list(msg.velocity), list(msg.effort)]


@dataclass(frozen=True)
class ArraySeries:
    """``std_msgs/msg/Float64MultiArray`` messages: ``data`` (N, m), NaN-padded where a
    message is shorter than the longest; ``size`` (N,) the length of each; log times in ns."""

    log_time_ns: NDArray[np.int64]
    data: NDArray[np.float64]
    size: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.log_time_ns)


def decode_float64_arrays(raw: RawTopic) -> ArraySeries:
    """Decode ``std_msgs/msg/Float64MultiArray`` messages (fast path, ``rosbags`` fallback)."""
    _check_type(raw, FLOAT64_MULTI_ARRAY)
    n = len(raw.data)
    groups, failed = _group_by_layout(raw, float64_array_layout)
    decode = _generic_decoder(raw) if failed else None
    slow = {i: np.asarray(decode(raw.data[i], i).data, float) for i in failed} if decode else {}
    width = max([g[0].arrays[0][1] for g in groups] + [len(v) for v in slow.values()] + [0])
    data = np.full((n, width), np.nan)
    size = np.zeros(n, dtype=np.int64)
    for layout, rows, block in groups:
        off, count = layout.arrays[0]
        data[rows, :count] = _f64(block, layout.endian, off, count)
        size[rows] = count
    for i, v in slow.items():
        data[i, : len(v)] = v
        size[i] = len(v)
    return ArraySeries(raw.log_time_ns.copy(), data, size)


def _generic_decoder(raw: RawTopic) -> Any:
    """``deserialize(bytes, index) -> message`` with rosbags and the bag's own definition."""
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    if raw.schema:
        store = get_typestore(Stores.EMPTY)
        try:
            if raw.schema_encoding == "ros2idl":
                store.register(get_types_from_idl(raw.schema))
            else:
                store.register(get_types_from_msg(raw.schema, raw.type))
        except Exception as err:  # rosbags' parser errors have no common base we can name
            raise UnknownSchemaError(
                f"{raw.source}: the message definition of {raw.topic} ({raw.type}) embedded in "
                f"the bag cannot be parsed ({type(err).__name__}: {err})"
            ) from err
    else:
        store = get_typestore(Stores.LATEST)
        if raw.type not in store.types:
            raise UnknownSchemaError(
                f"{raw.source}: topic {raw.topic} has type {raw.type or 'unknown'}, with no "
                "message definition in the bag and none known here"
            )

    def deserialize(data: bytes, i: int) -> Any:
        try:
            return store.deserialize_cdr(data, raw.type)
        except Exception as err:  # rosbags raises assorted errors on malformed bytes
            raise MessageDecodeError(
                f"{raw.source}: message {i} of {raw.topic} ({raw.type}, {len(data)} bytes) "
                f"cannot be decoded ({type(err).__name__}: {err})"
            ) from err

    return deserialize


def decode_messages(raw: RawTopic) -> list[Any]:
    """Every message of ``raw`` decoded by ``rosbags`` with the definition embedded in the bag
    (so types not installed here decode), as rosbags message objects.

    Raises
    ------
    UnknownSchemaError, MessageDecodeError
    """
    if raw.serialization_format not in ("cdr", ""):
        raise UnknownSchemaError(
            f"{raw.source}: topic {raw.topic} is serialized as {raw.serialization_format!r}"
        )
    decode = _generic_decoder(raw)
    return [decode(d, i) for i, d in enumerate(raw.data)]


# --------------------------------------------------------------------------------------------
# Convenience readers


def read_joint_states(
    bag: str | Path,
    topic: str = "/joint_states",
    joints: tuple[str, ...] | None = None,
    *,
    allow_truncated: bool = False,
) -> JointSeries:
    """All JointState messages of ``topic``, columns mapped by name onto ``joints``.

    ``joints`` defaults to the names of the first message.
    """
    raw = read_raw_topics(bag, [topic], allow_truncated=allow_truncated)[topic]
    return decode_joint_states(raw, joints)


def read_float64_arrays(
    bag: str | Path, topic: str = "/effort_controller/commands", *, allow_truncated: bool = False
) -> ArraySeries:
    """All Float64MultiArray messages of ``topic`` (e.g. the effort commands)."""
    raw = read_raw_topics(bag, [topic], allow_truncated=allow_truncated)[topic]
    return decode_float64_arrays(raw)


def first_of_each_stamp(stamps: NDArray[np.int64]) -> NDArray[np.intp]:
    """Indices that sort by stamp, keeping the first message of each repeated stamp (a state
    the lock-step plant re-sent, or its repeated answer)."""
    order = np.argsort(stamps, kind="stable")
    keep = np.ones(len(order), dtype=bool)
    keep[1:] = np.diff(stamps[order]) != 0
    return order[keep]


def align_by_stamp(a: JointSeries, b: JointSeries) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Indices ``(ia, ib)`` of the samples of ``a`` and ``b`` with equal header stamps.

    The controller stamps its reference with the stamp of the state it answers, so this pairs
    each state with its reference exactly (no interpolation).
    """
    _, ia, ib = np.intersect1d(a.stamp_ns, b.stamp_ns, assume_unique=False, return_indices=True)
    return ia, ib
