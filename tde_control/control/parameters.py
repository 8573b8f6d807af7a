"""One parameter schema per control law, and the loader of ``config/controllers.yaml``.

Each law declares its parameters once as a tuple of :class:`ParamSpec` (type, allowed range or
values, unit, description). The same specs validate the YAML file, the keyword overrides of
``tde sim``, and (later) the ROS node's parameter descriptors, so every rule lives in one place.

``config/controllers.yaml`` is a ROS 2 parameter file (``controller: ros__parameters: ...``) and
the single source of the defaults (the paper's Table 1): the node reads it with ``--params-file``
and the in-process simulator reads the same file with :func:`load_law_params`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tde_control.errors import ConfigError
from tde_control.share import package_share

__all__ = [
    "DEFAULT_N_JOINTS",
    "STRUCTURAL_KINDS",
    "ParamSpec",
    "applying_sections",
    "config_path",
    "load_law_param_sets",
    "load_law_params",
    "no_section_message",
    "node_key",
    "params_file_text",
    "read_controller_config",
    "read_params_overlay",
    "resolve_params",
    "section_applies",
    "stack_params",
    "validate_params",
    "vector_length",
]

DEFAULT_N_JOINTS = 3
"""Joints of the built-in PUMA 560 and of ``config/controllers.yaml``'s vector defaults."""
STRUCTURAL_KINDS = ("bool", "choice")
"""Parameter kinds that choose a law's structure (which memory, which estimator): equal across
the runs of a batch (:func:`stack_params`); the other kinds may differ run by run."""


@dataclass(frozen=True)
class ParamSpec:
    """Declaration of one law parameter.

    Parameters
    ----------
    name : str
        Parameter name (the ROS parameter is ``<law>.<name>``).
    kind : str
        ``"vector"`` (one float per joint, a diagonal gain), ``"float"``, ``"bool"`` or
        ``"choice"`` (a string from ``choices``).
    description : str
        What it is, citing the paper's equation.
    low, high : float
        Bounds for ``float``/``vector``; ``low_open``/``high_open`` make them strict.
    choices : tuple of str
        Allowed values of a ``choice``.
    unit : str
        SI unit, for the docs.
    """

    name: str
    kind: str
    description: str
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = True
    high_open: bool = True
    choices: tuple[str, ...] = ()
    unit: str = ""

    def allowed(self, n_joints: int = DEFAULT_N_JOINTS) -> str:
        """Human-readable allowed range or values (a vector has ``n_joints`` numbers)."""
        if self.kind == "bool":
            return "true or false"
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        lo = ("(" if self.low_open else "[") + f"{self.low:g}"
        hi = f"{self.high:g}" + (")" if self.high_open else "]")
        what = f"{n_joints} numbers, each in " if self.kind == "vector" else ""
        return f"{what}{lo}, {hi}"

    def contains(self, x: float) -> bool:
        """Whether the number ``x`` is inside this parameter's range."""
        if not math.isfinite(x):
            return False
        above = x > self.low if self.low_open else x >= self.low
        below = x < self.high if self.high_open else x <= self.high
        return above and below

    def validate(self, value: Any, law: str, n_joints: int = DEFAULT_N_JOINTS) -> Any:
        """``value`` normalised (tuple of floats, float, bool or str), or ConfigError; a
        ``vector`` is one number (the same on every joint) or ``n_joints`` numbers."""
        where = f"{law}.{self.name} = {value!r}"
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ConfigError(f"{where}: allowed values are {self.allowed()}")
            return value
        if self.kind == "choice":
            if value not in self.choices:
                raise ConfigError(f"{where}: allowed values are {self.allowed()}")
            return str(value)
        if self.kind == "vector":
            items = [value] * n_joints if _is_number(value) else value
            if not isinstance(items, list | tuple) or len(items) != n_joints:
                raise ConfigError(f"{where}: allowed values are {self.allowed(n_joints)}")
            if not all(_is_number(x) and self.contains(float(x)) for x in items):
                raise ConfigError(f"{where}: allowed values are {self.allowed(n_joints)}")
            return tuple(float(x) for x in items)
        if not (_is_number(value) and self.contains(float(value))):
            raise ConfigError(f"{where}: allowed range is {self.allowed()}")
        return float(value)


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def vector_length(specs: tuple[ParamSpec, ...], values: Mapping[str, Any]) -> int:
    """The number of joints a parameter set is written for: the length of its first vector
    parameter given as a list (:data:`DEFAULT_N_JOINTS` when every vector is one number)."""
    for spec in specs:
        value = values.get(spec.name)
        if spec.kind == "vector" and isinstance(value, list | tuple | np.ndarray):
            return len(value)
    return DEFAULT_N_JOINTS


def validate_params(
    law: str,
    specs: tuple[ParamSpec, ...],
    values: Mapping[str, Any],
    n_joints: int | None = None,
) -> dict[str, Any]:
    """Validate a complete parameter set: every spec present, nothing unknown, all in range.

    Vectors must have ``n_joints`` values (None: as many as the set's first vector,
    :func:`vector_length`)."""
    n = vector_length(specs, values) if n_joints is None else _joint_count(n_joints)
    names = {s.name for s in specs}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ConfigError(
            f"{law}: unknown parameter(s) {', '.join(unknown)}; valid: {', '.join(sorted(names))}"
        )
    missing = [s for s in specs if s.name not in values]
    if missing:
        raise ConfigError(
            f"{law}: missing parameter(s) "
            + ", ".join(
                f"{s.name} ({n} values, one per joint)" if s.kind == "vector" else s.name
                for s in missing
            )
        )
    return {s.name: s.validate(values[s.name], law, n) for s in specs}


def _joint_count(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ConfigError(f"n_joints = {n!r}: must be an integer >= 1")
    return int(n)


def stack_params(
    law: str,
    specs: tuple[ParamSpec, ...],
    param_sets: Sequence[Mapping[str, Any]],
    n_joints: int | None = None,
) -> dict[str, Any]:
    """The parameter sets of B runs as one set with a leading batch axis (the batched engine).

    Each set is validated (:func:`validate_params`); then every ``vector`` becomes an array of
    shape (B, n) and every ``float`` one of shape (B, 1), so that the laws' element-wise
    arithmetic on states of shape (B, n) broadcasts them per run (n joints: ``n_joints``, or
    as in :func:`validate_params`; the same for every set). ``bool`` and ``choice``
    parameters choose the structure of a law (which memory, which estimator) and must be equal
    across the batch: a ConfigError names the first that differs (group such runs into
    separate batches).
    """
    if isinstance(param_sets, Mapping) or len(param_sets) == 0:
        raise ConfigError(f"{law}: a batch needs a non-empty sequence of parameter sets")
    n = vector_length(specs, param_sets[0]) if n_joints is None else n_joints
    sets = [validate_params(law, specs, values, n) for values in param_sets]
    stacked: dict[str, Any] = {}
    for spec in specs:
        values = [p[spec.name] for p in sets]
        if spec.kind == "vector":
            stacked[spec.name] = np.array(values, dtype=np.float64)
        elif spec.kind == "float":
            stacked[spec.name] = np.array(values, dtype=np.float64)[:, None]
        elif any(v != values[0] for v in values):
            raise ConfigError(
                f"{law}.{spec.name}: differs within a batch ({values[0]!r} and others); "
                "structural parameters (bool, choice) must be equal across a batch"
            )
        else:  # STRUCTURAL_KINDS
            stacked[spec.name] = values[0]
    return stacked


def resolve_params(
    law: str,
    specs: tuple[ParamSpec, ...],
    params: Mapping[str, Any] | Sequence[Mapping[str, Any]],
) -> dict[str, Any]:
    """What a law's constructor takes: one parameter set (validated, :func:`validate_params`)
    or a sequence of B sets for a batch of B runs (stacked, :func:`stack_params`); the number
    of joints is that of the vectors given."""
    if isinstance(params, Mapping):
        return validate_params(law, specs, params)
    return stack_params(law, specs, params)


def config_path() -> Path:
    """Location of ``controllers.yaml``, in the package's share directory
    (:func:`~tde_control.share.package_share`: the checkout's ``config/`` or the installed
    ``share/tde_control/config``)."""
    return package_share() / "config" / "controllers.yaml"


def section_applies(key: str, full_name: str) -> bool:
    """Whether a parameter file's top-level ``key`` applies to the node of ``full_name``
    (``/ns/name``), by rcl's rule as rclpy applies it (measured here): a key without a
    leading slash is in the root namespace; ``*`` is one name or namespace token, ``**`` any
    number of them, none included (``/**/plant`` is ``/plant`` and ``/left/plant``)."""
    pattern = [t for t in str(key).strip("/").split("/") if t]
    tokens = [t for t in full_name.strip("/").split("/") if t]

    def match(p: int, t: int) -> bool:
        if p == len(pattern):
            return t == len(tokens)
        if pattern[p] == "**":
            return any(match(p + 1, u) for u in range(t, len(tokens) + 1))
        return t < len(tokens) and pattern[p] in ("*", tokens[t]) and match(p + 1, t + 1)

    return match(0, 0)


def applying_sections(doc: Any, full_name: str) -> list[str]:
    """The top-level keys of a parameter file (a mapping) that apply to ``full_name``."""
    if not isinstance(doc, dict):
        return []
    return [k for k in doc if section_applies(k, full_name)]


def no_section_message(path: str | Path, doc: dict[str, Any], full_names: Sequence[str]) -> str:
    """The one line of a parameter file none of whose sections applies to the nodes
    ``full_names`` (rclpy would ignore the file silently)."""
    names = " or ".join(full_names)
    base = full_names[0].rsplit("/", 1)[-1]
    return (
        f"--params-file {path}: no section applies to {names} (its keys: "
        f"{', '.join(map(str, doc)) or 'none'}); a key is a node's full name, or /**/{base} "
        "for any namespace (a plain key applies in the root namespace only)"
    )


def node_key(doc: Any, node: str) -> str | None:
    """The key of node ``node``'s section in a ROS 2 parameter file: ``node``, ``/node`` or
    ``/**/node`` (the wildcard form applies in any namespace, ``-r __ns:=/left``), None when
    the file has none."""
    if not isinstance(doc, dict):
        return None
    return next((k for k in (node, f"/{node}", f"/**/{node}") if k in doc), None)


def read_controller_config(path: str | Path | None = None) -> dict[str, Any]:
    """The ``ros__parameters`` of the ``controller`` node in a parameter file (its section
    keyed ``controller``, ``/controller`` or ``/**/controller``, :func:`node_key`)."""
    file = Path(path) if path is not None else config_path()
    try:
        doc = yaml.safe_load(file.read_text())
    except OSError as err:
        raise ConfigError(f"cannot read controller config {file}: {err.strerror}") from err
    except yaml.YAMLError as err:
        raise ConfigError(f"controller config {file} is not valid YAML: {err}") from err
    try:
        params = doc[node_key(doc, "controller")]["ros__parameters"]
    except (TypeError, KeyError):
        raise ConfigError(
            f"controller config {file}: expected 'controller: ros__parameters: ...'"
        ) from None
    if not isinstance(params, dict):
        raise ConfigError(f"controller config {file}: ros__parameters must be a mapping")
    return params


def load_law_params(
    law: str,
    specs: tuple[ParamSpec, ...],
    overrides: Mapping[str, Any] | None = None,
    path: str | Path | None = None,
    n_joints: int = DEFAULT_N_JOINTS,
) -> dict[str, Any]:
    """Defaults of ``law`` from the config file, updated with ``overrides``, validated
    (:func:`load_law_param_sets`)."""
    return load_law_param_sets(law, specs, [overrides], path, n_joints)[0]


def load_law_param_sets(
    law: str,
    specs: tuple[ParamSpec, ...],
    overrides: Sequence[Mapping[str, Any] | None],
    path: str | Path | None = None,
    n_joints: int = DEFAULT_N_JOINTS,
) -> list[dict[str, Any]]:
    """:func:`load_law_params` for each of ``overrides`` (the runs of a batch), the config file
    read once.

    The file's vector values are written for the 3-joint PUMA 560: for an arm of another
    ``n_joints`` they do not apply, so every vector parameter must come from ``overrides``
    (a missing one is a ConfigError naming it and the length expected); its scalar, boolean
    and choice parameters apply to any arm."""
    n = _joint_count(n_joints)
    params = read_controller_config(path)
    section = params.get(law)
    if not isinstance(section, dict):
        raise ConfigError(f"controller config has no section for law {law!r}")
    if n != DEFAULT_N_JOINTS:
        vectors = {s.name for s in specs if s.kind == "vector"}
        section = {k: v for k, v in section.items() if k not in vectors}
    return [validate_params(law, specs, {**section, **(o or {})}, n) for o in overrides]


def read_params_overlay(path: str | Path) -> tuple[str | None, dict[str, dict[str, Any]]]:
    """The law and the law sections of a parameter file given with ``--params-file``.

    The file is a ROS 2 parameter file of the ``controller`` node (``config/controllers.yaml``,
    a ``tde tune`` result): ``controller: ros__parameters: {controller: <law>, <law>: {...}}``.
    It may name only some laws and some of their parameters: it overlays the configuration.
    Returns the ``controller`` entry (None when absent) and ``{law: {name: value}}`` for the
    mappings in it; the callers validate the values against the law's schema.
    """
    params = read_controller_config(path)
    law = params.get("controller")
    if law is not None and not isinstance(law, str):
        raise ConfigError(f"parameter file {path}: controller = {law!r} is not a law's name")
    return law, {k: dict(v) for k, v in params.items() if isinstance(v, dict)}


def params_file_text(
    law: str,
    params: Mapping[str, Any],
    header: Sequence[str] = (),
    *,
    controller: Mapping[str, Any] | None = None,
    plant: Mapping[str, Any] | None = None,
) -> str:
    """A ROS 2 parameter file of the ``controller`` node running ``law`` with ``params`` (a
    validated set), as the node loads it with ``--params-file``: floats keep a decimal point
    (ROS 2 types ``100`` as an integer and refuses it for a double parameter), vectors are
    lists; ``header`` lines become comments. ``controller`` adds other parameters of the
    controller node (joints, trajectory), ``plant`` a section of the ``plant`` node (the
    plant the parameters are meant for). The sections are keyed ``/**/controller`` and
    ``/**/plant``: they apply in any namespace (a plain key only in the root one)."""
    section = {k: list(v) if isinstance(v, tuple) else v for k, v in params.items()}
    doc: dict[str, Any] = {
        "/**/controller": {"ros__parameters": {**dict(controller or {}), "controller": law,
                                               law: section}}
    }  # fmt: skip
    if plant:
        doc["/**/plant"] = {"ros__parameters": dict(plant)}
    comments = "".join(f"# {line}\n" if line else "#\n" for line in header)
    return comments + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)
