"""Reading rosbag2 bags without ROS: bag information, and topics as numpy arrays.

Works on a machine with no ROS installed (numpy, PyYAML, and ``rosbags`` only as the generic
fallback). Three layers:

- **Bag information** (:func:`bag_info`): what ``ros2 bag info`` prints — files, size, storage,
  duration, start and end, message count, and per topic its type, count, serialization format and
  offered QoS — read from ``metadata.yaml`` (any metadata version, 1-9) for a bag directory, or
  from the MCAP summary section (Statistics, Channels, Schemas) and the in-file ``rosbag2``
  metadata record for a single ``.mcap`` file.
- **Raw messages** (:func:`read_raw_topics`): the serialized (CDR) bytes and log times of some
  topics, with the message definition the bag embeds. MCAP files are parsed here in one pass
  over the data section (chunks uncompressed, zstd or lz4; chunk CRCs checked); other storages
  (sqlite3, compressed files) go through ``rosbags.rosbag2.Reader``.
- **Decoding**: ``sensor_msgs/msg/JointState`` (:func:`decode_joint_states`) and
  ``std_msgs/msg/Float64MultiArray`` (:func:`decode_float64_arrays`) have a fast path: the
  layout of one message is parsed, then every message with the same layout (same length, same
  names, same array sizes — compared on all bytes except padding, which rclpy leaves
  uninitialised) is decoded at once with numpy views over the raw bytes. Messages with another
  layout seed a new layout; a message the fast parser cannot read goes to ``rosbags``'
  ``deserialize_cdr`` with the embedded schema (:func:`decode_messages`, also the decoder for
  every other type). ``test/test_bag.py`` checks the fast path against ``rosbags`` field by field.

Times are integer nanoseconds (STYLE.md 13). Joints are mapped by name (DESIGN.md section 4).
Errors derive from :class:`BagReadError` (a :class:`~tde_control.errors.TdeControlError` and a
``ValueError``); each names the path and what is wrong, in one line.

Examples
--------
>>> from tde_control.bag import bag_info, read_joint_states      # doctest: +SKIP
>>> info = bag_info("runs/demo")                                 # doctest: +SKIP
>>> states = read_joint_states("runs/demo")                      # doctest: +SKIP
>>> states.joint("joint1").position.shape                        # doctest: +SKIP
(20001,)
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml
from numpy.typing import NDArray

from tde_control.errors import TdeControlError

__all__ = [
    "INFINITE_NS",
    "ArraySeries",
    "BagInfo",
    "BagReadError",
    "JointSeries",
    "JointTrace",
    "MessageDecodeError",
    "NotABagError",
    "RawTopic",
    "TopicInfo",
    "TopicNotFoundError",
    "TruncatedBagError",
    "UnknownSchemaError",
    "align_by_stamp",
    "bag_info",
    "decode_float64_arrays",
    "decode_joint_states",
    "decode_messages",
    "first_of_each_stamp",
    "format_bag_info",
    "read_custom_data",
    "read_float64_arrays",
    "read_joint_states",
    "read_raw_topics",
    "write_loop_bag",
]

INFINITE_NS = 2**63 - 1
"""``RMW_DURATION_INFINITE`` in ns; also the ``starting_time`` rosbag2 gives an empty bag."""

JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"


# --------------------------------------------------------------------------------------------
# Errors


class BagReadError(TdeControlError, ValueError):
    """The path is not a readable bag, or a topic is missing or malformed."""


class NotABagError(BagReadError):
    """The path does not exist, or is neither a rosbag2 directory nor an MCAP file."""


class TruncatedBagError(BagReadError):
    """An MCAP file ends inside a record or without its footer (a recording never closed)."""


class UnknownSchemaError(BagReadError):
    """A topic's type has no usable message definition, or is not the type expected."""


class MessageDecodeError(BagReadError):
    """The bytes of a message do not match its type."""


class TopicNotFoundError(BagReadError, LookupError):
    """The bag has no such topic (the message lists the topics it has)."""


# --------------------------------------------------------------------------------------------
# Bag information


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag, as ``ros2 bag info`` lists it.

    ``offered_qos_profiles`` are normalised to metadata version 9: policies by rmw name
    (``keep_last``, ``reliable``, ...), durations in integer ns (0 = default / unspecified,
    :data:`INFINITE_NS` = infinite), whatever version the bag was written with.
    """

    name: str
    type: str
    message_count: int
    serialization_format: str
    offered_qos_profiles: tuple[dict[str, Any], ...] = ()
    type_description_hash: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "type": self.type,
            "message_count": self.message_count,
            "serialization_format": self.serialization_format,
            "offered_qos_profiles": [dict(p) for p in self.offered_qos_profiles],
            "type_description_hash": self.type_description_hash,
        }


@dataclass(frozen=True)
class BagInfo:
    """What :func:`bag_info` found; times in integer ns since the epoch.

    ``start_ns``/``end_ns`` are ``None`` for a bag without messages. ``source`` says where the
    figures come from: ``metadata.yaml`` or ``mcap summary``.
    """

    path: Path
    files: tuple[str, ...]
    size_bytes: int
    storage_identifier: str
    metadata_version: int | None
    ros_distro: str
    start_ns: int | None
    end_ns: int | None
    duration_ns: int
    message_count: int
    topics: tuple[TopicInfo, ...]
    custom_data: dict[str, str] = field(default_factory=dict)
    compression_format: str = ""
    compression_mode: str = ""
    source: str = "metadata.yaml"

    def topic(self, name: str) -> TopicInfo:
        """The topic called ``name`` (TopicNotFoundError lists the others)."""
        for t in self.topics:
            if t.name == name:
                return t
        raise TopicNotFoundError(
            f"{self.path}: no topic {name!r}; topics: {', '.join(t.name for t in self.topics)}"
        )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (``tde bag info --json``)."""
        return {
            "path": str(self.path),
            "files": list(self.files),
            "size_bytes": self.size_bytes,
            "storage_identifier": self.storage_identifier,
            "metadata_version": self.metadata_version,
            "ros_distro": self.ros_distro,
            "duration_ns": self.duration_ns,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "message_count": self.message_count,
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "custom_data": dict(self.custom_data),
            "source": self.source,
            "topics": [t.to_dict() for t in self.topics],
        }


# rmw enum values (rmw/types.h), used as integers by rosbag2 metadata versions <= 8.
_QOS_ENUMS = {
    "history": ("system_default", "keep_last", "keep_all", "unknown"),
    "reliability": ("system_default", "reliable", "best_effort", "unknown", "best_available"),
    "durability": ("system_default", "transient_local", "volatile", "unknown", "best_available"),
    "liveliness": (
        "system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown",
        "best_available",
    ),
}  # fmt: skip
# The "infinite" durations of Foxy-era rmw implementations; rosbag2 maps them to infinite.
_FOXY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF), (9223372036, 854775807)}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


def _qos_duration_ns(node: Any) -> int:
    if not isinstance(node, Mapping):
        return 0
    sec, nsec = int(node.get("sec", 0)), int(node.get("nsec", 0))
    if (sec, nsec) in _FOXY_INFINITE:
        return INFINITE_NS
    return min(sec * 1_000_000_000 + nsec, INFINITE_NS)


def _normalise_qos(profile: Any) -> dict[str, Any]:
    if not isinstance(profile, Mapping):
        return {}
    out: dict[str, Any] = {}
    for key in ("history", "depth", "reliability", "durability"):
        out[key] = profile.get(key)
    out["liveliness"] = profile.get("liveliness")
    for key, names in _QOS_ENUMS.items():
        value = out.get(key)
        if isinstance(value, int) and not isinstance(value, bool):
            out[key] = names[value] if 0 <= value < len(names) else f"unknown({value})"
        elif value is None:
            out[key] = "unknown"
        else:
            out[key] = str(value)
    out["depth"] = int(out["depth"] or 0)
    for key in _DURATIONS:
        out[f"{key}_ns"] = _qos_duration_ns(profile.get(key))
    out["avoid_ros_namespace_conventions"] = bool(
        profile.get("avoid_ros_namespace_conventions", False)
    )
    return out


def _parse_qos_profiles(value: Any) -> tuple[dict[str, Any], ...]:
    """``offered_qos_profiles``: a YAML sequence (v9) or a YAML string of one (v <= 8)."""
    if isinstance(value, str):
        if not value.strip():
            return ()
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError:
            return ()
    if not isinstance(value, list):
        return ()
    return tuple(_normalise_qos(p) for p in value)


def _format_qos(profile: Mapping[str, Any]) -> str:
    history = profile.get("history", "unknown")
    if history == "keep_last":
        history = f"keep_last({profile.get('depth', 0)})"
    elif history in ("unknown", "system_default"):
        history = f"history {history}"
    parts = [str(profile.get("reliability")), str(profile.get("durability")), str(history)]
    for key in _DURATIONS:
        ns = profile.get(f"{key}_ns", 0)
        if ns and ns != INFINITE_NS:
            parts.append(f"{key} {ns / 1e9:g} s")
    if profile.get("liveliness") not in ("automatic", "system_default", "unknown"):
        parts.append(f"liveliness {profile.get('liveliness')}")
    return ", ".join(parts)


def _format_size(n: int) -> str:
    """rosbag2's ``format_file_size``: B, KiB, MiB, ... with one decimal above bytes."""
    size, units, i = float(n), ("B", "KiB", "MiB", "GiB", "TiB"), 0
    while size >= 1024 and i < 4:
        size /= 1024
        i += 1
    return f"{size:.0f} {units[i]}" if i == 0 else f"{size:.1f} {units[i]}"


def _format_time(ns: int | None) -> str:
    if ns is None:
        return "n/a (no messages)"
    sec, frac = divmod(ns, 1_000_000_000)
    date = datetime.fromtimestamp(sec, UTC).strftime("%b %e %Y %H:%M:%S")
    return f"{date}.{frac:09d} UTC ({sec}.{frac:09d})"


def format_bag_info(info: BagInfo) -> str:
    """The text of ``tde bag info``: ``ros2 bag info``'s fields, plus per-topic QoS."""
    pad = " " * 19
    lines = [
        f"Files:             {(chr(10) + pad).join(info.files) if info.files else ''}",
        f"Bag size:          {_format_size(info.size_bytes)}",
        f"Storage id:        {info.storage_identifier}",
        f"ROS Distro:        {info.ros_distro or 'unknown'}",
        f"Metadata version:  {info.metadata_version if info.metadata_version else 'n/a'}"
        f" (from {info.source})",
        f"Duration:          {info.duration_ns // 1_000_000_000}."
        f"{info.duration_ns % 1_000_000_000:09d}s",
        f"Start:             {_format_time(info.start_ns)}",
        f"End:               {_format_time(info.end_ns)}",
        f"Messages:          {info.message_count}",
    ]
    if info.compression_format or info.compression_mode:
        lines.append(f"Compression:       {info.compression_format} ({info.compression_mode})")
    first = True
    for t in info.topics:
        head = "Topic information: " if first else pad
        first = False
        lines.append(
            f"{head}Topic: {t.name} | Type: {t.type} | Count: {t.message_count} | "
            f"Serialization Format: {t.serialization_format}"
        )
        qos = "; ".join(_format_qos(p) for p in t.offered_qos_profiles) or "not recorded"
        lines.append(f"{pad}  QoS: {qos}")
    if first:
        lines.append("Topic information: ")
    if info.custom_data:
        lines.append("Custom data:       " + f"\n{pad}".join(
            f"{k}: {v}" for k, v in sorted(info.custom_data.items())
        ))  # fmt: skip
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# MCAP parsing (https://mcap.dev/spec): just what a rosbag2 reader needs

_MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_METADATA, _OP_METADATA_INDEX, _OP_STATISTICS, _OP_DATA_END = 12, 13, 11, 15
_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")
_CHUNK = struct.Struct("<QQQI")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_STATS = struct.Struct("<QHIIIIQQ")
_FOOTER = struct.Struct("<QQI")


class _Schema(NamedTuple):
    name: str
    encoding: str
    data: bytes


class _Channel(NamedTuple):
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


def _str(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise struct.error("string beyond the end of its record")
    return bytes(buf[pos + 4 : end]).decode("utf-8", "replace"), end


def _map(buf: bytes | memoryview, pos: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    end = pos + n
    out = {}
    while pos < end:
        key, pos = _str(buf, pos)
        value, pos = _str(buf, pos)
        out[key] = value
    return out, end


def _parse_schema(buf: bytes, body: int) -> tuple[int, _Schema]:
    (sid,) = _U16.unpack_from(buf, body)
    name, pos = _str(buf, body + 2)
    encoding, pos = _str(buf, pos)
    (n,) = _U32.unpack_from(buf, pos)
    return sid, _Schema(name, encoding, bytes(buf[pos + 4 : pos + 4 + n]))


def _parse_channel(buf: bytes, body: int) -> _Channel:
    cid, sid = struct.unpack_from("<HH", buf, body)
    topic, pos = _str(buf, body + 4)
    encoding, pos = _str(buf, pos)
    metadata, _ = _map(buf, pos)
    return _Channel(cid, sid, topic, encoding, metadata)


def _decompress(path: Path, compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    try:
        if compression == "zstd":
            try:
                import zstandard
            except ImportError:  # rosbags' own dependency
                from backports import zstd

                return zstd.decompress(data)
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        if compression == "lz4":
            import lz4.frame

            return lz4.frame.decompress(data)
    except ImportError as err:
        raise BagReadError(
            f"{path}: chunks are {compression}-compressed and the Python package for it is "
            f"not installed ({err.name})"
        ) from err
    except Exception as err:  # the decompressors raise their own error types
        raise BagReadError(f"{path}: a {compression} chunk does not decompress ({err})") from err
    raise BagReadError(f"{path}: unknown chunk compression {compression!r}")


class _McapFile:
    """One MCAP file held in memory; records parsed on demand."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self.data = path.read_bytes()
        except OSError as err:
            raise NotABagError(f"{path}: cannot read ({err.strerror or err})") from err
        if not self.data.startswith(_MAGIC):
            raise NotABagError(f"{path}: not an MCAP file (no MCAP magic at the start)")
        self.complete = len(self.data) >= 2 * len(_MAGIC) + 29 and self.data.endswith(_MAGIC)
        self.schemas: dict[int, _Schema] = {}
        self.channels: dict[int, _Channel] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.profile = ""

    def check_complete(self) -> None:
        if not self.complete:
            raise TruncatedBagError(
                f"{self.path}: truncated MCAP file ({len(self.data)} bytes, no footer): the "
                "recording was not closed; its complete chunks can still be read "
                "(allow_truncated=True, --allow-truncated)"
            )

    # -- summary section ------------------------------------------------------------------

    def summary(self) -> tuple[dict[str, Any] | None, bool]:
        """Statistics of the summary section (or None) and whether the summary had channels."""
        self.check_complete()
        data = self.data
        foot = len(data) - len(_MAGIC) - (1 + 8 + _FOOTER.size)
        op, _ = _RECORD.unpack_from(data, foot)
        if op != _OP_FOOTER:
            raise TruncatedBagError(f"{self.path}: damaged MCAP file (no footer record)")
        summary_start, _, _ = _FOOTER.unpack_from(data, foot + 9)
        self._header()
        stats = None
        if summary_start == 0:
            return None, False
        pos = summary_start
        try:
            while pos < foot:
                op, length = _RECORD.unpack_from(data, pos)
                body = pos + 9
                if op == _OP_SCHEMA:
                    sid, schema = _parse_schema(data, body)
                    self.schemas[sid] = schema
                elif op == _OP_CHANNEL:
                    ch = _parse_channel(data, body)
                    self.channels[ch.id] = ch
                elif op == _OP_STATISTICS:
                    stats = self._statistics(body)
                elif op == _OP_METADATA_INDEX:
                    offset, _length = struct.unpack_from("<QQ", data, body)
                    name, _ = _str(data, body + 16)
                    if name == "rosbag2":
                        self._metadata_record(offset)
                pos = body + length
        except struct.error as err:
            raise BagReadError(f"{self.path}: damaged MCAP summary section ({err})") from err
        return stats, bool(self.channels)

    def _header(self) -> None:
        op, _ = _RECORD.unpack_from(self.data, len(_MAGIC))
        if op != _OP_HEADER:
            raise NotABagError(f"{self.path}: not an MCAP file (no header record)")
        self.profile, _ = _str(self.data, len(_MAGIC) + 9)

    def _statistics(self, body: int) -> dict[str, Any]:
        count, _, _, _, _, _, start, end = _STATS.unpack_from(self.data, body)
        pos = body + _STATS.size
        (n,) = _U32.unpack_from(self.data, pos)
        counts = {}
        for off in range(pos + 4, pos + 4 + n, 10):
            cid, c = struct.unpack_from("<HQ", self.data, off)
            counts[cid] = c
        return {"message_count": count, "start": start, "end": end, "channel_counts": counts}

    def _metadata_record(self, offset: int) -> None:
        op, _ = _RECORD.unpack_from(self.data, offset)
        if op == _OP_METADATA:
            name, pos = _str(self.data, offset + 9)
            self.metadata[name], _ = _map(self.data, pos)

    # -- data section ---------------------------------------------------------------------

    def scan(
        self, topics: Iterable[str] | None, allow_truncated: bool = False, keep_data: bool = True
    ) -> dict[int, tuple[list[int], list[bytes]]]:
        """One pass over the data section: schemas, channels, metadata records, and the log
        times and (``keep_data``) bytes of the messages of ``topics`` (all topics if None), by
        channel id."""
        if not allow_truncated:
            self.check_complete()
        self._header()
        wanted = None if topics is None else set(topics)
        out: dict[int, tuple[list[int], list[bytes]]] = {}
        self._out, self._wanted, self._keep = out, wanted, keep_data
        try:
            self._scan(self.data, len(_MAGIC), len(self.data), top=True)
        except struct.error as err:
            if not allow_truncated:
                raise TruncatedBagError(f"{self.path}: damaged MCAP data section ({err})") from err
        return out

    def _scan(self, buf: bytes, pos: int, end: int, top: bool) -> None:
        unpack, munpack = _RECORD.unpack_from, _MESSAGE.unpack_from
        out, wanted, keep = self._out, self._wanted, self._keep
        while pos + 9 <= end:
            op, length = unpack(buf, pos)
            body = pos + 9
            nxt = body + length
            if nxt > end:
                if top:
                    return  # truncated: the last record is incomplete
                raise struct.error(f"record at byte {pos} runs past the end of its chunk")
            if op == _OP_MESSAGE:
                cid, _, log_time, _ = munpack(buf, body)
                slot = out.get(cid)
                if slot is None:
                    ch = self.channels.get(cid)
                    if ch is None or (wanted is not None and ch.topic not in wanted):
                        pos = nxt
                        continue
                    slot = out[cid] = ([], [])
                slot[0].append(log_time)
                if keep:
                    slot[1].append(buf[body + 22 : nxt])
                pos = nxt
                continue
            elif op == _OP_CHUNK:
                self._chunk(buf, body, nxt)
            elif op == _OP_SCHEMA:
                sid, schema = _parse_schema(buf, body)
                self.schemas[sid] = schema
            elif op == _OP_CHANNEL:
                ch = _parse_channel(buf, body)
                self.channels[ch.id] = ch
            elif op == _OP_METADATA:
                name, mpos = _str(buf, body)
                self.metadata[name], _ = _map(buf, mpos)
            elif op == _OP_DATA_END and top:
                return
            pos = nxt

    def _chunk(self, buf: bytes, body: int, end: int) -> None:
        _, _, size, crc = _CHUNK.unpack_from(buf, body)
        compression, pos = _str(buf, body + _CHUNK.size)
        (n,) = _U64.unpack_from(buf, pos)
        records = buf[pos + 8 : pos + 8 + n]
        if pos + 8 + n > end:
            raise struct.error("chunk records run past the end of the chunk")
        records = _decompress(self.path, compression, records, size)
        if crc and zlib.crc32(records) != crc:
            raise BagReadError(f"{self.path}: chunk at byte {body - 9} fails its CRC check")
        self._scan(records, 0, len(records), top=False)


# --------------------------------------------------------------------------------------------
# Bag layout: directory with metadata.yaml, or a lone .mcap file


@dataclass
class _Bag:
    root: Path
    files: list[Path]
    metadata: dict[str, Any] | None
    storage: str


def _load_metadata(path: Path) -> dict[str, Any]:
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as err:
        raise NotABagError(f"{path}: cannot read ({err.strerror or err})") from err
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise NotABagError(f"{path}: not a rosbag2 metadata file (invalid YAML)") from err
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise NotABagError(f"{path}: not a rosbag2 metadata file (no rosbag2_bagfile_information)")
    return info


def _resolve(bag: str | Path) -> _Bag:
    path = Path(bag)
    if not path.exists():
        raise NotABagError(f"{path}: no such file or directory")
    if path.is_file() and path.name == "metadata.yaml":
        path = path.parent
    if path.is_dir():
        meta_path = path / "metadata.yaml"
        if meta_path.is_file():
            meta = _load_metadata(meta_path)
            rel = meta.get("relative_file_paths") or [
                f.get("path") for f in meta.get("files") or [] if isinstance(f, dict)
            ]
            files = [path / str(r) for r in rel if r]
            storage = str(meta.get("storage_identifier", ""))
            return _Bag(path, files, meta, storage or _storage_of(files))
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise NotABagError(f"{path}: not a bag (no metadata.yaml and no .mcap file)")
        return _Bag(path, files, None, "mcap")
    if path.suffix != ".mcap":
        with open(path, "rb") as f:
            magic = f.read(len(_MAGIC))
        if magic != _MAGIC:
            raise NotABagError(f"{path}: not a bag (neither a bag directory nor an MCAP file)")
    return _Bag(path, [path], None, "mcap")


def _storage_of(files: Sequence[Path]) -> str:
    return "mcap" if files and all(f.suffix == ".mcap" for f in files) else "sqlite3"


def _is_plain_mcap(b: _Bag) -> bool:
    """MCAP files this module parses itself (chunk compression included); rosbag2's file and
    per-message compression go through rosbags."""
    mode = str((b.metadata or {}).get("compression_mode") or "").lower()
    return (
        b.storage == "mcap" and mode in ("", "none") and all(f.suffix == ".mcap" for f in b.files)
    )


def _mcap_complete(path: Path) -> bool:
    """Whether an MCAP file ends with its footer and closing magic (reads 8 + 8 bytes)."""
    try:
        with open(path, "rb") as f:
            head = f.read(len(_MAGIC))
            f.seek(0, 2)
            size = f.tell()
            f.seek(max(0, size - len(_MAGIC)))
            tail = f.read(len(_MAGIC))
    except OSError as err:
        raise NotABagError(f"{path}: cannot read ({err.strerror or err})") from err
    if head != _MAGIC:
        raise NotABagError(f"{path}: not an MCAP file (no MCAP magic at the start)")
    return size >= 2 * len(_MAGIC) + 29 and tail == _MAGIC


def bag_info(bag: str | Path, *, allow_truncated: bool = False) -> BagInfo:
    """Information about a bag: a directory (``metadata.yaml``), or a single ``.mcap`` file.

    For a directory, the figures are those of ``metadata.yaml`` (any metadata version) — as
    ``ros2 bag info`` prints them — and every storage file it lists must exist and, for MCAP,
    be complete. A directory without ``metadata.yaml`` (a recording killed before closing) and a
    lone ``.mcap`` file are read from the MCAP summary section. A truncated MCAP file is an
    error unless ``allow_truncated``: then its complete chunks are counted.

    Raises
    ------
    NotABagError, TruncatedBagError, UnknownSchemaError, BagReadError
    """
    b = _resolve(bag)
    for f in b.files:
        if not f.is_file():
            raise BagReadError(
                f"{b.root}: storage file {f.name} listed in metadata.yaml is missing"
            )
    truncated = [f for f in b.files if f.suffix == ".mcap" and not _mcap_complete(f)]
    if truncated and not allow_truncated:
        _McapFile(truncated[0]).check_complete()
    if b.metadata is not None and not truncated:
        return _info_from_metadata(b)
    return _info_from_mcap(b)


def _info_from_metadata(b: _Bag) -> BagInfo:
    meta = b.metadata or {}
    try:
        count = int(meta.get("message_count", 0))
        start = int((meta.get("starting_time") or {}).get("nanoseconds_since_epoch", 0))
        duration = int((meta.get("duration") or {}).get("nanoseconds", 0))
        topics = []
        for entry in meta.get("topics_with_message_count") or []:
            tm = entry["topic_metadata"]
            topics.append(
                TopicInfo(
                    name=str(tm["name"]),
                    type=str(tm["type"]),
                    message_count=int(entry.get("message_count", 0)),
                    serialization_format=str(tm.get("serialization_format", "")),
                    offered_qos_profiles=_parse_qos_profiles(tm.get("offered_qos_profiles")),
                    type_description_hash=str(tm.get("type_description_hash") or ""),
                )
            )
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise NotABagError(
            f"{b.root / 'metadata.yaml'}: malformed rosbag2 metadata ({type(err).__name__}: {err})"
        ) from err
    empty = count == 0 or start == INFINITE_NS
    custom = meta.get("custom_data") or {}
    return BagInfo(
        path=b.root,
        files=tuple(f.name for f in b.files),
        size_bytes=sum(f.stat().st_size for f in b.files),
        storage_identifier=str(meta.get("storage_identifier", b.storage)),
        metadata_version=int(meta["version"]) if "version" in meta else None,
        ros_distro=str(meta.get("ros_distro") or "unknown"),
        start_ns=None if empty else start,
        end_ns=None if empty else start + duration,
        duration_ns=0 if empty else duration,
        message_count=count,
        topics=tuple(topics),
        custom_data={str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {},
        compression_format=str(meta.get("compression_format") or ""),
        compression_mode=str(meta.get("compression_mode") or ""),
        source="metadata.yaml",
    )


def _rosbag2_record(f: _McapFile) -> dict[str, Any]:
    record = f.metadata.get("rosbag2", {})
    text = record.get("serialized_metadata")
    if not text:
        return {}
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError:
        return {}
    return doc if isinstance(doc, dict) else {}


def _info_from_mcap(b: _Bag) -> BagInfo:
    if not _is_plain_mcap(b):
        raise NotABagError(f"{b.root}: not a bag (no metadata.yaml)")
    counts: dict[str, int] = {}
    topics: dict[str, TopicInfo] = {}
    start, end, total = None, None, 0
    record: dict[str, Any] = {}
    source = "mcap summary"
    for path in b.files:
        f = _McapFile(path)
        stats, has_channels = f.summary() if f.complete else (None, False)
        if not f.complete:
            source = "mcap data section (truncated file)"
        if stats is None or not has_channels:
            # No usable summary: count the messages of the data section.
            found = f.scan(topics=None, allow_truncated=True, keep_data=False)
            stats = {
                "message_count": sum(len(v[0]) for v in found.values()),
                "channel_counts": {cid: len(v[0]) for cid, v in found.items()},
                "start": min((min(v[0]) for v in found.values() if v[0]), default=None),
                "end": max((max(v[0]) for v in found.values() if v[0]), default=None),
            }
        if f.profile not in ("ros2", ""):
            raise NotABagError(f"{path}: not a rosbag2 bag (MCAP profile {f.profile!r})")
        record = _rosbag2_record(f) or record
        for ch in f.channels.values():
            schema = f.schemas.get(ch.schema_id)
            if schema is None:
                raise UnknownSchemaError(
                    f"{path}: channel {ch.topic} refers to schema id {ch.schema_id}, which the "
                    "file does not contain (unknown message type)"
                )
            counts[ch.topic] = counts.get(ch.topic, 0) + stats["channel_counts"].get(ch.id, 0)
            if ch.topic not in topics:
                topics[ch.topic] = TopicInfo(
                    name=ch.topic,
                    type=schema.name,
                    message_count=0,
                    serialization_format=ch.message_encoding,
                    offered_qos_profiles=_parse_qos_profiles(
                        ch.metadata.get("offered_qos_profiles", "")
                    ),
                    type_description_hash=ch.metadata.get("topic_type_hash", ""),
                )
        total += int(stats["message_count"])
        if stats["message_count"]:
            s, e = stats["start"], stats["end"]
            start = s if start is None else min(start, s)
            end = e if end is None else max(end, e)
    custom = record.get("custom_data") or {}
    return BagInfo(
        path=b.root,
        files=tuple(f.name for f in b.files),
        size_bytes=sum(f.stat().st_size for f in b.files),
        storage_identifier="mcap",
        metadata_version=int(record["version"]) if "version" in record else None,
        ros_distro=str(record.get("ros_distro") or "unknown"),
        start_ns=start,
        end_ns=end,
        duration_ns=(end - start) if start is not None and end is not None else 0,
        message_count=total,
        topics=tuple(
            TopicInfo(
                t.name,
                t.type,
                counts[t.name],
                t.serialization_format,
                t.offered_qos_profiles,
                t.type_description_hash,
            )
            for t in topics.values()
        ),
        custom_data={str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {},
        source=source,
    )


def read_custom_data(bag: str | Path) -> dict[str, str]:
    """The rosbag2 ``custom_data`` map of a bag (empty if absent).

    From ``metadata.yaml`` for a bag directory, else from the last ``rosbag2`` metadata record
    inside the MCAP file (which rosbag2 and our recorder write at close).
    """
    b = _resolve(bag)
    if b.metadata is not None:
        custom = b.metadata.get("custom_data") or {}
    elif _is_plain_mcap(b):
        f = _McapFile(b.files[0])
        if f.complete:
            f.summary()
            if "rosbag2" not in f.metadata:
                f.scan(topics=())
        else:
            f.scan(topics=(), allow_truncated=True)
        custom = _rosbag2_record(f).get("custom_data") or {}
    else:
        custom = {}
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}


# --------------------------------------------------------------------------------------------
# Raw messages


@dataclass(frozen=True)
class RawTopic:
    """The serialized messages of one topic, in log-time order.

    ``schema_encoding``/``schema`` are the message definition embedded in the bag (``ros2msg``
    or ``ros2idl`` text; empty when the bag has none).
    """

    topic: str
    type: str
    serialization_format: str
    log_time_ns: NDArray[np.int64]
    data: list[bytes]
    schema_encoding: str = ""
    schema: str = ""
    source: str = ""

    def __len__(self) -> int:
        return len(self.data)


def read_raw_topics(
    bag: str | Path, topics: Sequence[str], *, allow_truncated: bool = False
) -> dict[str, RawTopic]:
    """The raw messages of ``topics`` (one pass over the bag), keyed by topic name.

    Raises
    ------
    TopicNotFoundError
        A topic is not in the bag (the message lists those that are).
    NotABagError, TruncatedBagError, BagReadError
        The path is not a bag, an MCAP file is truncated (unless ``allow_truncated``: then the
        complete part is read), or the file is damaged.
    """
    b = _resolve(bag)
    if _is_plain_mcap(b):
        found, known = _read_mcap(b, topics, allow_truncated)
    else:
        found, known = _read_rosbags(b, topics)
    missing = [t for t in topics if t not in found]
    if missing:
        raise TopicNotFoundError(
            f"{b.root}: no topic {missing[0]!r}; topics: {', '.join(sorted(known)) or 'none'}"
        )
    return found


def _read_mcap(
    b: _Bag, topics: Sequence[str], allow_truncated: bool
) -> tuple[dict[str, RawTopic], set[str]]:
    times: dict[str, list[int]] = {t: [] for t in topics}
    datas: dict[str, list[bytes]] = {t: [] for t in topics}
    meta: dict[str, tuple[str, str, str, str]] = {}
    known: set[str] = set()
    for path in b.files:
        if not path.is_file():
            raise BagReadError(f"{b.root}: storage file {path.name} is missing")
        f = _McapFile(path)
        found = f.scan(topics, allow_truncated)
        known.update(ch.topic for ch in f.channels.values())
        for ch in f.channels.values():
            if ch.topic in times and ch.topic not in meta:
                schema = f.schemas.get(ch.schema_id)
                if schema is None and ch.schema_id != 0:
                    raise UnknownSchemaError(
                        f"{path}: channel {ch.topic} refers to schema id {ch.schema_id}, which "
                        "the file does not contain"
                    )
                meta[ch.topic] = (
                    schema.name if schema else "",
                    ch.message_encoding,
                    schema.encoding if schema else "",
                    schema.data.decode("utf-8", "replace") if schema else "",
                )
        for cid, (t, d) in found.items():
            topic = f.channels[cid].topic
            times[topic].extend(t)
            datas[topic].extend(d)
    out: dict[str, RawTopic] = {}
    for topic in topics:
        if topic not in meta:
            continue
        t = np.array(times[topic], dtype=np.int64)
        data = datas[topic]
        if len(t) > 1 and np.any(np.diff(t) < 0):
            order = np.argsort(t, kind="stable")
            t = t[order]
            data = [data[i] for i in order]
        type_name, fmt, enc, text = meta[topic]
        out[topic] = RawTopic(topic, type_name, fmt, t, data, enc, text, str(b.root))
    return out, known


def _read_rosbags(b: _Bag, topics: Sequence[str]) -> tuple[dict[str, RawTopic], set[str]]:
    """Generic path: any storage ``rosbags`` reads (sqlite3, compressed files)."""
    from rosbags.rosbag2 import Reader

    try:
        with Reader(b.root) as reader:
            known = {c.topic for c in reader.connections}
            conns = [c for c in reader.connections if c.topic in topics]
            times: dict[str, list[int]] = {t: [] for t in topics}
            datas: dict[str, list[bytes]] = {t: [] for t in topics}
            for conn, t, raw in reader.messages(connections=conns):
                times[conn.topic].append(t)
                datas[conn.topic].append(bytes(raw))
            out = {}
            for c in conns:
                if c.topic not in out:
                    out[c.topic] = RawTopic(
                        c.topic, c.msgtype, "cdr",
                        np.array(times[c.topic], dtype=np.int64), datas[c.topic],
                        c.msgdef.format.name.lower() if c.msgdef.format else "",
                        c.msgdef.data, str(b.root),
                    )  # fmt: skip
    except BagReadError:
        raise
    except Exception as err:  # rosbags raises its own hierarchy plus OSError/YAML errors
        raise BagReadError(f"{b.root}: not a readable rosbag2 bag ({err})") from err
    return out, known


# --------------------------------------------------------------------------------------------
# CDR decoding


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


class _Layout(NamedTuple):
    length: int
    endian: str
    sig_idx: NDArray[np.intp]
    template: NDArray[np.uint8]
    names: tuple[str, ...]
    arrays: tuple[tuple[int, int], ...]  # (offset, count) of each float64 sequence


def _joint_state_layout(buf: bytes) -> _Layout:
    c = _Cursor(buf)
    c.pos = 12  # header.stamp: int32 sec, uint32 nanosec (values, not layout)
    c.string()  # header.frame_id
    names = tuple(c.string() for _ in range(c.u32()))
    arrays = tuple(c.f64_array() for _ in range(3))  # position, velocity, effort
    return _make_layout(buf, c, names, arrays)


def _float64_array_layout(buf: bytes) -> _Layout:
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
) -> _Layout:
    sig = np.concatenate([np.arange(a, b) for a, b in c.sig]) if c.sig else np.zeros(0, np.intp)
    return _Layout(
        length=len(buf),
        endian=c.e,
        sig_idx=sig.astype(np.intp),
        template=np.frombuffer(buf, np.uint8).copy(),
        names=names,
        arrays=arrays,
    )


def _group_by_layout(
    raw: RawTopic, parse: Any, max_layouts: int = 64
) -> tuple[list[tuple[_Layout, NDArray[np.intp], NDArray[np.uint8]]], list[int]]:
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
    groups, failed = _group_by_layout(raw, _joint_state_layout)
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
    groups, failed = _group_by_layout(raw, _float64_array_layout)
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


# --------------------------------------------------------------------------------------------
# Writing a control run as a bag (synthetic data, tests, benchmarks, exported simulations)


def write_loop_bag(
    path: str | Path,
    stamp_ns: Sequence[int] | NDArray[np.int64],
    joints: Sequence[str],
    q: NDArray[np.float64],
    qd: NDArray[np.float64],
    effort: NDArray[np.float64],
    ref_q: NDArray[np.float64],
    ref_qd: NDArray[np.float64],
    tau_cmd: NDArray[np.float64],
    *,
    custom_data: Mapping[str, str] | None = None,
    commands: bool = True,
    reference: bool = True,
    t0_ns: int = 0,
) -> Path:
    """Write a run in the recorder's layout: ``/joint_states`` (q, qd, effort),
    ``/controller/reference`` (ref_q, ref_qd and the commanded torque as effort, same stamps)
    and ``/effort_controller/commands`` (tau_cmd); ``commands``/``reference`` = False leave a
    topic out.

    Messages are serialized by ``rosbags`` (a CDR serializer independent of rclpy) and written
    with :class:`tde_control.bag_writer.BagWriter`; the log time of each message is
    ``t0_ns + stamp`` (+0.2 ms for the reference, +0.3 ms for the command). Arrays are (N, n).
    """
    from rosbags.typesys import Stores, get_typestore

    from tde_control.bag_writer import BagWriter, QosProfile

    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types
    js, hdr, tm = (types[n] for n in (JOINT_STATE, "std_msgs/msg/Header",
                                      "builtin_interfaces/msg/Time"))  # fmt: skip
    fma, lay = types[FLOAT64_MULTI_ARRAY], types["std_msgs/msg/MultiArrayLayout"]
    names = [str(j) for j in joints]
    arrays = [np.asarray(a, dtype=np.float64) for a in (q, qd, effort, ref_q, ref_qd, tau_cmd)]
    stamps = [int(s) for s in stamp_ns]
    with BagWriter(path, custom_data=dict(custom_data or {})) as bag:
        qos = [QosProfile()]
        bag.add_topic("/joint_states", JOINT_STATE, offered_qos_profiles=qos)
        if reference:
            bag.add_topic("/controller/reference", JOINT_STATE, offered_qos_profiles=qos)
        if commands:
            bag.add_topic("/effort_controller/commands", FLOAT64_MULTI_ARRAY,
                          offered_qos_profiles=qos)  # fmt: skip
        empty = lay(dim=[], data_offset=0)
        for k, s in enumerate(stamps):
            stamp = tm(sec=s // 1_000_000_000, nanosec=s % 1_000_000_000)
            header = hdr(stamp=stamp, frame_id="")
            state = js(header=header, name=names, position=arrays[0][k],
                       velocity=arrays[1][k], effort=arrays[2][k])  # fmt: skip
            bag.write("/joint_states", bytes(store.serialize_cdr(state, JOINT_STATE)), t0_ns + s)
            if reference:
                ref = js(header=header, name=names, position=arrays[3][k],
                         velocity=arrays[4][k], effort=arrays[5][k])  # fmt: skip
                bag.write("/controller/reference", bytes(store.serialize_cdr(ref, JOINT_STATE)),
                          t0_ns + s + 200_000)  # fmt: skip
            if commands:
                cmd = fma(layout=empty, data=arrays[5][k])
                bag.write("/effort_controller/commands",
                          bytes(store.serialize_cdr(cmd, FLOAT64_MULTI_ARRAY)),
                          t0_ns + s + 300_000)  # fmt: skip
    return Path(path)
