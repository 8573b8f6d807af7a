"""``benchmarks/investigate.py`` reproduces, bit for bit, what it printed before the layout change.

The snapshot ``test/data/investigate_snapshot.json`` was written by :func:`snapshot` at commit
930c4389ea1c (before issue 12 moved the modules and replaced investigate's run-time patching of
``make_law`` by the public ``accel_estimator`` extension point), with every run capped at
``MAX_DURATION`` seconds. It holds the ``collapse`` section as printed and the full-precision
summaries of runs that use every estimator variant (SOED gains and input, delayed backward
difference, friction-blind oracle) with both frictions and both TDE variants. Floats are stored
by ``repr``, so equal JSON text means bit-identical numbers.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
SNAPSHOT = Path(__file__).parent / "data" / "investigate_snapshot.json"
MAX_DURATION = 0.5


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
        runs[c.label] = summary
    return {"collapse": out.getvalue(), "runs": runs}


def test_investigate_reproduces_the_snapshot() -> None:
    expected = json.loads(SNAPSHOT.read_text())
    got = json.loads(json.dumps(snapshot()))
    assert got["collapse"] == expected["collapse"]
    assert sorted(got["runs"]) == sorted(expected["runs"])
    for label, summary in expected["runs"].items():
        assert json.dumps(got["runs"][label], sort_keys=True) == json.dumps(
            summary, sort_keys=True
        ), label
