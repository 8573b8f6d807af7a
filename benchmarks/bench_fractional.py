"""Benchmark of the fractional operators (issue 6, part 1): full vs bounded memory.

Three figures, for the operators the laws use (tde_control.control.fractional, DESIGN.md 3.1):

- cost per step of ``GrunwaldLetnikov`` (full memory, the reference) and
  ``BoundedGrunwaldLetnikov`` (exact recent weights + sum of exponentials) after 1 s, 60 s
  and 3600 s of history at 1 kHz (``quick``: 1 s, 5 s, 20 s). The history is put in place with
  ``load()`` (3.6 million samples per channel at 3600 s), then single steps are timed;
- accuracy of bounded against full memory over a run of the paper trajectory (60 s; ``quick``:
  5 s), for ``J`` and for its backward difference ``(J_k - J_{k-1}) / h``, relative to the
  scale of each signal (max |full-memory value| over the run, and over t >= 1 s, after the
  start-up transient of the RL operators);
- the cost of ``differint.GL`` (PyPI differint 1.0, FFT over the whole history) for the same
  value, the GL sum at the last point of a k-sample history, as a multiple of one step.

The operator inputs come from ``tde_control.experiments.sim.simulate`` runs of each law under
Stribeck friction with the default configuration, rebuilt from the tracking error as each law's
``seed()`` does: FOTSMC-PID ``I^0.1`` of ``S = e + K I_int`` (and ``D^0.9 S``); FOTSMC
``D^0.1`` of ``sig(e, 1.9)`` (and ``D^1.1``); AFONTSMC ``D^0.1`` of ``x - x(0)``,
``x = (e, sig(e, gm))``, 6 channels (and ``D^1.1``).

Registered in ``benchmarks/run.py`` as ``bench_fractional``; it also runs alone and then prints
its table: ``python benchmarks/bench_fractional.py [--quick]``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from harness import Result, summarize, time_calls  # benchmarks/ is on sys.path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

__all__ = ["accuracy", "bench_fractional", "operator_inputs"]

H = 1e-3
TARGET_COST = "bounded <= full at t = 1 s; bounded(3600 s) <= 1.2 bounded(1 s) (issue 6)"
TARGET_ACCURACY = "<= 1e-7 of the signal's scale (issue 6)"


def operator_inputs(duration: float) -> dict[str, tuple[float, bool, np.ndarray]]:
    """``{law: (order, caputo, samples (n, channels))}`` from a ``duration`` s paper run of each
    law (Stribeck friction, default configuration), as the law feeds its GL operator."""
    from tde_control.experiments.sim import simulate

    out: dict[str, tuple[float, bool, np.ndarray]] = {}
    for law in ("fotsmc_pid", "fotsmc", "afontsmc"):
        r = simulate(law, "stribeck", duration)
        p = r.settings["law_params"]
        e = r.q - r.ref_q
        if law == "fotsmc_pid":
            k_gain = np.array(p["K"])
            sig_e = np.abs(e) ** (p["lam"] - 1.0) * e
            i0 = -e[0] / k_gain if p["integral_init"] == "surface" else np.zeros(3)
            i_int = np.cumsum(np.vstack((i0, H * sig_e)), axis=0)[:-1]
            out[law] = (p["gamma"] - 1.0, p["fractional"] == "caputo", e + k_gain * i_int)
        elif law == "fotsmc":
            sig_e = np.abs(e) ** (p["lam"] - 1.0) * e
            out[law] = (p["gamma"], p["fractional"] == "caputo", sig_e)
        else:
            x = np.hstack((e, np.sign(e) * np.abs(e) ** p["gm"]))
            out[law] = (p["order"], True, x)
    return out


def accuracy(order: float, caputo: bool, samples: np.ndarray) -> dict[str, float]:
    """Max |bounded - full| of ``J`` and of the backward difference ``D`` over every step,
    relative to the scale max |full|: over the run (``j``, ``d``) and over t >= 1 s
    (``j_1s``, ``d_1s``); also the scales themselves."""
    from tde_control.control.fractional import BoundedGrunwaldLetnikov, GrunwaldLetnikov

    n, channels = samples.shape
    full = GrunwaldLetnikov(order, H, channels, caputo=caputo, initial_capacity=n)
    bounded = BoundedGrunwaldLetnikov(order, H, channels, caputo=caputo)
    j_full, j_bounded = np.empty((n, channels)), np.empty((n, channels))
    d_full, d_bounded = np.empty((n, channels)), np.empty((n, channels))
    for k, row in enumerate(samples):
        j_full[k] = full.step(row)
        d_full[k] = full.backward_difference()
        j_bounded[k] = bounded.step(row)
        d_bounded[k] = bounded.backward_difference()
    late = slice(min(n - 1, round(1.0 / H)), None)
    out = {}
    for name, a, b in (("j", j_full, j_bounded), ("d", d_full, d_bounded)):
        error = np.abs(a - b)
        out[name] = float(error.max() / np.abs(a).max())
        out[f"{name}_1s"] = float(error[late].max() / np.abs(a[late]).max())
        out[f"{name}_scale"] = float(np.abs(a).max())
        out[f"{name}_scale_1s"] = float(np.abs(a[late]).max())
    return out


def _history(n: int, channels: int) -> np.ndarray:
    """A paper-shaped signal (offset + decaying transient + the trajectory's two sinusoids)."""
    t = np.arange(n) * H
    base = 0.05 + 0.25 * np.exp(-t / 0.5) + 0.02 * np.sin(0.7 * t) + 0.01 * np.cos(0.5 * t - 0.2)
    return np.repeat(base[:, None], channels, axis=1) * (1.0 + 0.1 * np.arange(channels))


def _operator(memory: str, order: float, channels: int, caputo: bool, k: int, spare: int) -> Any:
    """An operator of ``memory`` kind with a ``k``-sample history loaded (room for ``spare``)."""
    from tde_control.control.fractional import BoundedGrunwaldLetnikov, GrunwaldLetnikov

    if memory == "full":
        op = GrunwaldLetnikov(order, H, channels, caputo, initial_capacity=k + spare + 1)
    else:
        op = BoundedGrunwaldLetnikov(order, H, channels, caputo)
    op.load(_history(k, channels))
    return op


def _step_cost(memory: str, order: float, channels: int, caputo: bool,
               k: int, n: int) -> tuple[Any, int]:  # fmt: skip
    """Per-step times (us) of ``n`` steps after a ``k``-sample history, and the state bytes."""
    warmup = max(1, n // 10)
    op = _operator(memory, order, channels, caputo, k, n + warmup)
    x = np.linspace(0.01, 0.03, channels)
    return time_calls(lambda: op.step(x), n, warmup), op.nbytes


def _interleaved_bounded_costs(order: float, channels: int, caputo: bool,
                               ks: tuple[int, ...], n: int,
                               rounds: int = 10) -> dict[int, tuple[Any, int]]:  # fmt: skip
    """Like :func:`_step_cost` for bounded memory at every history length of ``ks``, timed in
    ``rounds`` alternating blocks of ``n / rounds`` steps: a drift of the machine's speed
    (frequency, a neighbour's load) then affects every length alike, which matters for the
    ratio of two ~3 us figures."""
    ops = {k: _operator("bounded", order, channels, caputo, k, 0) for k in ks}
    x = np.linspace(0.01, 0.03, channels)
    block = max(1, n // rounds)
    samples: dict[int, list[Any]] = {k: [] for k in ks}
    for _ in range(rounds):
        for k, op in ops.items():
            samples[k].append(time_calls(lambda op=op: op.step(x), block, max(1, block // 10)))
    return {k: (np.concatenate(samples[k]), ops[k].nbytes) for k in ks}


def bench_fractional(quick: bool) -> list[Any]:
    """Cost per step (full vs bounded at three history lengths), 60 s accuracy on the paper
    run, and the cost of differint for the same value (see the module docstring)."""
    import differint.differint as differint

    seconds = (1, 5, 20) if quick else (1, 60, 3600)
    n = 200 if quick else 5000
    configs = {  # law: (order, channels, caputo) of its GL operator (default configuration)
        "fotsmc_pid": (-0.1, 3, False),
        "fotsmc": (0.1, 3, False),
        "afontsmc": (0.1, 6, True),
    }
    results = []
    medians: dict[tuple[str, str, int], float] = {}
    for law, (order, channels, caputo) in configs.items():
        bounded = _interleaved_bounded_costs(
            order, channels, caputo, tuple(round(s / H) for s in seconds), n
        )
        for memory in ("full", "bounded"):
            if memory == "full" and law != "fotsmc_pid":
                continue  # full memory grows the same way for every operator
            for s in seconds:
                k = round(s / H)
                if memory == "bounded":
                    samples, nbytes = bounded[k]
                else:  # a step of full memory after an hour reads ~100 MB: fewer repetitions
                    reps = n if k <= 60_000 else max(20, n // 20)
                    samples, nbytes = _step_cost(memory, order, channels, caputo, k, reps)
                medians[(law, memory, s)] = float(np.median(samples))
                results.append(
                    summarize(
                        f"GL step, {memory} memory, {law} operator (order {order:g}, "
                        f"{channels} ch), t = {s:g} s", samples, TARGET_COST,
                        note=f"{nbytes / 1e6:.3g} MB of state",
                    )
                )  # fmt: skip
    first, last = seconds[0], seconds[-1]
    for law in configs:
        ratio = medians[(law, "bounded", last)] / medians[(law, "bounded", first)]
        results.append(
            Result(
                f"bounded GL step cost, {law}, t = {last:g} s / t = {first:g} s", 0, 0, 0, 0, 1,
                "<= 1.2 (issue 6)", value=f"{ratio:.2f}",
            )
        )  # fmt: skip
    ratio = medians[("fotsmc_pid", "bounded", first)] / medians[("fotsmc_pid", "full", first)]
    results.append(
        Result(
            f"bounded / full GL step cost at t = {first:g} s, fotsmc_pid", 0, 0, 0, 0, 1,
            "<= 1 (issue 6)", value=f"{ratio:.2f}",
        )
    )  # fmt: skip

    duration = 5.0 if quick else 60.0
    for law, (order, caputo, samples) in operator_inputs(duration).items():
        a = accuracy(order, caputo, samples)
        for key, what in (("j", f"J = D^{order:g}"), ("d", f"D^{order + 1:g} (backward diff.)")):
            results.append(
                Result(
                    f"bounded vs full, {duration:g} s paper run, {law}: {what}", 0, 0, 0, 0, 1,
                    TARGET_ACCURACY, value=f"{a[key]:.1e}",
                    note=(
                        f"max error / max |full| = {a[key]:.1e} (scale {a[key + '_scale']:.3g}); "
                        f"over t >= 1 s {a[key + '_1s']:.1e} (scale {a[key + '_scale_1s']:.3g})"
                    ),
                )
            )  # fmt: skip

    ks = (1000, 5000) if quick else (1000, 60_000, 3_600_000)
    for k in ks:
        t_end = (k - 1) * H  # differint's grid: linspace(0, t_end, k), step H
        f = _history(k, 3)
        ours = _step_cost("bounded", -0.1, 3, False, k - 1, n)[0]
        reps = 5 if k <= 60_000 else 1
        t0 = time.perf_counter()
        for _ in range(reps):
            theirs = [differint.GL(-0.1, f[:, c], 0.0, t_end, k)[-1] for c in range(3)]
        wall_us = (time.perf_counter() - t0) / reps * 1e6
        op = _full_value(f)
        agree = float(np.max(np.abs(np.array(theirs) / op - 1.0)))
        results.append(
            Result(
                f"differint.GL (last point, 3 channels) / bounded step, k = {k}", 0, 0, 0, 0, 1,
                "report (issue 6)", value=f"{wall_us / float(np.median(ours)):.0f}x",
                note=(
                    f"differint {wall_us / 1e3:.3g} ms vs {np.median(ours):.1f} us; its value "
                    f"agrees with full memory to {agree:.0e}"
                ),
            )
        )  # fmt: skip
    return results


def _full_value(f: np.ndarray) -> np.ndarray:
    """Full-memory J at the last sample of ``f`` (order -0.1), the reference for differint."""
    from tde_control.control.fractional import GrunwaldLetnikov

    op = GrunwaldLetnikov(-0.1, H, f.shape[1], initial_capacity=f.shape[0])
    op.load(f)
    return op.value


if __name__ == "__main__":
    for r in bench_fractional("--quick" in sys.argv[1:]):
        if r.value:
            print(f"{r.name}: {r.value}  ({r.note}; target {r.target})")
        else:
            print(
                f"{r.name}: median {r.median_us:.1f} us, p90 {r.p90_us:.1f}, p99 {r.p99_us:.1f} "
                f"(n = {r.n}; {r.note})"
            )
