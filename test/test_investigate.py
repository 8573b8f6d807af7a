"""``benchmarks/investigate.py`` reproduces, bit for bit, what it printed before the layout change.

The snapshot ``test/data/investigate_snapshot.json`` was written by :func:`snapshot` at commit
930c4389ea1c (before issue 12 moved the modules and replaced investigate's run-time patching of
``make_law`` by the public ``accel_estimator`` extension point), with every run capped at
``MAX_DURATION`` seconds. It holds the ``collapse`` section as printed and the full-precision
summaries of runs that use every estimator variant (SOED gains and input, delayed backward
difference, friction-blind oracle) with both frictions and both TDE variants. Floats are stored
by ``repr``, so equal JSON text means bit-identical numbers.

Since issue 22 the FOTSMC-PID and FOTSMC steps are compiled kernels that call the C library's
``tanh`` instead of numpy's (they differ in the last bit for about a quarter of arguments, see
``tde_control/control/laws/fotsmc_pid.py``): the summaries' floats are now compared to
``RTOL`` (the largest change measured: 2.3e-14 relative, a peak torque of a SOED run), every
other value, the collapse text included, still exactly. Keys the summaries gained after the
snapshot (:data:`ADDED`) are left out of the comparison.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import math
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
SNAPSHOT = Path(__file__).parent / "data" / "investigate_snapshot.json"
MAX_DURATION = 0.5
RTOL = 1e-12
ADDED = {"chattering_after_1s"}  # tracking_metrics' keys added after the snapshot (issue 31)


def _investigate() -> Any:
    path = ROOT / "benchmarks" / "investigate.py"
    spec = importlib.util.spec_from_file_location("investigate", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["investigate"] = module
    spec.loader.exec_module(module)
    return module


def _cases(inv: Any) -> list[Any]:
    hooks = [
        ("soed", 20.0, 5.0, 5.0, "position"),
        ("soed", *inv.levant_gains(1e4, "velocity"), "velocity"),
        ("delay", 1),
        ("delay", 2),
        ("friction_blind",),
    ]
    return [
        inv.case(f"{hook[0]}/{i}/{st}/{fr}", {"second_tde": st}, friction=fr, hook=hook)
        for i, hook in enumerate(hooks)
        for st in (True, False)
        for fr in inv.FRICTIONS
    ]


def snapshot() -> dict[str, Any]:
    """The collapse section's text and the summaries of :func:`_cases`, runs capped."""
    inv = _investigate()
    inv.MAX_DURATION = MAX_DURATION
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        inv.section_collapse(1)
    runs = {}
    for c in _cases(inv):
        summary = inv.run(c)
        summary.pop("case")
        runs[c.label] = {k: v for k, v in summary.items() if k not in ADDED}
    return {"collapse": out.getvalue(), "runs": runs}


def test_investigate_reproduces_the_snapshot() -> None:
    expected = json.loads(SNAPSHOT.read_text())
    got = json.loads(json.dumps(snapshot()))
    assert got["collapse"] == expected["collapse"]
    assert sorted(got["runs"]) == sorted(expected["runs"])
    for label, summary in expected["runs"].items():
        _assert_same(got["runs"][label], summary, label)


def _assert_same(got: Any, expected: Any, where: str) -> None:
    """Equal structure and values, floats within :data:`RTOL` (NaN equal to NaN)."""
    if isinstance(expected, dict):
        assert sorted(got) == sorted(expected), where
        for key, value in expected.items():
            _assert_same(got[key], value, f"{where}/{key}")
    elif isinstance(expected, list):
        assert isinstance(got, list) and len(got) == len(expected), where
        for i, (a, b) in enumerate(zip(got, expected, strict=True)):
            _assert_same(a, b, f"{where}[{i}]")
    elif isinstance(expected, float):
        assert isinstance(got, float), where
        assert (
            got == expected
            or math.isclose(got, expected, rel_tol=RTOL)
            or (math.isnan(got) and math.isnan(expected))
        ), f"{where}: {got!r} != {expected!r}"
    else:
        assert got == expected, where
