"""Experiments: closed loops run in one process, and the studies built on them.

- :mod:`~tde_control.experiments.sim`: :func:`simulate`, plant + law + reference at a fixed period
  (``tde sim``), and :func:`tracking_metrics`, the RMS windows of Tables 2-3;
- :mod:`~tde_control.experiments.paper`: the paper's six runs and our recommended configuration,
  with Tables 2-3 and Figures 2-7 (``tde paper``);
- :mod:`~tde_control.experiments.batch`: :func:`simulate_batch`, B loops advanced together;
- :mod:`~tde_control.experiments.sweep`: the runs of a spec on Dask (``tde sweep``);
- :mod:`~tde_control.experiments.tune`: a law's parameters tuned by Optuna (``tde tune``).

Uses the control core and the plant (``sim_plant``), and :mod:`tde_control.analysis` for
figures; imports no ROS package. The names below are its public API.
"""

from tde_control.experiments.sim import SimResult, simulate, tracking_metrics

__all__ = ["SimResult", "simulate", "tracking_metrics"]
