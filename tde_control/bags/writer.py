"""rosbag2-compatible MCAP bag writer (the layout of Jazzy's ``ros2 bag record -s mcap``).

Pure Python: it writes already-serialized (CDR) messages and needs neither rclpy nor any message
package, only the ``.msg`` files installed under ``<prefix>/share/<pkg>/msg/`` for the schemas.
A bag is a directory ``<name>/`` holding

- ``<name>_0.mcap``: MCAP profile ``ros2``; one schema per message type with encoding
  ``ros2msg`` and the full concatenated definition (:func:`message_definition`); one channel
  per topic with message encoding ``cdr`` and the channel metadata ``offered_qos_profiles``
  (YAML string) and ``topic_type_hash`` (``RIHS01_...``); chunked, uncompressed (rosbag2's
  default), with CRCs, message indexes, a summary section with Statistics, and a
  Metadata record named ``rosbag2`` (``serialized_metadata`` = the bag metadata as YAML,
  written at open and again at close; the reader takes the last one);
- ``metadata.yaml``: ``rosbag2_bagfile_information`` in metadata format **version 9**, written
  when the bag is closed.

Every format detail follows the rosbag2 sources of the jazzy branch (0.26.x):
``rosbag2_storage_mcap/src/mcap_storage.cpp`` (file name, writer options, channel metadata,
``rosbag2`` metadata record), ``rosbag2_storage/include/rosbag2_storage/yaml.hpp`` and
``src/rosbag2_storage/qos.cpp`` (metadata fields; in version 9 the QoS policies are their rmw
names, e.g. ``keep_last``, and ``offered_qos_profiles`` is a YAML sequence in
``metadata.yaml`` but a YAML *string* in the channel metadata),
``rosbag2_cpp/src/rosbag2_cpp/writers/sequential_writer.cpp`` (directory handling, starting
time and duration, empty bags) and
``rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp``
(schema text). See ``docs/recording.md``.

Times are integer nanoseconds. The MCAP file is written chunk by chunk straight to the OS, so a
recording killed with SIGKILL leaves a file that is valid up to its last complete chunk (its
metadata and summary are then missing and must be rebuilt from the data section, ``tde bag
reindex``). A chunk is closed at ``chunk_size`` bytes and, with ``max_chunk_interval_ns``, at
the latest that long (wall clock) after its first message, also while no message comes
(:meth:`BagWriter.flush_if_due`, which the recorder calls from a timer): a kill then loses at
most that interval. ``fsync_interval_ns`` also forces the closed chunks to the disk that often
(against power loss; off by default, since the OS writes them back anyway).

Examples
--------
>>> import tempfile, pathlib
>>> out = pathlib.Path(tempfile.mkdtemp()) / "demo"
>>> with BagWriter(out, custom_data={"controller": "fotsmc_pid"}) as bag:
...     bag.add_topic("/chatter", "std_msgs/msg/String",
...                   offered_qos_profiles=[QosProfile(history="keep_last", depth=10)])
...     bag.write("/chatter", b"\\x00\\x01\\x00\\x00\\x03\\x00\\x00\\x00hi\\x00", 1_000)
>>> sorted(p.name for p in out.iterdir())
['demo_0.mcap', 'metadata.yaml']
"""

from __future__ import annotations

import os
import re
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

from mcap import __version__ as _mcap_version
from mcap.writer import CompressionType, Writer

from tde_control import __version__ as _tde_version
from tde_control.bags.definitions import default_prefixes, message_definition, type_description_hash
from tde_control.bags.errors import (
    BagClosedError,
    BagExistsError,
    BagNotWritableError,
    UnknownTopicError,
)
from tde_control.bags.metadata import (
    INFINITE_NS,
    QosProfile,
    dump_metadata_yaml,
    serialize_qos_profiles,
)
from tde_control.errors import ConfigError

__all__ = ["DEFAULT_CHUNK_SIZE", "METADATA_VERSION", "BagWriter"]

METADATA_VERSION = 9
"""rosbag2 metadata format written (Jazzy: ``BagMetadata::version = 9``)."""

STORAGE_IDENTIFIER = "mcap"
PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
METADATA_RECORD_NAME = "rosbag2"
LIBRARY = f"tde_control {_tde_version} bags.writer; mcap-python/{_mcap_version}"
"""MCAP header ``library`` string (rosbag2 writes ``libmcap <version>``)."""

DEFAULT_CHUNK_SIZE = 768 * 1024
"""Chunk size in bytes: libmcap's default, which rosbag2's MCAP plugin keeps."""

_TOPIC_TYPE = re.compile(r"^[a-zA-Z][a-zA-Z0-9_]*/msg/[a-zA-Z][a-zA-Z0-9_]*$")


class _DirectFile:
    """Write-only file without a user-space buffer: each write reaches the OS at once.

    The MCAP writer writes whole chunks (and records outside chunks) in a few large writes, so
    this costs nothing and leaves every finished chunk on disk if the process is killed.
    """

    def __init__(self, path: Path) -> None:
        self._raw = open(path, "xb", buffering=0)  # noqa: SIM115 (closed by BagWriter.close)

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            written = self._raw.write(view)
            view = view[written:]
        return len(data)

    def tell(self) -> int:
        return self._raw.tell()

    def flush(self) -> None:
        """Nothing is buffered here."""

    def sync(self) -> None:
        os.fsync(self._raw.fileno())

    def close(self) -> None:
        self._raw.close()


@dataclass
class _Topic:
    name: str
    type_name: str
    qos: tuple[QosProfile, ...]
    type_hash: str
    channel_id: int
    count: int = 0


@dataclass
class _Stats:
    count: int = 0
    start: int = INFINITE_NS
    end: int = 0
    topics: dict[str, _Topic] = field(default_factory=dict)


class BagWriter:
    """Writes one rosbag2 bag (directory + ``<name>_0.mcap`` + ``metadata.yaml``).

    Construction creates the directory and the MCAP file and writes the header and a first
    ``rosbag2`` metadata record, so every configuration problem surfaces before the first
    message. :meth:`close` (idempotent; also on leaving a ``with`` block) writes the final
    metadata record, the summary section and ``metadata.yaml``. Not thread-safe: call it from one
    thread (a ROS node's executor).

    Parameters
    ----------
    path : str or Path
        Bag directory; must not exist. Missing parents are created.
    custom_data : mapping of str to str, optional
        rosbag2 ``custom_data`` (see :meth:`update_custom_data`).
    ros_distro : str, optional
        Default: ``$ROS_DISTRO``, else ``"jazzy"``.
    chunk_size : int
        Target uncompressed chunk size in bytes.
    max_chunk_interval_ns : int, optional
        Close a chunk at the latest this long (monotonic wall clock) after its first message;
        None or 0: at ``chunk_size`` only.
    fsync_interval_ns : int, optional
        ``fsync`` the file after closing a chunk when the last ``fsync`` is older than this;
        None or 0: never before :meth:`close`.
    prefixes : sequence of str, optional
        Install prefixes searched for ``.msg`` files (default :func:`default_prefixes`).

    Raises
    ------
    BagExistsError
        ``path`` exists.
    BagNotWritableError
        The directory or the MCAP file cannot be created or written.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        custom_data: Mapping[str, str] | None = None,
        ros_distro: str | None = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        max_chunk_interval_ns: int | None = None,
        fsync_interval_ns: int | None = None,
        prefixes: Sequence[str] | None = None,
    ) -> None:
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size <= 0:
            raise ConfigError(f"chunk_size {chunk_size!r} must be a positive integer (bytes)")
        for name, value in (
            ("max_chunk_interval_ns", max_chunk_interval_ns),
            ("fsync_interval_ns", fsync_interval_ns),
        ):
            if value is not None and (
                isinstance(value, bool) or not isinstance(value, int) or value < 0
            ):
                raise ConfigError(f"{name} {value!r} must be an integer >= 0 (ns) or None")
        self._max_chunk_ns = max_chunk_interval_ns or 0
        self._fsync_ns = fsync_interval_ns or 0
        self._chunk_opened_ns: int | None = None  # first message of the open chunk (monotonic)
        self._last_fsync_ns = time.monotonic_ns()
        self._path = Path(path)
        if not self._path.name:
            raise ConfigError(f"bag path {str(path)!r} has no directory name")
        self._custom_data: dict[str, str] = {}
        if custom_data:
            self.update_custom_data(custom_data)
        self._ros_distro = ros_distro if ros_distro is not None else _default_distro()
        self._prefixes = tuple(prefixes) if prefixes is not None else default_prefixes()
        self._file_name = f"{self._path.name}_0.mcap"
        self._stats = _Stats()
        self._schemas: dict[str, int] = {}
        self._closed = False

        if self._path.exists() or self._path.is_symlink():
            what = "directory" if self._path.is_dir() else "path"
            raise BagExistsError(
                f"Bag {what} already exists ({self._path}), can't overwrite existing bag"
            )
        try:
            os.makedirs(self._path)
        except OSError as err:
            raise BagNotWritableError(
                f"Failed to create bag directory ({self._path}): {err.strerror or err}"
            ) from err
        try:
            self._file = _DirectFile(self._path / self._file_name)
            self._mcap = Writer(
                self._file,  # type: ignore[arg-type]
                chunk_size=chunk_size,
                compression=CompressionType.NONE,  # rosbag2 default (no preset profile)
                enable_crcs=True,  # chunk and summary CRCs (rosbag2 leaves chunk CRCs 0)
            )
            self._mcap.start(profile=PROFILE, library=LIBRARY)
            self._write_metadata_record()
        except OSError as err:
            self._abandon()
            raise BagNotWritableError(
                f"Cannot write bag file {self._path / self._file_name}: {err.strerror or err}"
            ) from err

    # ----------------------------------------------------------------------------------------
    # Properties

    @property
    def path(self) -> Path:
        """The bag directory."""
        return self._path

    @property
    def mcap_path(self) -> Path:
        """The MCAP storage file ``<path>/<name>_0.mcap``."""
        return self._path / self._file_name

    @property
    def metadata_path(self) -> Path:
        """``<path>/metadata.yaml`` (exists after :meth:`close`)."""
        return self._path / "metadata.yaml"

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def topics(self) -> tuple[str, ...]:
        """Topic names in the order they were added."""
        return tuple(self._stats.topics)

    @property
    def message_count(self) -> int:
        """Messages written so far, all topics."""
        return self._stats.count

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far, per topic (every added topic, zero included)."""
        return {name: t.count for name, t in self._stats.topics.items()}

    @property
    def custom_data(self) -> dict[str, str]:
        """A copy of the rosbag2 ``custom_data`` map."""
        return dict(self._custom_data)

    # ----------------------------------------------------------------------------------------
    # Writing

    def update_custom_data(self, data: Mapping[str, str]) -> None:
        """Merge ``data`` into ``custom_data`` (rosbag2: a map string -> string).

        It is stored in the metadata at :meth:`close`.

        Raises
        ------
        ConfigError
            A key or a value is not a string.
        """
        for key, value in data.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise ConfigError(
                    f"custom_data must map str to str; got {key!r}: {value!r} "
                    f"({type(value).__name__})"
                )
        self._custom_data.update(data)

    def set_custom_data(self, data: Mapping[str, str]) -> None:
        """Replace ``custom_data`` by ``data`` (same checks as :meth:`update_custom_data`)."""
        previous = self._custom_data
        self._custom_data = {}
        try:
            self.update_custom_data(data)
        except ConfigError:
            self._custom_data = previous
            raise

    def add_topic(
        self,
        name: str,
        type_name: str,
        *,
        offered_qos_profiles: Iterable[QosProfile] = (),
        type_hash: str | None = None,
        definition: tuple[str, str] | None = None,
    ) -> None:
        """Register a topic: a schema for its type (once per type) and a channel.

        Adding the same topic again with the same type does nothing.

        Parameters
        ----------
        name : str
            Topic name, e.g. ``/joint_states``.
        type_name : str
            ``pkg/msg/Type``.
        offered_qos_profiles : iterable of QosProfile
            The QoS of each publisher at the time of subscription.
        type_hash : str, optional
            ``RIHS01_...`` as reported by the publishers; default: from the installed type
            description (:func:`type_description_hash`).
        definition : tuple of (str, str), optional
            ``(encoding, text)``; default :func:`message_definition`.

        Raises
        ------
        ConfigError
            Bad topic or type name, or the topic exists with another type.
        MessageDefinitionError
            No definition could be found for the type.
        BagClosedError
            The bag is closed.
        """
        self._check_open()
        if not isinstance(name, str) or not name:
            raise ConfigError(f"topic name {name!r} must be a non-empty string")
        if not isinstance(type_name, str) or not _TOPIC_TYPE.match(type_name):
            raise ConfigError(f"type {type_name!r} of topic {name} must look like 'pkg/msg/Type'")
        existing = self._stats.topics.get(name)
        if existing is not None:
            if existing.type_name != type_name:
                raise ConfigError(
                    f"topic {name} is already recorded with type {existing.type_name}, "
                    f"not {type_name}"
                )
            return
        qos = tuple(offered_qos_profiles)
        for q in qos:
            if not isinstance(q, QosProfile):
                raise ConfigError(f"offered QoS profile {q!r} of {name} is not a QosProfile")
        if type_hash is None:
            type_hash = type_description_hash(type_name, self._prefixes)
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            encoding, text = (
                definition if definition is not None
                else message_definition(type_name, self._prefixes)
            )  # fmt: skip
            schema_id = self._mcap.register_schema(type_name, encoding, text.encode("utf-8"))
            self._schemas[type_name] = schema_id
        channel_id = self._mcap.register_channel(
            topic=name,
            message_encoding=MESSAGE_ENCODING,
            schema_id=schema_id,
            metadata={
                "offered_qos_profiles": serialize_qos_profiles(qos),
                "topic_type_hash": type_hash,
            },
        )
        self._stats.topics[name] = _Topic(name, type_name, qos, type_hash, channel_id)

    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        """Append one serialized (CDR) message.

        Parameters
        ----------
        topic : str
            An added topic.
        data : bytes
            The serialized message.
        log_time_ns : int
            Receive time, ns (rosbag2's ``recv_timestamp``; the MCAP log time).
        publish_time_ns : int, optional
            Send time, ns; MCAP asks for the log time when it is not known (the default).

        Raises
        ------
        UnknownTopicError, BagClosedError, ConfigError
            Topic not added, bag closed, or a time that is not a non-negative integer.
        """
        entry = self._stats.topics.get(topic)
        if entry is None or self._closed:
            self._check_open()
            raise UnknownTopicError(
                f"no topic {topic!r} in the bag; add_topic() it first "
                f"(topics: {', '.join(self._stats.topics) or 'none'})"
            )
        if type(log_time_ns) is not int or log_time_ns < 0:
            raise ConfigError(f"log_time_ns {log_time_ns!r} must be a non-negative integer (ns)")
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        elif type(publish_time_ns) is not int or publish_time_ns < 0:
            raise ConfigError(
                f"publish_time_ns {publish_time_ns!r} must be a non-negative integer (ns)"
            )
        self._mcap.add_message(entry.channel_id, log_time_ns, data, publish_time_ns)
        if self._max_chunk_ns:
            now = time.monotonic_ns()
            if self._chunk_opened_ns is None:
                self._chunk_opened_ns = now
            elif now - self._chunk_opened_ns >= self._max_chunk_ns:
                self._end_chunk(now)
        entry.count += 1
        stats = self._stats
        stats.count += 1
        if log_time_ns < stats.start:
            stats.start = log_time_ns
        if log_time_ns > stats.end:
            stats.end = log_time_ns

    def metadata(self) -> dict[str, Any]:
        """rosbag2 ``BagMetadata`` (version 9) of what was written so far, as a dict.

        This is the content of ``rosbag2_bagfile_information`` in ``metadata.yaml`` and of the
        ``serialized_metadata`` entry of the in-file ``rosbag2`` record. As in rosbag2, a bag
        without messages has ``starting_time`` :data:`INFINITE_NS` and duration 0.
        """
        stats = self._stats
        start = stats.start if stats.count else INFINITE_NS
        duration = stats.end - stats.start if stats.count else 0
        start_node = {"nanoseconds_since_epoch": start}
        duration_node = {"nanoseconds": duration}
        return {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_IDENTIFIER,
            "duration": duration_node,
            "starting_time": start_node,
            "message_count": stats.count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.type_name,
                        "serialization_format": MESSAGE_ENCODING,
                        "offered_qos_profiles": [q.to_dict() for q in t.qos],
                        "type_description_hash": t.type_hash,
                    },
                    "message_count": t.count,
                }
                for t in stats.topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self._file_name],
            "files": [
                {
                    "path": self._file_name,
                    "starting_time": dict(start_node),
                    "duration": dict(duration_node),
                    "message_count": stats.count,
                }
            ],
            "custom_data": dict(self._custom_data) or None,
            "ros_distro": self._ros_distro,
        }

    def flush(self) -> None:
        """End the current chunk and hand everything to the OS (costs a chunk boundary)."""
        self._check_open()
        self._end_chunk(time.monotonic_ns())

    def flush_if_due(self) -> bool:
        """End the open chunk if its first message is ``max_chunk_interval_ns`` old; whether it
        did. Call it periodically (the recorder's timer) so that a quiet topic does not keep a
        chunk open."""
        if self._closed or not self._max_chunk_ns or self._chunk_opened_ns is None:
            return False
        now = time.monotonic_ns()
        if now - self._chunk_opened_ns < self._max_chunk_ns:
            return False
        self._end_chunk(now)
        return True

    def _end_chunk(self, now: int) -> None:
        self._mcap.flush()  # an empty chunk is not written
        self._chunk_opened_ns = None
        if self._fsync_ns and now - self._last_fsync_ns >= self._fsync_ns:
            self._file.sync()
            self._last_fsync_ns = now

    def close(self) -> None:
        """Finalize: ``rosbag2`` metadata record, summary, footer, then ``metadata.yaml``.

        Safe to call more than once; later calls do nothing.

        Raises
        ------
        BagNotWritableError
            Writing the end of the file or ``metadata.yaml`` failed (the bag is closed anyway).
        """
        if self._closed:
            return
        self._closed = True
        metadata = self.metadata()
        try:
            try:
                self._mcap.flush()  # last chunk first, then the record, as rosbag2 orders them
                self._write_metadata_record(metadata)
                self._mcap.finish()
                self._file.sync()
            finally:
                self._file.close()
            text = dump_metadata_yaml({"rosbag2_bagfile_information": metadata})
            tmp = self.metadata_path.with_name("metadata.yaml.tmp")
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, self.metadata_path)
        except OSError as err:
            raise BagNotWritableError(
                f"Cannot finalize bag {self._path}: {err.strerror or err}"
            ) from err

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # ----------------------------------------------------------------------------------------
    # Internals

    def _check_open(self) -> None:
        if self._closed:
            raise BagClosedError(f"bag {self._path} is closed")

    def _write_metadata_record(self, metadata: dict[str, Any] | None = None) -> None:
        # Jazzy writes {"serialized_metadata": YAML of BagMetadata}; Humble and Iron wrote
        # {"ROS_DISTRO": ...} instead. Both keys are written so that either reader finds its own.
        serialized = dump_metadata_yaml(metadata if metadata is not None else self.metadata())
        self._mcap.add_metadata(
            METADATA_RECORD_NAME,
            {"serialized_metadata": serialized, "ROS_DISTRO": self._ros_distro},
        )

    def _abandon(self) -> None:
        """After a failed open: close what was opened and remove what was created."""
        self._closed = True
        file = getattr(self, "_file", None)
        if file is not None:
            file.close()
        try:
            (self._path / self._file_name).unlink(missing_ok=True)
            self._path.rmdir()
        except OSError:
            pass


def _default_distro() -> str:
    return os.environ.get("ROS_DISTRO") or "jazzy"
