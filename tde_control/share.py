"""The package's share directory (``config/``, ``models/``): the source tree in a checkout (an
editable install, so edits take effect at once), ``share/tde_control`` of an installed package
(``colcon build``), found through ``ament_index_python``."""

from __future__ import annotations

from pathlib import Path

__all__ = ["package_share"]

_SOURCE = Path(__file__).resolve().parents[1]


def package_share() -> Path:
    """The directory that holds ``package.xml``, ``config/`` and ``models/``."""
    if (_SOURCE / "package.xml").is_file():
        return _SOURCE
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("tde_control"))
    except (ImportError, LookupError, OSError):  # no ROS, package not indexed, no prefix path
        return _SOURCE
