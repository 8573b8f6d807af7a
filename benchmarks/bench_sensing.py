"""Step costs of the sensor model and of the acceleration estimators (issue 32).

``Sensor.measure`` once per step for each profile of ``config/sensors.yaml`` (one run, three
joints, the plant node's and ``tde sim``'s case), and one ``update`` of each estimator of
``ACCEL_SOURCES`` but the oracle; plus ``tde_gain_limit`` (the lag-aware bound of ``tde robot
check``, once per law and file). Function to register in ``benchmarks/run.py``:
``bench_sensing``. Alone: ``python benchmarks/bench_sensing.py [--quick]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from harness import Result, summarize, time_calls  # on sys.path

__all__ = ["bench_sensing"]

TARGET = "a small share of the 1 ms period (the controller's callback is ~200 us)"


def bench_sensing(quick: bool) -> list[Result]:
    """Sensor per profile, estimator per name: median cost of one step (us)."""
    from sim_plant.sensor import Sensor, sensor_profiles
    from tde_control.control.differentiator import ACCEL_SOURCES, make_accel_estimator
    from tde_control.control.lag import acceleration_transfer, tde_gain_limit

    n = 300 if quick else 20_000
    rng = np.random.default_rng(0)
    q = np.cumsum(rng.normal(0.0, 1e-4, (n + n // 10 + 1, 1, 3)), axis=0)
    qd = rng.normal(0.0, 1.0, q.shape)
    out = []
    for name, settings in sensor_profiles().items():
        sensor = Sensor([settings], [0], 3, 1e-3)
        ks = iter(range(len(q)))

        def measure(sensor=sensor, ks=ks):
            k = next(ks)
            sensor.measure(k, q[k], qd[k])

        out.append(summarize(f"sensor {name}, one step (3 joints)", time_calls(
            measure, n, warmup=n // 10), TARGET))  # fmt: skip
    for name in ACCEL_SOURCES:
        if name == "true":
            continue
        est = make_accel_estimator(name, 1e-3, 3)
        est.reset(q[0, 0], qd[0, 0])
        ks = iter(range(len(q)))

        def update(est=est, ks=ks):
            k = next(ks)
            est.update(q[k, 0], qd[k, 0])

        out.append(summarize(f"estimator {name}, one update (3 joints)", time_calls(
            update, n, warmup=n // 10), TARGET))  # fmt: skip
    est = make_accel_estimator("filtered", 1e-3, 3)
    transfer = acceleration_transfer(sensor_profiles()["encoder_1e-4"].transfer(1e-3),
                                     est.transfer(1e-3))  # fmt: skip
    reps = 3 if quick else 20
    t0 = time.perf_counter()
    for _ in range(reps):
        tde_gain_limit(transfer, False)
    per = (time.perf_counter() - t0) / reps * 1e6
    out.append(Result("tde_gain_limit (encoder_1e-4 + filtered), once per law and file", per,
                      float("nan"), float("nan"), float("nan"), reps,
                      "well under a second (tde robot check)"))  # fmt: skip
    return out


if __name__ == "__main__":
    for res in bench_sensing(quick="--quick" in sys.argv):
        print(f"{res.name}: {res.median_us:.1f} us")
