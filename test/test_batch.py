"""The batched engine: run i of a batch is `simulate` with run i's settings, bit for bit.

64 random settings per law (gains, orders, exponents, friction on or off and scaled, effort
limits, payload, initial position, measurement noise and command latency), every law of LAWS,
both fractional memories; a diverging run is frozen and flagged while the others go on."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from sim_plant.batch import BatchSimulator
from sim_plant.friction import make_friction
from sim_plant.simulator import PAPER_INITIAL_POSITION, Simulator
from tde_control.control.laws import LAWS, make_law
from tde_control.control.parameters import load_law_params
from tde_control.errors import ConfigError
from tde_control.experiments.batch import LoopRun, simulate_batch
from tde_control.experiments.sim import simulate, tracking_metrics

DURATION = 0.35  # 350 steps: past the first fold of bounded memory (sample 321)
FIELDS = ("q", "qd", "tau_cmd", "tau_applied")


def _random_gains(controller: str, rng: np.random.Generator) -> dict[str, Any]:
    """Each numeric law parameter scaled by a random factor per joint (orders and exponents
    drawn inside their schema ranges)."""
    defaults = load_law_params(controller, LAWS[controller].SPECS)
    out: dict[str, Any] = {}
    for spec in LAWS[controller].SPECS:
        value = defaults[spec.name]
        if spec.kind == "vector":
            out[spec.name] = [float(v * rng.uniform(0.6, 1.4)) for v in value]
        elif spec.kind == "float" and spec.name in ("gamma", "order"):
            out[spec.name] = float(rng.uniform(0.05, 0.5))
        elif spec.kind == "float" and spec.name in ("lam", "gm"):
            # exponents (lam - 1, gm) of 0.5 and 1 included: numpy's power special-cases them
            special = (1.5,) if spec.name == "lam" else (0.5, 1.0, 1.5)
            low, high = (1.05, 1.9) if spec.name == "lam" else (0.4, 1.6)
            pick = rng.integers(len(special) + 1)
            out[spec.name] = float(special[pick] if pick < len(special) else rng.uniform(low, high))
        elif spec.kind == "float":
            out[spec.name] = float(value * rng.uniform(0.6, 1.4))
    return out


def _random_run(controller: str, rng: np.random.Generator) -> LoopRun:
    stribeck = bool(rng.random() < 0.7)
    return LoopRun(
        overrides=_random_gains(controller, rng),
        friction="stribeck" if stribeck else "none",
        friction_scale=float(rng.uniform(0.5, 2.0)) if stribeck else 1.0,
        payload=float(rng.choice([0.0, rng.uniform(0.0, 2.5)])),
        q0=list(np.asarray(PAPER_INITIAL_POSITION) + rng.uniform(-0.05, 0.05, 3)),
        effort_limits=None if rng.random() < 0.4 else list(rng.uniform(40.0, 200.0, 3)),
        noise_sd=(0.0, 0.0) if rng.random() < 0.4 else (rng.uniform(0, 1e-4), rng.uniform(0, 1e-2)),
        noise_seed=int(rng.integers(1 << 30)),
        command_latency_steps=int(rng.integers(0, 4)),
    )


def _alone(run: LoopRun, controller: str, **shared: Any) -> Any:
    return simulate(
        controller, run.friction, DURATION, overrides=run.overrides,
        friction_scale=run.friction_scale, payload=run.payload, q0=run.q0,
        effort_limits=run.effort_limits, noise_sd=run.noise_sd, noise_seed=run.noise_seed,
        command_latency_steps=run.command_latency_steps, **shared,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("controller", "memory", "runs"),
    [("fotsmc_pid", "bounded", 64), ("fotsmc", "bounded", 64), ("afontsmc", "bounded", 64),
     ("pd", None, 64), ("fotsmc_pid", "full", 12)],
)  # fmt: skip
def test_run_i_of_a_batch_is_the_run_alone_bit_for_bit(
    controller: str, memory: str | None, runs: int
) -> None:
    rng = np.random.default_rng(hash((controller, memory)) % 2**32)
    batch = [_random_run(controller, rng) for _ in range(runs)]
    if memory is not None:
        batch = [LoopRun(**{**r.__dict__, "overrides": {**r.overrides,
                 "fractional_memory": memory}}) for r in batch]  # fmt: skip
    result = simulate_batch(batch, controller, DURATION, record=range(runs))
    identical = 0
    for i, run in enumerate(batch):
        alone = _alone(run, controller)
        mine = result.traces[i]
        assert mine.message == alone.message and mine.diverged_at == alone.diverged_at
        assert len(mine.t) == len(alone.t)
        for name in FIELDS:
            a, b = getattr(mine, name), getattr(alone, name)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, equal_nan=True, err_msg=name)
        identical += all(
            np.array_equal(getattr(mine, n), getattr(alone, n), equal_nan=True) for n in FIELDS
        )
        assert mine.settings == alone.settings
        # the running metrics of the batch are those of the run's own traces
        m = tracking_metrics(alone)
        np.testing.assert_allclose(result.metrics["rms"][i], m["rms"], rtol=1e-12)
    assert identical == runs  # bit for bit on this machine (docs/batch.md)


def test_a_diverging_run_is_frozen_and_flagged_while_the_others_go_on() -> None:
    good = LoopRun()
    bad = LoopRun(overrides={"alpha": [2.5, 2.5, 2.5]})  # beyond the TDE bound: diverges
    result = simulate_batch([good, bad, good], "fotsmc_pid", 1.0, record=(0, 1, 2))
    alone_bad = simulate("fotsmc_pid", duration=1.0, overrides=bad.overrides)
    assert not alone_bad.success
    assert result.messages[1] == alone_bad.message
    assert result.diverged_at[1] == alone_bad.diverged_at
    assert result.steps[1] == len(alone_bad.t) < result.steps[0] == 1000
    assert result.metrics["diverged"].tolist() == [False, True, False]
    np.testing.assert_array_equal(result.traces[0].q, result.traces[2].q)
    np.testing.assert_array_equal(result.traces[0].q, simulate("fotsmc_pid", duration=1.0).q)


@pytest.mark.parametrize("runs", [5, 12])  # run by run on floats (<= FLOAT_RUNS), arrays
def test_the_batched_plant_is_the_single_plant_run_by_run(runs: int) -> None:
    """Per-run payload, friction (none and Stribeck mixed) and limits, against the single
    plant and against batches of one, step by step, bit for bit."""
    from sim_plant.puma560 import Puma560

    rng = np.random.default_rng(3)
    payload = [float(m) for m in rng.choice([0.0, 0.3, 1.0, 2.5], runs)]
    frictions = [
        make_friction("none") if s == 0 else make_friction("stribeck", float(s))
        for s in rng.choice([0.0, 0.5, 1.0, 2.0], runs)
    ]
    limits = [[math.inf] * 3 if rng.random() < 0.3 else list(rng.uniform(5, 150, 3))
              for _ in range(runs)]  # fmt: skip
    q0 = rng.uniform(-0.5, 0.5, (runs, 3))
    batch = BatchSimulator(runs, frictions, payload=payload, effort_limits=limits, q0=q0)
    singles = [
        Simulator(model=Puma560(payload=m), friction=f,
                  effort_limits=None if math.isinf(lim[0]) else lim, q0=q)
        for m, f, lim, q in zip(payload, frictions, limits, q0, strict=True)
    ]  # fmt: skip
    ones = [
        BatchSimulator(1, [f], payload=m, effort_limits=lim, q0=q)
        for m, f, lim, q in zip(payload, frictions, limits, q0, strict=True)
    ]
    for k in range(300):
        tau = rng.normal(0.0, 60.0, (runs, 3))
        applied = batch.step(tau, k * 1e-3)
        q, qd = batch.state()
        for i, (single, one) in enumerate(zip(singles, ones, strict=True)):
            np.testing.assert_array_equal(applied[i], single.step(tau[i]))
            np.testing.assert_array_equal(one.step(tau[i : i + 1], k * 1e-3)[0], applied[i])
            np.testing.assert_array_equal(q[i], single.state.q)
            np.testing.assert_array_equal(qd[i], single.state.qd)
            np.testing.assert_array_equal(one.qd[0], single.state.qd)


def test_structural_parameters_must_be_equal_across_a_batch() -> None:
    with pytest.raises(ConfigError, match=r"fotsmc_pid\.second_tde: differs within a batch"):
        make_law("fotsmc_pid", 1e-3, [{}, {"second_tde": False}])
    with pytest.raises(ConfigError, match=r"fotsmc_pid\.Kp = "):
        make_law("fotsmc_pid", 1e-3, [{}, {"Kp": -1.0}])


def test_bad_run_settings_name_the_setting() -> None:
    with pytest.raises(ConfigError, match="command_latency_steps = -1"):
        simulate_batch([LoopRun(), LoopRun(command_latency_steps=-1)], duration=0.01)
    with pytest.raises(ConfigError, match="payload = -1"):
        simulate_batch([LoopRun(payload=-1.0)], duration=0.01)
    with pytest.raises(ConfigError, match="record"):
        simulate_batch([LoopRun()], duration=0.01, record=(3,))


def test_traces_only_of_the_recorded_runs_and_decimated() -> None:
    runs = [LoopRun(payload=m) for m in (0.0, 1.0, 2.0)]
    every = simulate_batch(runs, "fotsmc_pid", 0.2, record=(1,))
    tenth = simulate_batch(runs, "fotsmc_pid", 0.2, record=(1,), decimate=10)
    none = simulate_batch(runs, "fotsmc_pid", 0.2)
    assert set(every.traces) == {1} and none.traces == {}
    full, thin = every.traces[1], tenth.traces[1]
    assert len(thin.t) == 20 and thin.settings["decimate"] == 10
    for name in ("t", *FIELDS):
        np.testing.assert_array_equal(getattr(thin, name), getattr(full, name)[::10])
    np.testing.assert_array_equal(none.metrics["rms"], every.metrics["rms"])
