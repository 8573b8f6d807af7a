"""Model files: where a ``model`` parameter points, and the integrators a model file may use.

Apart from :mod:`sim_plant.plants` (which picks the plant) and :mod:`sim_plant.mujoco_plant`
(which loads the file), so that neither imports the other to find a file.
"""

from __future__ import annotations

from pathlib import Path

from tde_control.errors import ConfigError
from tde_control.share import package_share

__all__ = ["INTEGRATOR_NAMES", "PACKAGE_PREFIX", "resolve_model_path"]

PACKAGE_PREFIX = "package://tde_control/"
# MuJoCo's integrators by their MJCF names (test_mujoco_plant checks them against MuJoCo's)
INTEGRATOR_NAMES = ("RK4", "Euler", "implicit", "implicitfast")


def resolve_model_path(model: str | Path) -> Path:
    """The file named by a ``model`` parameter: an absolute path, a path relative to the
    working directory, or ``package://tde_control/<path>`` (the package's share directory:
    the source tree in a checkout, ``share/tde_control`` when installed)."""
    text = str(model)
    if text.startswith("package://"):
        if not text.startswith(PACKAGE_PREFIX):
            raise ConfigError(f"model = {text!r}: only {PACKAGE_PREFIX}<path> is known")
        return package_share() / text[len(PACKAGE_PREFIX) :]
    return Path(text).expanduser().resolve()
