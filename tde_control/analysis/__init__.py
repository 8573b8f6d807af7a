"""Analysis: recorded runs and in-process results turned into the paper's tables and figures.

Modules, one concept each:

- :mod:`~tde_control.analysis.runs`: :func:`load_run`, a bag as numpy arrays (state paired with
  its reference);
- :mod:`~tde_control.analysis.metrics`: :func:`compute_metrics`, :func:`analyze_run` and
  :func:`format_table` (RMS windows of Tables 2-3, settling, torque, chattering);
- :mod:`~tde_control.analysis.figures`: paper-style figures of runs and of in-process results;
- :mod:`~tde_control.analysis.report`: :func:`analyze_bags`, several bags into one comparison
  written to a directory (``tde analyze``);
- :mod:`~tde_control.analysis.replay`: :func:`replay`, the recorded law re-run offline on the
  recorded states (``tde replay``).

Reads bags through :mod:`tde_control.bags`; imports no ROS package. The names below are its
public API; each is defined in the module listed above.
"""

from tde_control.analysis.figures import plot_comparison, plot_runs
from tde_control.analysis.metrics import (
    DEFAULT_BAND,
    METRICS,
    RunMetrics,
    analyze_run,
    compute_metrics,
    format_table,
)
from tde_control.analysis.replay import ReplayResult, format_replay, replay
from tde_control.analysis.report import (
    AnalysisResult,
    OutputError,
    analyze_bags,
    default_output_dir,
    write_outputs,
)
from tde_control.analysis.runs import Run, load_run

__all__ = [
    "DEFAULT_BAND",
    "METRICS",
    "AnalysisResult",
    "OutputError",
    "ReplayResult",
    "Run",
    "RunMetrics",
    "analyze_bags",
    "analyze_run",
    "compute_metrics",
    "default_output_dir",
    "format_replay",
    "format_table",
    "load_run",
    "plot_comparison",
    "plot_runs",
    "replay",
    "write_outputs",
]
