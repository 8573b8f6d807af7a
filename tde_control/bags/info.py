"""Bag information: what ``ros2 bag info`` shows, read without ROS.

:func:`bag_info` returns files, size, storage, duration, start and end, message count, and per
topic its type, count, serialization format and offered QoS: from ``metadata.yaml`` (any
metadata version, 1-9) for a bag directory, or from the MCAP summary section (Statistics,
Channels, Schemas) and the in-file ``rosbag2`` metadata record for a single ``.mcap`` file or a
directory whose recorder never closed it. :func:`format_bag_info` prints it as ``tde bag info``.
Times are integer nanoseconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from tde_control.bags.errors import (
    BagReadError,
    NotABagError,
    TopicNotFoundError,
    UnknownSchemaError,
)
from tde_control.bags.mcap_reader import (
    BagFiles,
    McapFile,
    is_plain_mcap,
    mcap_complete,
    resolve_bag,
    rosbag2_record,
)
from tde_control.bags.metadata import INFINITE_NS, format_qos, parse_qos_profiles

__all__ = ["BagInfo", "TopicInfo", "bag_info", "format_bag_info", "read_custom_data"]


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
        qos = "; ".join(format_qos(p) for p in t.offered_qos_profiles) or "not recorded"
        lines.append(f"{pad}  QoS: {qos}")
    if first:
        lines.append("Topic information: ")
    if info.custom_data:
        lines.append("Custom data:       " + f"\n{pad}".join(
            f"{k}: {v}" for k, v in sorted(info.custom_data.items())
        ))  # fmt: skip
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Reading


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
    b = resolve_bag(bag)
    for f in b.files:
        if not f.is_file():
            raise BagReadError(
                f"{b.root}: storage file {f.name} listed in metadata.yaml is missing"
            )
    truncated = [f for f in b.files if f.suffix == ".mcap" and not mcap_complete(f)]
    if truncated and not allow_truncated:
        McapFile(truncated[0]).check_complete()
    if b.metadata is not None and not truncated:
        return _info_from_metadata(b)
    return _info_from_mcap(b)


def _info_from_metadata(b: BagFiles) -> BagInfo:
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
                    offered_qos_profiles=parse_qos_profiles(tm.get("offered_qos_profiles")),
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


def _info_from_mcap(b: BagFiles) -> BagInfo:
    if not is_plain_mcap(b):
        raise NotABagError(f"{b.root}: not a bag (no metadata.yaml)")
    counts: dict[str, int] = {}
    topics: dict[str, TopicInfo] = {}
    start, end, total = None, None, 0
    record: dict[str, Any] = {}
    source = "mcap summary"
    for path in b.files:
        f = McapFile(path)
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
        record = rosbag2_record(f) or record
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
                    offered_qos_profiles=parse_qos_profiles(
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
    b = resolve_bag(bag)
    if b.metadata is not None:
        custom = b.metadata.get("custom_data") or {}
    elif is_plain_mcap(b):
        f = McapFile(b.files[0])
        if f.complete:
            f.summary()
            if "rosbag2" not in f.metadata:
                f.scan(topics=())
        else:
            f.scan(topics=(), allow_truncated=True)
        custom = rosbag2_record(f).get("custom_data") or {}
    else:
        custom = {}
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}
