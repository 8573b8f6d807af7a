"""Metrics of many closed loops accumulated step by step, in memory O(runs) (issue 13, item 2).

A sweep of 10,000 runs of 20 s cannot keep 10,000 x 20,000 samples. :class:`RunningMetrics`
keeps per run only running sums, maxima and the few flags the definitions need, for any batch
shape ``(B,)`` of runs with 3 joints each, and gives at the end the same numbers as the full
traces would (``test/test_running_metrics.py`` checks them against
:func:`~tde_control.experiments.sim.tracking_metrics` and
:func:`~tde_control.analysis.metrics.compute_metrics`, to rounding):

- ``rms`` (whole run), ``rms_second_half`` (``t >= duration / 2``), ``rms_after_1s``,
  ``rms_after_2s`` (``t >= s``), per joint, and ``rms_sum`` (sum over joints of ``rms``);
- ``peak_torque`` and ``peak_applied``: max |commanded| and |applied| torque per joint;
- ``peak_torque_late``: max |commanded| torque over ``t >= late_from`` (default
  :data:`LATE_FROM`, after the start-up transient) per joint, and ``late_limit_ratio``: its
  largest ratio to the run's ``effort_limits`` over the joints (> 1: the law still asks for more
  than the drives give after the transient; NaN without limits or without a sample there);
- ``saturated_fraction``: share of samples whose command exceeds ``effort_limits`` on some
  joint (NaN without limits);
- ``chattering_index``: mean ``|tau_k - tau_(k-1)|`` of the command over ``t_k >=
  chatter_from`` per joint (docs/afontsmc.md section 3, as ``compute_metrics``);
- ``settling_time``: the first sample time after which ``|e| <= band`` for the rest of the run
  (0 if never outside, NaN if it ends outside);
- ``diverged`` and ``diverged_at`` (s), as the loop reports them.

A run that diverged is frozen: :meth:`RunningMetrics.update` takes a mask of the runs still
going, and samples of the others are not counted (the diverging sample itself is, as
``simulate`` keeps it). Non-finite torques are left out of the torque metrics, as in
``compute_metrics``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tde_control.compiled import jit
from tde_control.errors import ConfigError

__all__ = ["LATE_FROM", "RunningMetrics"]

LATE_FROM = 0.5
"""Start (s) of the span of ``peak_torque_late``: a command beyond the drive limits after it is
more than the start-up transient (the torque constraint of ``tde tune``)."""

_FloatArray = NDArray[np.float64]


class RunningMetrics:
    """Running sums of ``runs`` closed loops of n joints (arrays of shape ``(runs, n)``).

    Parameters
    ----------
    runs : int
        Number of runs B (>= 1).
    duration : float
        Run length (s): the second half is ``t >= duration / 2``.
    skip : tuple of float
        Start times of the ``rms_after_<s>s`` windows.
    band : float
        Settling band (rad).
    chatter_from : float
        Start of the chattering span (s).
    effort_limits : array_like, optional
        Per-run or common drive limits (N m), shape (n,) or (B, n), for ``saturated_fraction``
        and ``late_limit_ratio``.
    late_from : float
        Start of the span of ``peak_torque_late`` (s).
    n_joints : int
        Joints per run (default 3).
    """

    def __init__(
        self,
        runs: int,
        duration: float,
        *,
        skip: tuple[float, ...] = (1.0, 2.0),
        band: float = 0.01,
        chatter_from: float = 1.0,
        effort_limits: ArrayLike | None = None,
        late_from: float = LATE_FROM,
        n_joints: int = 3,
    ) -> None:
        if isinstance(runs, bool) or not isinstance(runs, int | np.integer) or runs < 1:
            raise ConfigError(f"runs = {runs!r}: must be an integer >= 1")
        if not (np.isfinite(duration) and duration > 0):
            raise ConfigError(f"duration = {duration!r}: must be > 0 (s)")
        if not (np.isfinite(band) and band > 0):
            raise ConfigError(f"band = {band!r}: must be > 0 (rad)")
        if isinstance(n_joints, bool) or not isinstance(n_joints, int | np.integer) or n_joints < 1:
            raise ConfigError(f"n_joints = {n_joints!r}: must be an integer >= 1")
        shape = (int(runs), int(n_joints))
        self.runs, self.duration = int(runs), float(duration)
        self.skip, self.band, self.chatter_from = tuple(skip), float(band), float(chatter_from)
        # No limits: +inf, which no finite torque exceeds (the results say NaN, see result()).
        self._has_limits = effort_limits is not None
        self._limits = np.ascontiguousarray(
            np.broadcast_to(np.asarray(effort_limits if self._has_limits else np.inf, float),
                            shape)
        )  # fmt: skip
        # Window start times: whole run, second half, skips.
        self._start_times = np.array((0.0, 0.5 * self.duration, *self.skip))
        self._everyone = np.ones(self.runs, dtype=bool)
        self._sq = np.zeros((len(self._start_times), *shape))
        self._n = np.zeros((len(self._start_times), self.runs))
        self._peak_cmd = np.full(shape, np.nan)
        self._peak_applied = np.full(shape, np.nan)
        self.late_from = float(late_from)
        self._peak_late = np.full(shape, np.nan)
        self._saturated = np.zeros(self.runs)
        self._chatter_sum = np.zeros(shape)
        self._chatter_n = np.zeros(shape)
        self._prev_tau = np.full(shape, np.nan)
        self._settle = np.zeros(shape)
        self._outside = np.zeros(shape, dtype=bool)

    @property
    def samples(self) -> _FloatArray:
        """Samples counted per run (those of the whole-run window)."""
        return self._n[0]

    def update(
        self,
        t: float,
        e: _FloatArray,
        tau_cmd: _FloatArray,
        tau_applied: _FloatArray,
        active: NDArray[np.bool_] | None = None,
    ) -> None:
        """Add the sample at time ``t`` (s) of every run in ``active`` (default: all):
        error ``e``, commanded and applied torque, each of shape (runs, n).

        One compiled pass over the runs and joints (:func:`_accumulate`, issue 22: ~40 numpy
        operations per sample before, most of a single run's loop)."""
        on = self._everyone if active is None else np.asarray(active, bool)
        _accumulate(
            float(t), e, tau_cmd, tau_applied, on, self._start_times, self._sq, self._n,
            self._peak_cmd, self._peak_applied, self._peak_late, float(t) >= self.late_from,
            self._limits, self._saturated, float(t) >= self.chatter_from, self._chatter_sum,
            self._chatter_n, self._prev_tau, self._settle, self._outside, self.band,
        )  # fmt: skip

    def result(self, diverged_at: ArrayLike | None = None) -> dict[str, _FloatArray]:
        """The metrics of the module docstring, arrays of shape (runs, n) or (runs,).

        ``diverged_at`` (s, NaN for a run that completed) is passed through with ``diverged``.
        """
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.sqrt(self._sq / self._n[..., None])  # NaN for an empty window
            out: dict[str, _FloatArray] = {"rms": rms[0], "rms_second_half": rms[1]}
            for w, s in enumerate(self.skip):
                out[f"rms_after_{s:g}s"] = rms[2 + w]
            out["rms_sum"] = rms[0].sum(axis=1)
            out["peak_torque"] = self._peak_cmd.copy()
            out["peak_applied"] = self._peak_applied.copy()
            out["peak_torque_late"] = self._peak_late.copy()
            late = np.isfinite(self._peak_late).any(axis=1)
            out["late_limit_ratio"] = (
                np.where(late, np.nanmax(np.nan_to_num(self._peak_late) / self._limits, 1), np.nan)
                if self._has_limits
                else np.full(self.runs, np.nan)
            )
            out["saturated_fraction"] = (
                self._saturated / self.samples if self._has_limits else np.full(self.runs, np.nan)
            )
            out["chattering_index"] = np.where(
                self._chatter_n > 0, self._chatter_sum / self._chatter_n, np.nan
            )
        out["settling_time"] = np.where(self._outside, np.nan, self._settle)
        at = np.full(self.runs, np.nan) if diverged_at is None else np.asarray(diverged_at, float)
        out["diverged"] = np.isfinite(at)
        out["diverged_at"] = at
        return out


@jit
def _accumulate(  # type: ignore[no-untyped-def]
    t, e, tau_cmd, tau_applied, on, start_times, sq, n, peak_cmd, peak_applied, peak_late,
    late, limits, saturated, chatter, chatter_sum, chatter_n, prev_tau, settle, outside, band,
):  # fmt: skip
    """The sample at ``t`` of the runs ``on`` into the accumulators (in place), element by
    element in the order of the definitions (module docstring): the windows' squared errors and
    counts, the peaks (a NaN peak takes the first finite value; ``late``: the late peak too),
    the saturated samples, the chattering sums (``chatter``: t >= chatter_from), the previous
    command, and the settling time from the band test of the previous sample."""
    runs, joints = e.shape
    for r in range(runs):
        if not on[r]:
            continue
        for w in range(start_times.size):
            if t >= start_times[w]:
                for j in range(joints):
                    sq[w, r, j] += e[r, j] * e[r, j]
                n[w, r] += 1.0
        over = False
        for j in range(joints):
            a = abs(tau_cmd[r, j])
            if math.isfinite(a) and not a <= peak_cmd[r, j]:
                peak_cmd[r, j] = a
            if late and math.isfinite(a) and not a <= peak_late[r, j]:
                peak_late[r, j] = a
            b = abs(tau_applied[r, j])
            if math.isfinite(b) and not b <= peak_applied[r, j]:
                peak_applied[r, j] = b
            over = over or a > limits[r, j]
            if chatter:
                d = abs(tau_cmd[r, j] - prev_tau[r, j])
                if math.isfinite(d):
                    chatter_sum[r, j] += d
                    chatter_n[r, j] += 1.0
            prev_tau[r, j] = tau_cmd[r, j]
            if outside[r, j]:
                settle[r, j] = t
            outside[r, j] = not abs(e[r, j]) <= band
        if over:
            saturated[r] += 1.0
