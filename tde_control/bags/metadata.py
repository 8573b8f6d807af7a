"""The rosbag2 metadata vocabulary, for writing and for reading bags.

- QoS profiles: :class:`QosProfile` as rosbag2 records an offered profile (metadata version 9,
  rmw policy names, durations in ns) and :func:`serialize_qos_profiles` for the channel
  metadata; on the reading side :func:`parse_qos_profiles` normalises any metadata version
  (1-9, enum integers or names, Foxy-era "infinite" durations) and :func:`format_qos` prints it.
- YAML laid out as yaml-cpp writes it (:func:`dump_metadata_yaml`), so ``metadata.yaml`` reads
  like rosbag2's own.
- ``custom_data`` values (:func:`format_custom_data_value`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import yaml

from tde_control.errors import ConfigError

__all__ = [
    "INFINITE_NS",
    "QosProfile",
    "dump_metadata_yaml",
    "format_custom_data_value",
    "format_qos",
    "parse_qos_profiles",
    "serialize_qos_profiles",
]

INFINITE_NS = 2**63 - 1
"""``RMW_DURATION_INFINITE`` in ns; also rosbag2's ``starting_time`` of a bag without messages."""

_NS_PER_S = 1_000_000_000

# rmw's policy names (rmw_qos_*_policy_to_str), used by rosbag2 for metadata version 9.
_HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
_RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
_DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
_LIVELINESS = ("system_default", "automatic", "manual_by_topic", "unknown", "best_available")


def _check_choice(name: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"QoS {name} {value!r} is not one of {', '.join(allowed)}")


def _check_duration(name: str, value: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= INFINITE_NS:
        raise ConfigError(f"QoS {name} {value!r} must be an integer in [0, {INFINITE_NS}] ns")


def _rmw_time(ns: int) -> dict[str, int]:
    sec, nsec = divmod(ns, _NS_PER_S)
    return {"sec": sec, "nsec": nsec}


@dataclass(frozen=True)
class QosProfile:
    """A QoS profile offered by a publisher, as rosbag2 records it.

    Policies are rmw's names (``rmw_qos_*_policy_to_str``); durations are integer ns, with
    :data:`INFINITE_NS` for ``RMW_DURATION_INFINITE`` (written as ``sec: 9223372036, nsec:
    854775807``). The defaults are what discovery reports for an rclpy publisher with
    ``depth=10`` and default policies (DDS does not propagate history: ``unknown``, depth 0).
    """

    history: str = "unknown"
    depth: int = 0
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        _check_choice("history", self.history, _HISTORY)
        _check_choice("reliability", self.reliability, _RELIABILITY)
        _check_choice("durability", self.durability, _DURABILITY)
        _check_choice("liveliness", self.liveliness, _LIVELINESS)
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 0:
            raise ConfigError(f"QoS depth {self.depth!r} must be a non-negative integer")
        _check_duration("deadline_ns", self.deadline_ns)
        _check_duration("lifespan_ns", self.lifespan_ns)
        _check_duration("liveliness_lease_duration_ns", self.liveliness_lease_duration_ns)

    def to_dict(self) -> dict[str, Any]:
        """The profile as rosbag2 serializes it in metadata version 9 (key order kept)."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _rmw_time(self.deadline_ns),
            "lifespan": _rmw_time(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _rmw_time(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }


def serialize_qos_profiles(profiles: Iterable[QosProfile]) -> str:
    """The YAML string of the channel metadata ``offered_qos_profiles``.

    rosbag2 stores ``YAML::Dump`` of the profile sequence (no trailing newline); an empty list
    gives ``[]``.
    """
    return dump_metadata_yaml([p.to_dict() for p in profiles]).rstrip("\n")


# --------------------------------------------------------------------------------------------
# YAML in the style of yaml-cpp (block style, indented sequences, "" for empty strings)


class _Dumper(yaml.SafeDumper):
    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        # yaml-cpp indents a block sequence under its key; PyYAML's default does not.
        return super().increase_indent(flow, False)


def _represent_str(dumper: yaml.SafeDumper, data: str) -> yaml.ScalarNode:
    if data == "":
        return dumper.represent_scalar("tag:yaml.org,2002:str", "", style='"')
    return dumper.represent_str(data)


def _represent_none(dumper: yaml.SafeDumper, _data: None) -> yaml.ScalarNode:
    return dumper.represent_scalar("tag:yaml.org,2002:null", "~")


_Dumper.add_representer(str, _represent_str)
_Dumper.add_representer(type(None), _represent_none)


def dump_metadata_yaml(data: Any) -> str:
    """YAML text of ``data`` laid out as yaml-cpp (rosbag2) does; key order is kept.

    Strings that would read back as another type (``"0.2"``, ``"true"``) are quoted, so any YAML
    reader gets strings back (yaml-cpp leaves them plain; rosbag2 reads both).
    """
    return yaml.dump(
        data,
        Dumper=_Dumper,
        sort_keys=False,
        default_flow_style=False,
        allow_unicode=True,
        width=1 << 20,
        indent=2,
    )


# --------------------------------------------------------------------------------------------
# Reading QoS profiles of any metadata version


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


def parse_qos_profiles(value: Any) -> tuple[dict[str, Any], ...]:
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


def format_qos(profile: Mapping[str, Any]) -> str:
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


# --------------------------------------------------------------------------------------------
# custom_data


def format_custom_data_value(value: Any) -> str:
    """A value (e.g. a ROS parameter) as a ``custom_data`` string, written the way YAML would.

    ``True`` -> ``"true"``, ``0.77`` -> ``"0.77"`` (shortest round-trip form), a string as is,
    a sequence as ``"[30.0, 30.0, 30.0]"``, ``None`` (parameter not set) as ``""``.

    Examples
    --------
    >>> format_custom_data_value([30.0, 30.0, 30.0]), format_custom_data_value(True)
    ('[30.0, 30.0, 30.0]', 'true')
    """
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (str, int, float)):
        return str(value) if not isinstance(value, float) else repr(value)
    if isinstance(value, (bytes, bytearray)):
        return "[" + ", ".join(str(b) for b in value) + "]"
    if isinstance(value, Iterable):
        return "[" + ", ".join(format_custom_data_value(v) for v in value) + "]"
    return str(value)
