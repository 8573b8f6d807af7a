"""Raw messages from a bag's storage: the MCAP container read in one pass, rosbags for the rest.

:func:`read_raw_topics` returns the serialized (CDR) bytes and log times of some topics, with the
message definition the bag embeds. A bag is a directory with ``metadata.yaml`` or a lone
``.mcap`` file (:func:`resolve_bag`). Plain MCAP files (chunks uncompressed, zstd or lz4; chunk
CRCs checked; a truncated file read up to its last complete chunk) are parsed here by
:class:`McapFile`; other storages (sqlite3, rosbag2's file or message compression) go through
``rosbags.rosbag2.Reader``.

Why a hand-written container reader rather than ``mcap.reader``: one pass over the file held in
memory, keeping only the records of the wanted channels, costs a fraction of the ``mcap``
package's record objects. Measured on a 20 s demo bag (20,000 JointStates on ``/joint_states``;
docs/PERFORMANCE.md, rows "bag reading, 20 s demo bag"; ``benchmarks/run.py --only
bench_bag_reading``): this pass takes 0.044 s against 0.400 s for ``mcap``'s
``iter_messages`` (9.1x), and reading plus decoding (:mod:`tde_control.bags.cdr`) 0.054 s
against 0.441 s for ``rosbags``' ``AnyReader`` + ``deserialize`` (8.2x). It also reads the
complete chunks of a truncated file, which both refuse.
The format is the MCAP specification (mcap.dev/spec), only what a rosbag2 reader needs.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml
from numpy.typing import NDArray

from tde_control.bags.errors import (
    BagReadError,
    NotABagError,
    TopicNotFoundError,
    TruncatedBagError,
    UnknownSchemaError,
)

__all__ = [
    "BagFiles",
    "McapFile",
    "RawTopic",
    "is_plain_mcap",
    "load_metadata",
    "mcap_complete",
    "read_raw_topics",
    "resolve_bag",
    "rosbag2_record",
]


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


class McapFile:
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
class BagFiles:
    root: Path
    files: list[Path]
    metadata: dict[str, Any] | None
    storage: str


def load_metadata(path: Path) -> dict[str, Any]:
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


def resolve_bag(bag: str | Path) -> BagFiles:
    path = Path(bag)
    if not path.exists():
        raise NotABagError(f"{path}: no such file or directory")
    if path.is_file() and path.name == "metadata.yaml":
        path = path.parent
    if path.is_dir():
        meta_path = path / "metadata.yaml"
        if meta_path.is_file():
            meta = load_metadata(meta_path)
            rel = meta.get("relative_file_paths") or [
                f.get("path") for f in meta.get("files") or [] if isinstance(f, dict)
            ]
            files = [path / str(r) for r in rel if r]
            storage = str(meta.get("storage_identifier", ""))
            return BagFiles(path, files, meta, storage or _storage_of(files))
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise NotABagError(f"{path}: not a bag (no metadata.yaml and no .mcap file)")
        return BagFiles(path, files, None, "mcap")
    if path.suffix != ".mcap":
        with open(path, "rb") as f:
            magic = f.read(len(_MAGIC))
        if magic != _MAGIC:
            raise NotABagError(f"{path}: not a bag (neither a bag directory nor an MCAP file)")
    return BagFiles(path, [path], None, "mcap")


def _storage_of(files: Sequence[Path]) -> str:
    return "mcap" if files and all(f.suffix == ".mcap" for f in files) else "sqlite3"


def is_plain_mcap(b: BagFiles) -> bool:
    """MCAP files this module parses itself (chunk compression included); rosbag2's file and
    per-message compression go through rosbags."""
    mode = str((b.metadata or {}).get("compression_mode") or "").lower()
    return (
        b.storage == "mcap" and mode in ("", "none") and all(f.suffix == ".mcap" for f in b.files)
    )


def mcap_complete(path: Path) -> bool:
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


def rosbag2_record(f: McapFile) -> dict[str, Any]:
    """The bag metadata of the last ``rosbag2`` metadata record read from ``f`` ({} if none)."""
    record = f.metadata.get("rosbag2", {})
    text = record.get("serialized_metadata")
    if not text:
        return {}
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError:
        return {}
    return doc if isinstance(doc, dict) else {}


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
    b = resolve_bag(bag)
    if is_plain_mcap(b):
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
    b: BagFiles, topics: Sequence[str], allow_truncated: bool
) -> tuple[dict[str, RawTopic], set[str]]:
    times: dict[str, list[int]] = {t: [] for t in topics}
    datas: dict[str, list[bytes]] = {t: [] for t in topics}
    meta: dict[str, tuple[str, str, str, str]] = {}
    known: set[str] = set()
    for path in b.files:
        if not path.is_file():
            raise BagReadError(f"{b.root}: storage file {path.name} is missing")
        f = McapFile(path)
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


def _read_rosbags(b: BagFiles, topics: Sequence[str]) -> tuple[dict[str, RawTopic], set[str]]:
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
