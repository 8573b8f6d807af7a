"""Rebuild a bag whose recorder was killed (``tde bag reindex``).

A recorder killed with SIGKILL leaves its bag directory with an MCAP file that ends inside (or
after) its last complete chunk: no summary section, no footer, and no ``metadata.yaml`` (or a
stale one). :func:`reindex_bag` reads every complete record of that file with the single-pass
MCAP reader of :mod:`tde_control.bags` (``allow_truncated``: chunk CRCs checked, the incomplete
tail dropped), and writes a new, finished bag with :class:`~tde_control.bags.BagWriter`:
the same schemas (encoding and text), the same channels (``offered_qos_profiles`` and
``topic_type_hash`` kept), every recovered message with its log time, the ``custom_data`` and
``ros_distro`` of the in-file ``rosbag2`` record, a summary section with statistics, and a
``metadata.yaml`` in format version 9.

Nothing is lost: the damaged file is renamed ``<name>.mcap.orig`` (and a stale
``metadata.yaml`` ``metadata.yaml.orig``) in the same directory, and the rebuilt file is
``<dir>_0.mcap``, the name the recorder gives it (docs/recording.md). A directory that already
holds a ``.orig`` file is refused, so a second run never overwrites the original.

The MCAP format keeps a message's publish time next to its log time; the reader of
:mod:`tde_control.bags` returns the log time only, which is what our recorder writes for both.

Times are integer nanoseconds (STYLE.md 13). Errors derive from :class:`ReindexError` (a
:class:`~tde_control.errors.TdeControlError` and a ``ValueError``), one line each.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from tde_control.bags.errors import BagReadError
from tde_control.bags.mcap_reader import McapFile, rosbag2_record
from tde_control.bags.metadata import QosProfile, parse_qos_profiles, serialize_qos_profiles
from tde_control.bags.writer import BagWriter
from tde_control.errors import ConfigError, TdeControlError

__all__ = ["NothingToRecoverError", "ReindexError", "ReindexResult", "reindex_bag"]

_TMP_NAME = ".reindex-tmp"


class ReindexError(TdeControlError, ValueError):
    """The bag cannot be rebuilt (not a bag directory, several MCAP files, already rebuilt)."""


class NothingToRecoverError(ReindexError):
    """The MCAP file holds no complete channel record: there is nothing to rebuild."""


@dataclass(frozen=True)
class ReindexResult:
    """What :func:`reindex_bag` did.

    ``message_counts`` are per topic, every recovered channel included (zero too);
    ``start_ns``/``end_ns`` are the first and last log times (``None`` without messages).
    """

    path: Path
    mcap: Path
    original: Path
    message_count: int
    message_counts: dict[str, int]
    start_ns: int | None
    end_ns: int | None


def _find_mcap(bag: Path) -> tuple[Path, Path]:
    """(bag directory, its one MCAP file)."""
    if not bag.exists():
        raise ReindexError(f"{bag}: no such file or directory")
    if bag.is_file():
        if bag.suffix != ".mcap":
            raise ReindexError(f"{bag}: not a bag (neither a bag directory nor an .mcap file)")
        return bag.parent, bag
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise ReindexError(f"{bag}: not a bag (no .mcap file in the directory)")
    if len(files) > 1:
        raise ReindexError(
            f"{bag}: {len(files)} MCAP files ({', '.join(f.name for f in files)}); "
            "reindex handles a bag of one file"
        )
    return bag, files[0]


def _qos(text: str, topic: str, path: Path) -> list[QosProfile]:
    """The channel's ``offered_qos_profiles`` as profiles that serialise back to ``text``."""
    try:
        profiles = [QosProfile(**p) for p in parse_qos_profiles(text)]
    except (ConfigError, TypeError) as err:
        raise ReindexError(f"{path}: offered QoS of {topic} not understood ({err})") from err
    if text.strip() and serialize_qos_profiles(profiles) != text:
        raise ReindexError(
            f"{path}: offered QoS of {topic} would not be preserved exactly; not rebuilt"
        )
    return profiles


def reindex_bag(bag: str | os.PathLike[str]) -> ReindexResult:
    """Rebuild the bag directory ``bag`` (or the directory of the ``.mcap`` file ``bag``).

    Returns
    -------
    ReindexResult

    Raises
    ------
    ReindexError
        Not a bag directory, several MCAP files, a ``.orig`` file already there, or a channel
        whose QoS metadata cannot be kept.
    NothingToRecoverError
        No channel record is complete.
    NotABagError, BagReadError
        Not an MCAP file (no magic), a chunk that fails its CRC check.
    """
    root, path = _find_mcap(Path(bag))
    original = path.with_name(path.name + ".orig")
    for p in (original, root / "metadata.yaml.orig"):
        if p.exists():
            raise ReindexError(f"{root}: {p.name} exists already (reindexed before); not touched")
    tmp_root = root / _TMP_NAME
    if tmp_root.exists():
        raise ReindexError(f"{root}: {_TMP_NAME} exists (an interrupted reindex?); remove it")

    f = McapFile(path)
    found = f.scan(topics=None, allow_truncated=True, keep_data=True)
    if f.profile not in ("ros2", ""):
        raise ReindexError(f"{path}: not a rosbag2 bag (MCAP profile {f.profile!r})")
    if not f.channels:
        raise NothingToRecoverError(
            f"{path}: no complete channel record ({len(f.data)} bytes): nothing to recover"
        )
    for ch in f.channels.values():
        if ch.schema_id not in f.schemas:
            raise BagReadError(
                f"{path}: channel {ch.topic} refers to schema id {ch.schema_id}, which the "
                "file does not contain"
            )
    record = rosbag2_record(f)
    custom = record.get("custom_data") or {}
    custom = {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}
    distro = record.get("ros_distro")

    # Messages in log-time order; ties keep channel order, then file order (sort is stable).
    channels = sorted(f.channels.values(), key=lambda c: c.id)
    order = [
        (t, i, k, ch.topic)
        for i, ch in enumerate(channels)
        for k, t in enumerate(found.get(ch.id, ([], []))[0])
    ]
    order.sort()

    new = tmp_root / root.name
    try:
        writer = BagWriter(new, custom_data=custom, ros_distro=str(distro) if distro else None)
        try:
            for ch in channels:
                schema = f.schemas[ch.schema_id]
                writer.add_topic(
                    ch.topic,
                    schema.name,
                    offered_qos_profiles=_qos(
                        ch.metadata.get("offered_qos_profiles", ""), ch.topic, path
                    ),
                    type_hash=ch.metadata.get("topic_type_hash", ""),
                    definition=(schema.encoding, schema.data.decode("utf-8", "replace")),
                )
            by_id = {ch.topic: found.get(ch.id, ([], [])) for ch in channels}
            for t, _i, k, topic in order:
                writer.write(topic, bytes(by_id[topic][1][k]), t)
        finally:
            writer.close()
        target = root / writer.mcap_path.name
        os.replace(path, original)
        stale = root / "metadata.yaml"
        if stale.exists():
            os.replace(stale, root / "metadata.yaml.orig")
        os.replace(writer.mcap_path, target)
        os.replace(writer.metadata_path, stale)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)

    times = [o[0] for o in order]
    complete = sum(len(found.get(ch.id, ([],))[0]) for ch in channels)
    return ReindexResult(
        path=root,
        mcap=target,
        original=original,
        message_count=complete,
        message_counts=writer.message_counts,
        start_ns=min(times) if times else None,
        end_ns=max(times) if times else None,
    )
