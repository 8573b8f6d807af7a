"""Message definitions and type hashes from the installed interface files (no rclpy).

:func:`message_definition` builds the schema text rosbag2 embeds in a bag (the ``.msg`` of a type
followed by those of its field types, as ``LocalMessageDefinitionSource`` of rosbag2_cpp does);
:func:`type_description_hash` reads the ``RIHS01_...`` hash from the installed ``.json`` type
description. Interface files are looked up under :func:`default_prefixes`.
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

from tde_control.bags.errors import MessageDefinitionError

__all__ = [
    "SCHEMA_ENCODING",
    "default_prefixes",
    "message_definition",
    "type_description_hash",
]

SCHEMA_ENCODING = "ros2msg"
"""Schema encoding of a ``.msg`` definition (an ``.idl`` one is ``ros2idl``)."""

_DELIMITER = "=" * 80 + "\n"
_MAX_RECURSION_DEPTH = 50  # ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH

# The regular expressions of rosbag2's LocalMessageDefinitionSource (same semantics in Python's
# ``re``: without MULTILINE, ``^`` matches only at the start of the text, as in std::regex).
_PACKAGE_TYPENAME = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$")
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_FIELD_TYPE = re.compile(r"(?:^|\n)#include\s+(?:\"|<)([a-zA-Z0-9_/]+)\.idl(?:\"|>)")
_PRIMITIVE_TYPES = frozenset(
    [
        "bool", "byte", "char", "float32", "float64", "string",
        "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
    ]
)  # fmt: skip


def default_prefixes() -> tuple[str, ...]:
    """Install prefixes searched for interface files: ``AMENT_PREFIX_PATH``, then ``sys.prefix``.

    ``sys.prefix`` is where the ros-jazzy PyPI wheels install ``share/`` (the venv).
    """
    env = os.environ.get("AMENT_PREFIX_PATH", "")
    prefixes = [p for p in env.split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        prefixes.append(sys.prefix)
    return tuple(prefixes)


def _share_dir(package: str, prefixes: tuple[str, ...]) -> Path | None:
    """``<prefix>/share/<package>`` of the first prefix that registers the package.

    Same lookup as ``ament_index_python.get_package_share_directory``: a package is installed in
    a prefix if ``share/ament_index/resource_index/packages/<package>`` exists there.
    """
    for prefix in prefixes:
        marker = Path(prefix, "share", "ament_index", "resource_index", "packages", package)
        if marker.is_file():
            return Path(prefix, "share", package)
    return None


class _NotFoundError(Exception):
    pass


@lru_cache(maxsize=256)
def _load_spec(type_name: str, ext: str, prefixes: tuple[str, ...]) -> tuple[str, tuple[str, ...]]:
    """Text and sorted dependencies of ``type_name`` from its ``.msg`` or ``.idl`` file."""
    match = _PACKAGE_TYPENAME.match(type_name)
    if match is None:
        raise MessageDefinitionError(
            f"type name {type_name!r} not understood: expected 'pkg/msg/Type' or 'pkg/Type'"
        )
    package, name = match.groups()
    share = _share_dir(package, prefixes)
    if share is None:
        raise _NotFoundError(f"package {package!r} not found under the prefixes {list(prefixes)}")
    path = share / "msg" / f"{name}{ext}"
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise _NotFoundError(f"{path}: {err.strerror}") from err
    if ext == ".msg":
        deps = set()
        for m in _MSG_FIELD_TYPE.finditer(text):
            field_type = m.group(1)
            if field_type in _PRIMITIVE_TYPES:
                continue
            deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    else:
        deps = {m.group(1) for m in _IDL_FIELD_TYPE.finditer(text)}
    return text, tuple(sorted(deps))  # std::set<std::string> order


def _full_text(root: str, tag: str, ext: str, prefixes: tuple[str, ...]) -> str:
    seen: set[str] = set()

    def append(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise MessageDefinitionError(f"reached max recursion depth resolving {root}")
        text, deps = _load_spec(type_name, ext, prefixes)
        parts = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                parts.append(f"\n{_DELIMITER}{tag}: {dep}\n")
                parts.append(append(dep, depth - 1))
        return "".join(parts)

    return append(root, _MAX_RECURSION_DEPTH)


@lru_cache(maxsize=128)
def _message_definition(type_name: str, prefixes: tuple[str, ...]) -> tuple[str, str]:
    try:
        return SCHEMA_ENCODING, _full_text(type_name, "MSG", ".msg", prefixes)
    except _NotFoundError as msg_err:
        try:
            body = _full_text(type_name, "IDL", ".idl", prefixes)
        except _NotFoundError as idl_err:
            raise MessageDefinitionError(
                f"no definition of {type_name}: {msg_err}; {idl_err}"
            ) from idl_err
        return "ros2idl", f"{_DELIMITER}IDL: {type_name}\n{body}"


def message_definition(type_name: str, prefixes: Sequence[str] | None = None) -> tuple[str, str]:
    """Schema encoding and full concatenated definition of a message type, as rosbag2 builds it.

    The text is the type's ``.msg`` file, then, for each dependency not yet included (in the
    sorted order of its field types, depth first), a newline, a line of 80 ``=``, a line
    ``MSG: pkg/Type`` and that type's ``.msg`` text. Without a ``.msg`` file it falls back to
    the ``.idl`` files (encoding ``ros2idl``, ``IDL:`` headers), as rosbag2 does.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` (or ``pkg/Type``).
    prefixes : sequence of str, optional
        Install prefixes to search; default :func:`default_prefixes`.

    Returns
    -------
    tuple of (str, str)
        ``(encoding, text)``, encoding ``"ros2msg"`` (or ``"ros2idl"``).

    Raises
    ------
    MessageDefinitionError
        The type, or one of its nested types, has no interface file.
    """
    key = tuple(prefixes) if prefixes is not None else default_prefixes()
    return _message_definition(type_name, key)


def type_description_hash(type_name: str, prefixes: Sequence[str] | None = None) -> str:
    """The ``RIHS01_...`` type hash of an installed message type, or ``""`` if unknown.

    Read from the ``<share>/<pkg>/msg/<Type>.json`` type description that rosidl installs next
    to the ``.msg`` file; a recorder should prefer the hash the publisher reports.
    """
    match = _PACKAGE_TYPENAME.match(type_name)
    if match is None:
        return ""
    package, name = match.groups()
    share = _share_dir(package, tuple(prefixes) if prefixes is not None else default_prefixes())
    if share is None:
        return ""
    try:
        data = json.loads((share / "msg" / f"{name}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return ""
    full = f"{package}/msg/{name}"
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""
