"""The batched engine: run i of a batch is `simulate` with run i's settings, bit for bit, and
both equal a plain loop of the float Simulator and the law (an implementation of its own).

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


SEEDS = {("fotsmc_pid", "bounded"): 11, ("fotsmc", "bounded"): 12, ("afontsmc", "bounded"): 13,
         ("pd", None): 14, ("fotsmc_pid", "full"): 15}  # fmt: skip
"""Fixed seeds of the random settings (Python's ``hash`` of a tuple changes per process)."""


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
    rng = np.random.default_rng(SEEDS[controller, memory])
    batch = [_random_run(controller, rng) for _ in range(runs)]
    if memory is not None:
        batch = [LoopRun(**{**r.__dict__, "overrides": {**r.overrides,
                 "fractional_memory": memory}}) for r in batch]  # fmt: skip
    result = simulate_batch(batch, controller, DURATION, record=range(runs))
    identical = compared = whole = 0
    for i, run in enumerate(batch):
        alone = _alone(run, controller)
        compared += len(alone.t)  # steps compared: a run that diverges early compares few
        whole += len(alone.t) == round(DURATION / 1e-3)
        mine = result.traces[i]
        assert mine.message == alone.message and mine.diverged_at == alone.diverged_at
        assert len(mine.t) == len(alone.t)
        for name in FIELDS:
            a, b = getattr(mine, name), getattr(alone, name)
            where = f"{name}, seed {SEEDS[controller, memory]}, run {i}"
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, equal_nan=True, err_msg=where)
        identical += all(
            np.array_equal(getattr(mine, n), getattr(alone, n), equal_nan=True) for n in FIELDS
        )
        assert mine.settings == alone.settings
        # the running metrics of the batch are those of the run's own traces
        m = tracking_metrics(alone)
        np.testing.assert_allclose(result.metrics["rms"][i], m["rms"], rtol=1e-12)
    assert identical == runs  # bit for bit on this machine (docs/batch.md)
    # The random settings include diverging ones (the freeze is tested too), but most runs
    # go the whole window: what is compared is counted, not assumed.
    print(f"seed {SEEDS[controller, memory]}: {whole} of {runs} runs whole, {compared} steps")
    assert whole >= 0.5 * runs and compared >= 0.5 * runs * round(DURATION / 1e-3)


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


def test_the_compiled_step_check_is_its_numpy_definition() -> None:
    """The engine's common-step check (one kernel) answers as ``np.abs(q - ref_q).max() <=
    limit and np.isfinite(tau).all()`` on (B, n) states holding NaN, inf, errors of exactly the
    limit and of the next double beyond it, on (n,) states and on strided views."""
    from tde_control.experiments.batch import _sound

    def numpy_answer(q, ref_q, tau):
        return bool(np.abs(q - ref_q).max() <= math.pi and np.isfinite(tau).all())

    rng = np.random.default_rng(4)
    answers = set()
    for _ in range(400):
        ref_q = rng.uniform(-1.0, 1.0, 4)
        q, tau = ref_q + rng.uniform(-3.2, 3.2, (3, 4)), rng.normal(0.0, 50.0, (3, 4))
        i, j = rng.integers(3), rng.integers(4)
        choice = rng.integers(8)
        if choice < 3:  # a non-finite position or torque
            (q if choice < 2 else tau)[i, j] = (np.nan, np.inf, -np.inf)[rng.integers(3)]
        elif choice < 5:  # an error of exactly the limit, or of the next double beyond it
            ref_q[j], q[i, j] = 0.0, math.pi if choice == 3 else np.nextafter(math.pi, 4.0)
        expected = numpy_answer(q, ref_q, tau)
        answers.add(expected)
        assert _sound(q, ref_q, tau, math.pi) is expected
        assert _sound(q[i], ref_q, tau[i], math.pi) is numpy_answer(q[i], ref_q, tau[i])
        views = q[:, ::2], ref_q[::2], tau[:, 1::2]
        assert _sound(*views, math.pi) is numpy_answer(*views)
    assert answers == {True, False}


@pytest.mark.parametrize("runs", [5, 12])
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


def _reference_loop(run: LoopRun, controller: str, duration: float) -> dict[str, np.ndarray]:
    """The closed loop written out plainly, without the engine: the float
    :class:`~sim_plant.simulator.Simulator` and the law stepped once per period, measurement
    noise ``q + sd_q z[:3]``, ``q' + sd_qd z[3:]`` with ``z = standard_normal(6)`` per step of
    the run's own generator, commands applied ``command_latency_steps`` late (zeros first), the
    law fed the torque applied over the previous step (docs/batch.md, tde_control/experiments/
    sim.py)."""
    from collections import deque

    from sim_plant.puma560 import Puma560
    from tde_control.control.trajectory import PaperTrajectory

    h = 1e-3
    plant = Simulator(model=Puma560(payload=run.payload),
                      friction=make_friction(run.friction, run.friction_scale), h=h,
                      effort_limits=run.effort_limits, q0=run.q0)  # fmt: skip
    law = make_law(controller, h, run.overrides)
    reference = PaperTrajectory()
    rng = np.random.default_rng(run.noise_seed)
    sd_q, sd_qd = run.noise_sd
    queue = deque([np.zeros(3)] * run.command_latency_steps)
    applied = np.zeros(3)
    out: dict[str, list] = {name: [] for name in FIELDS}
    for k in range(round(duration / h)):
        state = plant.state
        ref = reference.evaluate(k * 1_000_000 / 1e9)
        q, qd = state.q, state.qd
        if sd_q > 0 or sd_qd > 0:
            z = rng.standard_normal(6)
            q, qd = q + sd_q * z[:3], qd + sd_qd * z[3:]
        tau = law.step(q, qd, ref, applied)
        if np.abs(state.q - ref.q).max() > 1e3 or not np.all(np.isfinite(tau)):
            break  # diverged: the engine stops the run here too
        queue.append(tau)
        try:
            applied = plant.step(queue.popleft())
        except Exception:  # the plant diverged (PlantDivergedError)
            break
        for name, value in zip(FIELDS, (state.q, state.qd, tau, applied), strict=True):
            out[name].append(value)
    return {name: np.array(v) for name, v in out.items()}


@pytest.mark.parametrize(("controller", "seed"), [("fotsmc_pid", 21), ("fotsmc", 22), ("pd", 23)])
def test_the_engine_equals_a_plain_loop_of_the_simulator_and_the_law(controller, seed) -> None:
    """Issue 23, item 10: the batched engine against an independent loop (not ``simulate``,
    which is the engine with one run): payload, friction, limits, noise and latency of 16 random
    runs, drawn to run the whole window (every step compared, counted)."""
    rng = np.random.default_rng(seed)
    batch = []
    for _ in range(16):
        stribeck = bool(rng.random() < 0.7)
        batch.append(LoopRun(
            # plain TDE: the extrapolating one cannot take command latency (docs/investigations.md)
            overrides={"K1": list(rng.uniform(80.0, 120.0, 3)), "second_tde": False}
            if controller != "pd" else {},
            friction="stribeck" if stribeck else "none",
            friction_scale=float(rng.uniform(0.5, 2.0)) if stribeck else 1.0,
            payload=float(rng.uniform(0.0, 2.5)),
            q0=list(np.asarray(PAPER_INITIAL_POSITION) + rng.uniform(-0.05, 0.05, 3)),
            effort_limits=None if rng.random() < 0.4 else list(rng.uniform(150.0, 300.0, 3)),
            noise_sd=(0.0, 0.0) if rng.random() < 0.4 else (float(rng.uniform(0, 1e-5)),
                                                              float(rng.uniform(0, 1e-3))),
            noise_seed=int(rng.integers(1 << 30)),
            command_latency_steps=int(rng.integers(0, 3)),
        ))  # fmt: skip
    result = simulate_batch(batch, controller, DURATION, record=range(len(batch)))
    compared = 0
    for i, run in enumerate(batch):
        plain = _reference_loop(run, controller, DURATION)
        mine = result.traces[i]
        steps = len(plain["q"])
        assert steps == len(mine.t) == round(DURATION / 1e-3), (seed, i)  # the whole window
        for name in FIELDS:
            np.testing.assert_allclose(getattr(mine, name), plain[name], rtol=0, atol=1e-9,
                                       err_msg=f"{name}, seed {seed}, run {i}")  # fmt: skip
        compared += steps
    assert compared == len(batch) * round(DURATION / 1e-3)
