"""Cost, constraints and objective of a ``tde tune`` trial (issue 15, item 1).

A trial is a point of the search space run in every scenario of the spec; :func:`score` turns
its rows (the sweep's metrics, one per scenario) into an :class:`Evaluation`: the cost (the
``worst`` or ``mean`` over the scenarios of the spec's metric), the violations and the value
told to the sampler.

Constraints (each a violation >= 0, 0 when met; a trial is feasible when all are 0):

- ``divergence``: per diverged scenario, ``1 + (duration - diverged_at) / duration``;
- ``torque``: ``max(0, late_limit_ratio - 1)``, the command's excess over the drive limits for
  t >= 0.5 s (scenarios with ``effort_limits``, ``constraints.torque_within_limits``);
- ``chattering``: ``max(0, chattering_index / chattering_index_max - 1)`` (if a bound is set);
- ``tde_margin``: ``max(0, tde_margin_min - margin)``, the trial's whole-arm TDE margin over
  the workspace sample short of ``constraints.tde_margin`` (a law with ``alpha``);

the largest over the scenarios of each, summed. TPE takes them as Optuna constraints
(``constraints_func``). Optuna's CMA-ES takes none: its objective is then :func:`penalized`,
``cost`` for a feasible trial and ``PENALTY_BASE + violation`` for an infeasible one, where
:data:`PENALTY_BASE` = 3 pi rad bounds every feasible cost (a run that did not diverge has
|e| <= pi rad at every sample, so each joint's RMS is <= pi): every infeasible trial ranks below
every feasible one, and among themselves by how far they violate. The same value is told to
TPE, so both samplers' stored values read the same way.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from tde_control.errors import TdeControlError
from tde_control.experiments.batch import DIVERGENCE_LIMIT
from tde_control.experiments.tune_spec import TuneSpec

__all__ = ["PENALTY_BASE", "Evaluation", "penalized", "score"]

PENALTY_BASE = 3.0 * DIVERGENCE_LIMIT
"""Bound (rad) of any feasible cost: the objective of an infeasible trial starts here."""


@dataclass(frozen=True)
class Evaluation:
    """A point of the search space evaluated in every scenario.

    ``cost`` is NaN when a scenario diverged; ``value`` is what the sampler is told
    (:func:`penalized`); ``rows`` the sweep rows (metrics) per scenario name.
    """

    cost: float
    violations: dict[str, float]
    value: float
    rows: dict[str, dict[str, Any]]

    @property
    def violation(self) -> float:
        """The sum of the violations (0 for a feasible point)."""
        return float(sum(self.violations.values()))

    @property
    def feasible(self) -> bool:
        """Whether every constraint is met."""
        return self.violation == 0.0


def penalized(cost: float, violation: float) -> float:
    """The objective told to the sampler: ``cost`` when feasible, else ``PENALTY_BASE +
    violation`` (module docstring). A feasible point has a finite cost (the spec checks that
    every window of the metric has samples); anything else is a bug, not a number to tell."""
    if violation > 0.0:
        return PENALTY_BASE + float(violation)
    if not math.isfinite(cost):
        raise TdeControlError(f"a feasible point with the cost {cost!r}: the metric is empty")
    return float(cost)


def score(
    spec: TuneSpec, rows: Mapping[str, Mapping[str, Any]], margin: float | None = None
) -> Evaluation:
    """Cost, violations and objective of one point from its rows (one per scenario) and its
    TDE margin (:meth:`TuneSpec.tde_margin`; None: not constrained)."""
    values, diverge, torque, chatter = [], 0.0, 0.0, 0.0
    for scenario in spec.scenarios:
        row = rows[scenario.name]
        if row["diverged"]:
            diverge = max(diverge, 1.0 + (spec.duration - row["diverged_at"]) / spec.duration)
            values.append(math.nan)
            continue
        values.append(float(row[spec.metric]))
        if spec.torque_within_limits and "effort_limits" in scenario.settings:
            torque = max(torque, float(row["late_limit_ratio"]) - 1.0)
        if spec.chattering_index_max is not None and math.isfinite(row["chattering_index_max"]):
            chatter = max(chatter, row["chattering_index_max"] / spec.chattering_index_max - 1)
    if any(math.isnan(v) for v in values):
        cost = math.nan
    else:
        cost = max(values) if spec.cost == "worst" else float(np.mean(values))
    short = 0.0
    if spec.tde_margin_min is not None and margin is not None:
        short = max(0.0, spec.tde_margin_min - margin)
    violations = {"divergence": diverge, "torque": torque, "chattering": chatter,
                  "tde_margin": short}  # fmt: skip
    total = sum(violations.values())
    rows = {name: dict(row) for name, row in rows.items()}
    return Evaluation(cost, violations, penalized(cost, total), rows)
