"""Several bags analysed into one comparison: metrics, table and figures written to a directory.

:func:`analyze_bags` loads every bag (:func:`~tde_control.analysis.runs.load_run`), computes its
metrics (:func:`~tde_control.analysis.metrics.analyze_run`) and builds one table; with an output
directory it writes ``metrics.json``, ``metrics.csv``, ``table.md`` and the figures
(:func:`~tde_control.analysis.figures.plot_runs`). This is ``tde analyze``.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from tde_control import __version__
from tde_control.analysis.figures import FIGURE_KINDS, plot_runs
from tde_control.analysis.metrics import (
    DEFAULT_BAND,
    METRICS,
    RunMetrics,
    analyze_run,
    format_table,
)
from tde_control.analysis.runs import Run, load_run
from tde_control.errors import ConfigError, TdeControlError

__all__ = ["AnalysisResult", "OutputError", "analyze_bags", "default_output_dir", "write_outputs"]


class OutputError(TdeControlError, OSError):
    """The output directory or one of its files cannot be written."""


@dataclass(frozen=True)
class AnalysisResult:
    """Outcome of :func:`analyze_bags`: the runs, their metrics, the Markdown table and the
    files written (empty without an output directory)."""

    runs: tuple[Run, ...]
    metrics: tuple[RunMetrics, ...]
    table: str
    files: tuple[Path, ...] = ()
    settings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The content of ``metrics.json``."""
        return {
            "tde_control_version": __version__,
            "settings": self.settings,
            "bags": {m.label: m.to_dict() for m in self.metrics},
        }


def default_output_dir(bag: str | Path) -> Path:
    """``<bag>_analysis/`` beside the bag, as ``tde demo`` writes it: ``<dir>_analysis`` for a
    bag directory ``<dir>``, and for an ``.mcap`` file that of its bag directory (or
    ``<file stem>_analysis`` beside the file if it is alone)."""
    path = Path(bag)
    if path.is_file() and (
        path.name == "metadata.yaml" or (path.parent / "metadata.yaml").exists()
    ):
        path = path.parent
    path = path.absolute()
    return path.with_name((path.stem if path.is_file() else path.name) + "_analysis")


def _unique_labels(runs: list[Run]) -> list[Run]:
    counts: dict[str, int] = {}
    for r in runs:
        counts[r.label] = counts.get(r.label, 0) + 1
    out, seen = [], set()
    for r in runs:
        label = r.label if counts[r.label] == 1 else f"{r.label} ({r.path.name})"
        base, i = label, 2
        while label in seen:
            label, i = f"{base} #{i}", i + 1
        seen.add(label)
        out.append(replace(r, label=label))
    return out


def analyze_bags(
    bags: Sequence[str | Path],
    *,
    out: str | Path | None = None,
    figures: bool = True,
    states_topic: str | None = None,
    reference_topic: str | None = None,
    namespace: str | None = None,
    joints: Sequence[str] | None = None,
    window: tuple[float, float] | None = None,
    band: float = DEFAULT_BAND,
    chatter_from: float = 1.0,
    torque: str = "auto",
    include_last: bool = False,
    allow_truncated: bool = False,
) -> AnalysisResult:
    """Load every bag, compute its metrics, build one comparison table; with ``out``, write
    ``metrics.json``, ``metrics.csv``, ``table.md`` and (``figures``) ``tracking.png``,
    ``error.png``, ``torque.png`` there.

    Every bag must have the joints of the first (mapped by name). Options as in
    :func:`load_run` and :func:`compute_metrics`.
    """
    if not bags:
        raise ConfigError("analyze: no bag given")
    runs: list[Run] = []
    for bag in bags:
        run = load_run(
            bag, states_topic=states_topic, reference_topic=reference_topic,
            namespace=namespace,
            joints=joints if joints is not None else (runs[0].joints if runs else None),
            torque=torque, include_last=include_last, allow_truncated=allow_truncated,
        )  # fmt: skip
        runs.append(run)
    runs = _unique_labels(runs)
    metrics = tuple(
        analyze_run(r, window=window, band=band, chatter_from=chatter_from) for r in runs
    )
    settings = {
        "states_topic": states_topic,
        "reference_topic": reference_topic,
        "namespace": namespace,
        "window": list(window) if window is not None else None,
        "band": band,
        "chatter_from": chatter_from,
        "torque": torque,
        "include_last": include_last,
    }
    result = AnalysisResult(tuple(runs), metrics, format_table(metrics), (), settings)
    if out is None:
        return result
    files = write_outputs(result, Path(out), figures=figures)
    return AnalysisResult(result.runs, metrics, result.table, tuple(files), settings)


def write_outputs(result: AnalysisResult, out: Path, *, figures: bool = True) -> list[Path]:
    """Write ``metrics.json``, ``metrics.csv``, ``table.md`` (and the figures) into ``out``."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        files = [out / "metrics.json", out / "metrics.csv", out / "table.md"]
        files[0].write_text(json.dumps(result.to_dict(), indent=2, allow_nan=False) + "\n")
        with open(files[1], "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["label", "bag", "controller", "joint", *METRICS])
            for m in result.metrics:
                for joint, values in m.joints.items():
                    writer.writerow(
                        [m.label, str(m.path), m.controller, joint]
                        + ["" if not math.isfinite(values[k]) else repr(values[k]) for k in METRICS]
                    )
        files[2].write_text(_table_document(result))
        if figures:
            for kind in FIGURE_KINDS:
                files.append(plot_runs(kind, result.runs, out / f"{kind}.png"))
    except OSError as err:
        raise OutputError(f"cannot write the analysis into {out}: {err.strerror or err}") from err
    return files


def _table_document(result: AnalysisResult) -> str:
    return (
        "# Bag analysis\n\nGenerated by `tde analyze` (tde_control "
        f"{__version__}); definitions in docs/analysis.md.\n\n{result.table}"
    )
