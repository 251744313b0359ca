"""Raw CDR bytes of the 1 kHz loop's messages, without rclpy message objects.

``publish(bytes)`` and ``create_subscription(..., raw=True)`` move serialized
messages; converting a Python message object to and from CDR is what costs
tens of microseconds per message in rclpy. This module writes and reads the CDR
of ``sensor_msgs/msg/JointState``, ``msg_defs/msg/JointTorqueCommand`` and
``rosgraph_msgs/msg/Clock`` directly, so the wire contract stays the standard
ROS 2 types any subscriber reads.

The format is plain (XCDR1) CDR as rmw_fastrtps/Fast-CDR writes it: a 4-byte
encapsulation header (``00 01`` little-endian or ``00 00`` big-endian, then two
option bytes), every primitive aligned to its size counted from the end of that
header, strings as a uint32 length that includes the terminating NUL, and
sequences as a uint32 count followed by the elements, aligned only when the
count is non-zero. Encoders write little-endian with zero padding and no bytes
after the last field, i.e. exactly the bytes a Fast-DDS publisher puts on the
wire; ``rclpy.serialization.serialize_message`` gives the same bytes except in
the padding (left uninitialized there) and a tail past the last field (its
buffer is sized by an over-estimate), which no deserializer reads.

Decoders accept either byte order, ignore padding contents and trailing bytes,
and raise ``ValueError`` for anything truncated or malformed, before reading
past the end or allocating more than the message holds. Arrays they return are
read-only float64 views into the given bytes where the data is little-endian
(copy to modify or to keep the arrays without the message).

ROS-free (numpy and struct only), like the rest of panda_common.
"""
from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "CDR_LE_HEADER", "JointStateFields", "JointTorqueCommandFields",
    "JointStateEncoder", "JointTorqueCommandEncoder", "JointStateDecoder", "JointTorqueCommandDecoder",
    "encode_joint_state", "encode_joint_torque_command", "encode_clock",
    "decode_joint_state", "decode_joint_torque_command", "decode_clock",
]

# Encapsulation: CDR little-endian (representation id 00 01), options 00 00.
CDR_LE_HEADER = b"\x00\x01\x00\x00"
_LE_ID, _BE_ID = b"\x00\x01", b"\x00\x00"
_HEADER_SIZE = 4
_F8 = np.dtype("<f8")
_STAMP = struct.Struct("<iI")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_CLOCK = struct.Struct("<4siI")
_LE_STRUCTS = {fmt: struct.Struct("<" + fmt) for fmt in ("I", "iI", "Q")}
_ALIGN = {"I": 4, "iI": 4, "Q": 8}


class JointStateFields(NamedTuple):
    """A sensor_msgs/msg/JointState's fields; arrays are float64 (read-only views, see the module)."""
    sec: int
    nanosec: int
    frame_id: str
    name: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class JointTorqueCommandFields(NamedTuple):
    """A msg_defs/msg/JointTorqueCommand's fields; ``effort`` is float64 (read-only view)."""
    sec: int
    nanosec: int
    frame_id: str
    seq: int
    effort: np.ndarray


# --- writing ---------------------------------------------------------------

class _Writer:
    """Little-endian CDR after the encapsulation header; records where the padding goes."""

    def __init__(self) -> None:
        # Offsets are relative to the end of the encapsulation header, as CDR alignment is.
        self.buf = bytearray()
        self.pads: list[tuple[int, int]] = []

    def align(self, size: int) -> None:
        pos = len(self.buf)
        k = -pos % size
        if k:
            self.pads.append((pos, pos + k))
            self.buf += b"\x00" * k

    def raw(self, data: bytes) -> None:
        self.buf += data

    def pack(self, fmt: str, field: str, *values) -> None:
        packer = _LE_STRUCTS[fmt]
        self.align(_ALIGN[fmt])
        try:
            self.buf += packer.pack(*values)
        except struct.error as exc:
            raise ValueError(f"{field}: {values if len(values) > 1 else values[0]!r} does not fit "
                             f"CDR {fmt!r} ({exc})") from None

    def stamp(self, sec: int, nanosec: int) -> None:
        self.pack("iI", "stamp (int32 sec, uint32 nanosec)", sec, nanosec)

    def string(self, text: str, field: str, index: int | None = None) -> None:
        encoded = _utf8(text, field, index)
        self.align(4)
        self.buf += _U32.pack(len(encoded) + 1)
        self.buf += encoded
        self.buf += b"\x00"

    def strings(self, texts: Sequence[str], field: str) -> None:
        if isinstance(texts, str):
            raise ValueError(f"{field}: a sequence of strings, not the string {texts!r}")
        self.pack("I", field, len(texts))
        for i, text in enumerate(texts):
            self.string(text, field, i)

    def doubles(self, values: ArrayLike, field: str) -> None:
        array = _as_doubles(values, field)
        self.pack("I", field, array.size)
        if array.size:
            self.align(8)
            self.buf += array.tobytes()

    def getvalue(self) -> bytes:
        return bytes(self.buf)


def _utf8(text: str, field: str, index: int | None = None) -> bytes:
    if not isinstance(text, str) or "\x00" in text:
        name = field if index is None else f"{field}[{index}]"
        if not isinstance(text, str):
            raise ValueError(f"{name}: expected str, got {type(text).__name__}")
        # A ROS string ends at its NUL: C/C++ readers would silently cut it short.
        raise ValueError(f"{name}: {text!r} contains a NUL character")
    return text.encode("utf-8")


def _doubles_bytes(values: ArrayLike, field: str, n: int) -> bytes:
    """``n`` float64 as little-endian bytes; a float64 ndarray of that shape skips the conversion."""
    if type(values) is np.ndarray and values.shape == (n,) and values.dtype == _F8:
        return values.tobytes()
    return _as_doubles(values, field, n).tobytes()


def _as_doubles(values: ArrayLike, field: str, n: int | None = None) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=_F8)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{field}: not a sequence of float64 ({exc})") from None
    if array.ndim != 1 or (n is not None and array.shape[0] != n):
        raise ValueError(f"{field}: shape {array.shape}, expected ({'n' if n is None else n},)")
    return array


def encode_joint_state(sec: int, nanosec: int, name: Sequence[str] = (), position: ArrayLike = (),
                       velocity: ArrayLike = (), effort: ArrayLike = (), frame_id: str = "") -> bytes:
    """CDR of a sensor_msgs/msg/JointState with any field lengths (the general, slower path)."""
    w = _Writer()
    w.stamp(sec, nanosec)
    w.string(frame_id, "frame_id")
    w.strings(name, "name")
    w.doubles(position, "position")
    w.doubles(velocity, "velocity")
    w.doubles(effort, "effort")
    return CDR_LE_HEADER + w.buf


def encode_joint_torque_command(sec: int, nanosec: int, seq: int, effort: ArrayLike, frame_id: str = "") -> bytes:
    """CDR of a msg_defs/msg/JointTorqueCommand with any effort length (the general path)."""
    w = _Writer()
    w.stamp(sec, nanosec)
    w.string(frame_id, "frame_id")
    w.pack("Q", "seq (uint64)", seq)
    w.doubles(effort, "effort")
    return CDR_LE_HEADER + w.buf


def encode_clock(sec: int, nanosec: int) -> bytes:
    """CDR of a rosgraph_msgs/msg/Clock."""
    try:
        return _CLOCK.pack(CDR_LE_HEADER, sec, nanosec)
    except struct.error as exc:
        raise ValueError(f"clock ({sec!r}, {nanosec!r}) does not fit int32 sec, uint32 nanosec ({exc})") from None


def _segments(start: int, end: int, pads: list[tuple[int, int]], data: bytes, base: int
              ) -> tuple[tuple[int, int, bytes], ...]:
    """The non-padding byte ranges of data[start:end] (absolute offsets; ``pads`` relative to ``base``)."""
    out, pos = [], start
    for a, b in sorted((a + base, b + base) for a, b in pads):
        if b <= start or a >= end:
            continue
        if a > pos:
            out.append((pos, a, data[pos:a]))
        pos = max(pos, b)
    if pos < end:
        out.append((pos, end, data[pos:end]))
    return tuple(out)


class _JointStateLayout:
    """Byte layout of a JointState whose name/position/velocity/effort all have n entries.

    Everything but the stamp and the 3n doubles is fixed by (frame_id, names): ``prefix`` is
    the bytes from the end of the stamp to the first position double, ``mid`` the velocity or
    effort count (plus the alignment to 8) between two arrays.
    """

    def __init__(self, names: Sequence[str], frame_id: str) -> None:
        if isinstance(names, str):
            raise ValueError(f"names: a sequence of strings, not the string {names!r}")
        self.names = tuple(names)
        self.frame_id = frame_id
        self.n = n = len(self.names)
        w = _Writer()
        w.stamp(0, 0)
        w.string(frame_id, "frame_id")
        w.strings(self.names, "name")
        w.pack("I", "position", n)
        if n:
            w.align(8)
        head = w.getvalue()
        self.prefix = head[8:]
        self.data_start = _HEADER_SIZE + len(head)  # of the position doubles, absolute
        self.mid = _U32.pack(n) + (b"\x00" * 4 if n else b"")  # after 8n bytes the offset is 8-aligned
        self.stride = 8 * n + len(self.mid)
        self.end = self.data_start + 2 * self.stride + 8 * n
        self.velocity_count = self.data_start + 8 * n
        self.effort_count = self.velocity_count + self.stride
        self.count = _U32.pack(n)
        # Senders other than this module may leave garbage in the padding: compare the rest.
        self.prefix_segments = _segments(12, self.data_start, w.pads, CDR_LE_HEADER + head, _HEADER_SIZE)


class JointStateEncoder:
    """Fixed-layout JointState encoder: names and frame_id once, then per call the stamp and 3 arrays.

    ``encode`` returns ``bytes`` (what ``Publisher.publish`` takes); position, velocity and
    effort must each hold ``len(names)`` values (anything numpy turns into float64).
    """

    __slots__ = ("names", "frame_id", "n_joints", "_prefix", "_mid")

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        layout = _JointStateLayout(names, frame_id)
        self.names, self.frame_id, self.n_joints = layout.names, frame_id, layout.n
        self._prefix = layout.prefix
        self._mid = layout.mid

    def encode(self, sec: int, nanosec: int, position: ArrayLike, velocity: ArrayLike, effort: ArrayLike) -> bytes:
        n = self.n_joints
        try:
            stamp = _STAMP.pack(sec, nanosec)
        except struct.error as exc:
            raise ValueError(f"stamp ({sec!r}, {nanosec!r}) does not fit int32 sec, uint32 nanosec ({exc})"
                             ) from None
        # Joined per call, not packed into a preallocated bytearray: that measured ~0.4 µs faster
        # (bench_raw_cdr), but would make one encoder unsafe to share between threads, and
        # publish() takes bytes only, so the buffer is copied per call either way.
        mid = self._mid
        return b"".join((CDR_LE_HEADER, stamp, self._prefix,
                         _doubles_bytes(position, "position", n), mid,
                         _doubles_bytes(velocity, "velocity", n), mid,
                         _doubles_bytes(effort, "effort", n)))


class JointTorqueCommandEncoder:
    """Fixed-layout JointTorqueCommand encoder: per call the stamp, seq and ``n_joints`` torques."""

    __slots__ = ("n_joints", "frame_id", "_struct", "_prefix", "_mid")

    def __init__(self, n_joints: int = 7, frame_id: str = "") -> None:
        if n_joints < 0:
            raise ValueError(f"n_joints {n_joints} < 0")
        self.n_joints, self.frame_id = n_joints, frame_id
        w = _Writer()
        w.stamp(0, 0)
        w.string(frame_id, "frame_id")
        w.align(8)
        self._prefix = w.getvalue()[8:]
        # After the 8-byte seq the offset is 8-aligned: count, then 4 bytes to align the doubles.
        self._mid = _U32.pack(n_joints) + (b"\x00" * 4 if n_joints else b"")
        self._struct = struct.Struct(f"<4siI{len(self._prefix)}sQ{len(self._mid)}s")

    def encode(self, sec: int, nanosec: int, seq: int, effort: ArrayLike) -> bytes:
        try:
            head = self._struct.pack(CDR_LE_HEADER, sec, nanosec, self._prefix, seq, self._mid)
        except struct.error as exc:
            raise ValueError(f"stamp ({sec!r}, {nanosec!r}) or seq {seq!r} does not fit int32, uint32, "
                             f"uint64 ({exc})") from None
        return head + _doubles_bytes(effort, "effort", self.n_joints)


# --- reading ---------------------------------------------------------------

_EMPTY = np.empty(0)
_EMPTY.flags.writeable = False
_STRUCTS = {(e, fmt): struct.Struct(e + fmt) for e in "<>" for fmt in ("I", "iI", "Q")}


class _Reader:
    """Bounds-checked CDR reader over bytes-like data (either byte order)."""

    __slots__ = ("data", "size", "pos", "what", "little", "_e")

    def __init__(self, data: bytes | bytearray | memoryview, what: str) -> None:
        try:
            self.size = memoryview(data).nbytes
            kind = bytes(data[0:2])
        except TypeError:
            raise ValueError(f"{what}: expected bytes, got {type(data).__name__}") from None
        self.data, self.what, self.pos = data, what, _HEADER_SIZE
        if self.size < _HEADER_SIZE:
            raise ValueError(f"{what}: {self.size} bytes, shorter than the 4-byte CDR encapsulation header")
        if kind == _LE_ID:
            self.little, self._e = True, "<"
        elif kind == _BE_ID:
            self.little, self._e = False, ">"
        else:
            raise ValueError(f"{what}: encapsulation {bytes(data[0:4]).hex(' ')} is not plain CDR "
                             "(00 01 little-endian or 00 00 big-endian)")

    def _truncated(self, pos: int, nbytes: int, field: str, index: int | None) -> ValueError:
        name = field if index is None else f"{field}[{index}]"
        return ValueError(f"{self.what}: truncated: {name} needs {nbytes} bytes at offset {pos}, "
                          f"the message has {self.size}")

    def unpack(self, fmt: str, align: int, field: str, index: int | None = None) -> tuple:
        pos = self.pos + (-(self.pos - _HEADER_SIZE) % align)
        packer = _STRUCTS[self._e, fmt]
        if pos + packer.size > self.size:
            raise self._truncated(pos, packer.size, field, index)
        self.pos = pos + packer.size
        return packer.unpack_from(self.data, pos)

    def string(self, field: str, index: int | None = None) -> str:
        (length,) = self.unpack("I", 4, field, index)
        pos = self.pos
        if pos + length > self.size:
            raise self._truncated(pos, length, field, index)
        self.pos = pos + length
        # As Fast-CDR reads it: the length counts a terminating NUL, which is dropped.
        if length and self.data[pos + length - 1] == 0:
            length -= 1
        try:
            return str(self.data[pos:pos + length], "utf-8")
        except UnicodeDecodeError as exc:
            name = field if index is None else f"{field}[{index}]"
            raise ValueError(f"{self.what}: {name} is not UTF-8 ({exc})") from None

    def strings(self, field: str) -> tuple[str, ...]:
        (count,) = self.unpack("I", 4, field)
        # Each string takes at least its 4-byte length: reject absurd counts before looping.
        if self.pos + 4 * count > self.size:
            raise self._truncated(self.pos, 4 * count, f"{field} ({count} strings)", None)
        return tuple([self.string(field, i) for i in range(count)])

    def doubles(self, field: str) -> np.ndarray:
        (count,) = self.unpack("I", 4, field)
        if not count:
            return _EMPTY
        pos = self.pos + (-(self.pos - _HEADER_SIZE) % 8)
        if pos + 8 * count > self.size:
            raise self._truncated(pos, 8 * count, f"{field} ({count} float64)", None)
        self.pos = pos + 8 * count
        if self.little:
            return np.frombuffer(self.data, dtype=_F8, count=count, offset=pos)
        array = np.frombuffer(self.data, dtype=">f8", count=count, offset=pos).astype(np.float64)
        array.flags.writeable = False
        return array


def decode_joint_state(data: bytes) -> JointStateFields:
    """Fields of a serialized sensor_msgs/msg/JointState of any layout (the general path)."""
    r = _Reader(data, "JointState")
    sec, nanosec = r.unpack("iI", 4, "header.stamp")
    frame_id = r.string("header.frame_id")
    name = r.strings("name")
    return JointStateFields(sec, nanosec, frame_id, name,
                            r.doubles("position"), r.doubles("velocity"), r.doubles("effort"))


def decode_joint_torque_command(data: bytes) -> JointTorqueCommandFields:
    """Fields of a serialized msg_defs/msg/JointTorqueCommand of any effort length (the general path)."""
    r = _Reader(data, "JointTorqueCommand")
    sec, nanosec = r.unpack("iI", 4, "header.stamp")
    frame_id = r.string("header.frame_id")
    (seq,) = r.unpack("Q", 8, "seq")
    return JointTorqueCommandFields(sec, nanosec, frame_id, seq, r.doubles("effort"))


def decode_clock(data: bytes) -> tuple[int, int]:
    """(sec, nanosec) of a serialized rosgraph_msgs/msg/Clock."""
    return _Reader(data, "Clock").unpack("iI", 4, "clock")


def _segments_equal(data: bytes | bytearray | memoryview, segments: tuple[tuple[int, int, bytes], ...]) -> bool:
    return all(data[a:b] == expected for a, b, expected in segments)


class JointStateDecoder:
    """JointState decoder with a fast path for the layout it saw last.

    The first message (and any whose names, frame_id or array lengths differ from the last
    one's) goes through :func:`decode_joint_state`; when name, position, velocity and effort
    all have n > 0 entries, its layout is kept, and later messages of that layout are read at
    fixed offsets after a check that the constant bytes (frame_id, names, counts) match.
    ``fast_path_hits`` counts the messages read that way. Results are those of
    :func:`decode_joint_state` either way. One decoder per subscription (not for sharing
    between threads).
    """

    __slots__ = ("fast_path_hits", "_layout")

    def __init__(self) -> None:
        self.fast_path_hits = 0
        self._layout: _JointStateLayout | None = None

    def decode(self, data: bytes) -> JointStateFields:
        layout = self._layout
        if (layout is not None and len(data) >= layout.end and data[0:2] == _LE_ID
                and data[layout.velocity_count:layout.velocity_count + 4] == layout.count
                and data[layout.effort_count:layout.effort_count + 4] == layout.count
                and (data[12:layout.data_start] == layout.prefix
                     or _segments_equal(data, layout.prefix_segments))):
            self.fast_path_hits += 1
            sec, nanosec = _STAMP.unpack_from(data, 4)
            arrays = np.ndarray((3, layout.n), dtype=_F8, buffer=data, offset=layout.data_start,
                                strides=(layout.stride, 8))
            return JointStateFields(sec, nanosec, layout.frame_id, layout.names, arrays[0], arrays[1], arrays[2])
        fields = decode_joint_state(data)
        n = len(fields.name)
        if n and data[0:2] == _LE_ID and len(fields.position) == len(fields.velocity) == len(fields.effort) == n:
            if layout is None or layout.names != fields.name or layout.frame_id != fields.frame_id:
                self._layout = _JointStateLayout(fields.name, fields.frame_id)
        return fields


class JointTorqueCommandDecoder:
    """JointTorqueCommand decoder with a fast path for the (frame_id, effort length) it saw last.

    Like :class:`JointStateDecoder`: the general decoder learns the layout, later messages of
    that layout are read at fixed offsets; ``fast_path_hits`` counts them.
    """

    __slots__ = ("fast_path_hits", "_key", "_prefix", "_segments", "_seq", "_count", "_data", "_end", "_n",
                 "_frame_id")

    def __init__(self) -> None:
        self.fast_path_hits = 0
        self._key: tuple[str, int] | None = None

    def _learn(self, frame_id: str, n: int) -> None:
        w = _Writer()
        w.stamp(0, 0)
        w.string(frame_id, "frame_id")
        w.align(8)
        head = CDR_LE_HEADER + w.getvalue()
        self._key, self._frame_id, self._n = (frame_id, n), frame_id, n
        self._prefix = head[12:]
        self._segments = _segments(12, len(head), w.pads, head, _HEADER_SIZE)
        self._seq = len(head)
        self._count = _U32.pack(n)
        self._data = self._seq + 16
        self._end = self._data + 8 * n

    def decode(self, data: bytes) -> JointTorqueCommandFields:
        if (self._key is not None and len(data) >= self._end and data[0:2] == _LE_ID
                and data[self._seq + 8:self._seq + 12] == self._count
                and (data[12:self._seq] == self._prefix or _segments_equal(data, self._segments))):
            self.fast_path_hits += 1
            sec, nanosec = _STAMP.unpack_from(data, 4)
            (seq,) = _U64.unpack_from(data, self._seq)
            effort = np.frombuffer(data, dtype=_F8, count=self._n, offset=self._data)
            return JointTorqueCommandFields(sec, nanosec, self._frame_id, seq, effort)
        fields = decode_joint_torque_command(data)
        n = len(fields.effort)
        if n and data[0:2] == _LE_ID and self._key != (fields.frame_id, n):
            self._learn(fields.frame_id, n)
        return fields
