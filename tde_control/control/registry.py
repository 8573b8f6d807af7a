"""Building an object by name from a registry (STYLE.md point 4), with one error format."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from tde_control.errors import ConfigError

__all__ = ["build"]


def build(kind: str, registry: Mapping[str, type], name: str, params: Mapping[str, Any]) -> Any:
    """``registry[name](**params)``; an unknown name or parameter raises ConfigError.

    >>> build("friction", {"none": dict}, "coulomb", {})
    Traceback (most recent call last):
    ...
    tde_control.errors.ConfigError: friction = 'coulomb': unknown; valid: none
    """
    try:
        cls = registry[name]
    except (KeyError, TypeError):
        raise ConfigError(
            f"{kind} = {name!r}: unknown; valid: {', '.join(sorted(registry))}"
        ) from None
    try:
        return cls(**params)
    except TypeError as err:
        raise ConfigError(f"{kind} {name!r}: invalid parameters {sorted(params)}: {err}") from err
