"""Arms of n joints written for the tests (MJCF text), and law gains for any n."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tde_control.control.laws import LAWS
from tde_control.control.parameters import load_law_params


def chain_mjcf(n: int, *, armature: float = 1.0, actuator: bool = False) -> str:
    """A serial chain of n hinge joints (first about z, the others about y), capsule links of
    1 kg and 0.25 m, ``armature`` kg m^2 per joint, gravity on; optionally a position servo on
    the first joint (to check that the file's actuators are disabled by default)."""
    body = ""
    for i in range(n, 0, -1):
        axis = "0 0 1" if i == 1 else "0 1 0"
        pos = "0 0 0" if i == 1 else "0.25 0 0"
        body = (
            f'<body name="link{i}" pos="{pos}">'
            f'<joint name="j{i}" type="hinge" axis="{axis}" armature="{armature}"/>'
            f'<geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.03" mass="1"/>{body}</body>'
        )
    servo = '<actuator><position joint="j1" kp="500"/></actuator>' if actuator else ""
    return (
        f'<mujoco model="chain{n}"><option timestep="0.001"/>'
        f"<worldbody>{body}</worldbody>{servo}</mujoco>"
    )


def write_chain(directory: Path, n: int, **kwargs: Any) -> Path:
    path = directory / f"chain{n}.xml"
    path.write_text(chain_mjcf(n, **kwargs))
    return path


def gains_for(controller: str, n: int) -> dict[str, Any]:
    """The law's Table 1 values with each vector as one number (its first joint's), which
    the schema puts on every one of n joints."""
    defaults = load_law_params(controller, LAWS[controller].SPECS)
    return {s.name: defaults[s.name][0] for s in LAWS[controller].SPECS if s.kind == "vector"}


def shared_fixture(relative: str) -> Path:
    """A file of the project's shared fixtures (``../shared/fixtures`` beside the checkout, or
    ``$TDE_SHARED_FIXTURES``, or this machine's ``/work/shared/fixtures``); model files written
    by others are read from there, not copied into the repository. Skips the test when absent."""
    import os

    import pytest

    root = Path(__file__).resolve().parents[1]
    candidates = (
        [Path(os.environ["TDE_SHARED_FIXTURES"])] if "TDE_SHARED_FIXTURES" in os.environ else []
    )
    candidates += [root.parent / "shared" / "fixtures", Path("/work/shared/fixtures")]
    for base in candidates:
        if (base / relative).is_file():
            return base / relative
    pytest.skip(f"the shared fixture {relative} is not on this machine")
