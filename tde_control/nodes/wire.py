"""The loop's messages as CDR bytes: the 1 kHz path without rclpy's message objects (issue 22).

A subscription created with ``raw=True`` hands its callback the serialized message, and a
publisher publishes ``bytes`` as they are. rclpy's conversion between CDR and its Python
message objects costs more than a control step: measured on this 2-core machine, deserializing
a 3-joint ``JointState`` takes 22 us, publishing a ``Float64MultiArray`` message 16 us against
3.5 us for its bytes (docs/PERFORMANCE.md, "the loop's messages"). The loop's two types are read
and written here instead, and nothing else (every other topic keeps rclpy's messages).

Reading. :class:`JointStateDecoder` and :class:`Float64ArrayDecoder` parse a message's layout
with the bag reader's parser (:func:`~tde_control.bags.cdr.joint_state_layout`,
:func:`~tde_control.bags.cdr.float64_array_layout`), keep it, and read every following message
of the same layout (:meth:`~tde_control.bags.cdr.MessageLayout.matches`: same length, names and
array sizes) with one ``np.frombuffer`` view. Every float64 array of a CDR message starts on the
8-byte grid of its origin (byte 4), and a one-element array's count word fills one slot of that
grid, so the three arrays of a JointState are slices of one view. A message that is not the
type's CDR is reported (``"malformed"``), never raised.

Writing. :class:`JointStateEncoder` and :class:`Float64ArrayEncoder` fill a preallocated image
of the message (little-endian plain CDR, the encapsulation rclpy writes) and return its bytes.
``test/test_wire.py`` checks both directions against ``rosbags`` (an independent CDR
implementation) and, where rclpy is installed, against ``rclpy.serialization``.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tde_control.bags.cdr import MessageLayout, float64_array_layout, joint_state_layout

__all__ = [
    "Float64ArrayDecoder",
    "Float64ArrayEncoder",
    "JointStateDecoder",
    "JointStateEncoder",
    "JointStateView",
]

_PARSE_ERRORS = (ValueError, struct.error, UnicodeDecodeError)
_HEADER = b"\x00\x01\x00\x00"  # plain CDR, little endian, no options
_STAMPS = {"<": struct.Struct("<iI"), ">": struct.Struct(">iI")}


class JointStateView(NamedTuple):
    """One JointState, its joints in the decoder's order."""

    stamp_ns: int
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    effort: NDArray[np.float64] | None  # None: the message has no effort per name


class JointStateDecoder:
    """Serialized ``sensor_msgs/msg/JointState`` messages read for the joints ``joints``.

    :meth:`decode` returns a :class:`JointStateView`, or ``(kind, reason)`` for a message that
    cannot give one: ``"malformed"`` (not a JointState's CDR), ``"names"`` (a joint missing or
    named twice), ``"lengths"`` (positions or velocities not one per name). Finiteness is the
    caller's to judge.
    """

    def __init__(self, joints: Sequence[str]) -> None:
        self.joints = tuple(joints)
        self._layout: MessageLayout | None = None
        self._stamp = _STAMPS["<"]
        self._dtype = np.dtype("<f8")
        self._origin = 0
        self._count = 0
        self._gather = np.zeros(0, dtype=np.intp)
        self._has_effort = False

    def decode(self, data: bytes) -> JointStateView | tuple[str, str]:
        layout = self._layout
        if layout is None or not layout.matches(data):
            problem = self._learn(data)
            if problem is not None:
                return problem
        n = len(self.joints)
        values = np.frombuffer(data, self._dtype, self._count, self._origin).take(self._gather)
        if not self._dtype.isnative:  # big-endian CDR: the compiled law kernels take native
            values = values.astype(np.float64)
        sec, nanosec = self._stamp.unpack_from(data, 4)
        effort = values[2 * n :] if self._has_effort else None
        return JointStateView(sec * 1_000_000_000 + nanosec, values[:n], values[n : 2 * n], effort)

    def _learn(self, data: bytes) -> tuple[str, str] | None:
        """Take the layout of ``data`` (None), or say why it cannot be read."""
        try:
            layout = joint_state_layout(data)
        except _PARSE_ERRORS as err:
            return "malformed", f"not a JointState's CDR ({len(data)} bytes): {err}"
        names = layout.names
        if len(set(names)) != len(names) or not set(self.joints) <= set(names):
            return "names", f"joint names {list(names)} do not map onto {list(self.joints)}"
        (p_off, p_n), (v_off, v_n), (e_off, e_n) = layout.arrays
        if p_n != len(names) or v_n != len(names):
            return "lengths", f"{len(names)} names but {p_n} positions, {v_n} velocities"
        idx = np.array([names.index(j) for j in self.joints], dtype=np.intp)
        self._has_effort = e_n == len(names)
        parts = [idx + (off - p_off) // 8 for off in (p_off, v_off)]
        if self._has_effort:
            parts.append(idx + (e_off - p_off) // 8)
        end = (e_off + 8 * e_n) if self._has_effort else (v_off + 8 * v_n)
        self._layout, self._origin, self._count = layout, p_off, (end - p_off) // 8
        self._gather = np.concatenate(parts)
        self._dtype = np.dtype(layout.endian + "f8")
        self._stamp = _STAMPS[layout.endian]
        return None


class Float64ArrayDecoder:
    """Serialized ``std_msgs/msg/Float64MultiArray`` messages: :meth:`decode` gives ``data`` as a
    new float64 array, or ``("malformed", reason)``. Its ``layout`` (dimensions) is not read:
    the loop's commands are flat vectors (DESIGN.md section 4)."""

    def __init__(self) -> None:
        self._layout: MessageLayout | None = None
        self._dtype = np.dtype("<f8")
        self._offset = 0
        self._count = 0

    def decode(self, data: bytes) -> NDArray[np.float64] | tuple[str, str]:
        layout = self._layout
        if layout is None or not layout.matches(data):
            try:
                layout = float64_array_layout(data)
            except _PARSE_ERRORS as err:
                return "malformed", f"not a Float64MultiArray's CDR ({len(data)} bytes): {err}"
            self._layout = layout
            self._dtype = np.dtype(layout.endian + "f8")
            self._offset, self._count = layout.arrays[0]
        return np.frombuffer(data, self._dtype, self._count, self._offset).astype(np.float64)

    def data_bytes(self, data: bytes) -> bytes:
        """The bytes of the values of ``data``, a message :meth:`decode` just read (to compare
        two commands bit for bit)."""
        return data[self._offset : self._offset + 8 * self._count]


class JointStateEncoder:
    """``sensor_msgs/msg/JointState`` of fixed ``names`` and an empty ``frame_id``, every array
    one value per name: :meth:`encode` returns the message's bytes."""

    def __init__(self, names: Sequence[str]) -> None:
        image = bytearray(_HEADER)
        image += bytes(8)  # header.stamp, filled by encode
        _append_string(image, "")  # header.frame_id
        _append_u32(image, len(names))
        for name in names:
            _append_string(image, name)
        n = len(names)
        offsets = [_append_f64s(image, n) for _ in range(3)]  # position, velocity, effort
        self._image = image
        values = np.frombuffer(image, np.dtype("<f8"), (len(image) - offsets[0]) // 8, offsets[0])
        self._arrays = tuple(values[(o - offsets[0]) // 8 :][:n] for o in offsets)

    def encode(
        self, stamp_ns: int, position: ArrayLike, velocity: ArrayLike, effort: ArrayLike
    ) -> bytes:
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        _STAMPS["<"].pack_into(self._image, 4, sec, nanosec)
        p, v, e = self._arrays
        p[:] = position
        v[:] = velocity
        e[:] = effort
        return bytes(self._image)


class Float64ArrayEncoder:
    """``std_msgs/msg/Float64MultiArray`` of ``n`` values and no dimensions (the loop's command):
    :meth:`encode` returns the message's bytes."""

    def __init__(self, n: int) -> None:
        image = bytearray(_HEADER)
        _append_u32(image, 0)  # layout.dim: none
        _append_u32(image, 0)  # layout.data_offset
        offset = _append_f64s(image, n)
        self._image = image
        self._values = np.frombuffer(image, np.dtype("<f8"), n, offset)

    def encode(self, values: ArrayLike) -> bytes:
        self._values[:] = values
        return bytes(self._image)


def _append_u32(image: bytearray, value: int) -> None:
    image += bytes(-(len(image) - 4) % 4)
    image += struct.pack("<I", value)


def _append_f64s(image: bytearray, n: int) -> int:
    """Append a float64 sequence of ``n`` zeros (its count, the alignment to 8 from the CDR
    origin); returns the offset of its first value."""
    _append_u32(image, n)
    if n:
        image += bytes(-(len(image) - 4) % 8)
    offset = len(image)
    image += bytes(8 * n)
    return offset


def _append_string(image: bytearray, text: str) -> None:
    raw = text.encode("utf-8") + b"\x00"
    _append_u32(image, len(raw))
    image += raw
