"""What the controller measures of the arm (issue 32): encoders, velocity, delay, noise.

A real arm reports positions counted by encoders and a velocity that its drive differences
from those counts; the TDE differentiates that velocity once more. :class:`SensorSettings`
describes one sensor, :func:`sensor_profile` names the profiles of ``config/sensors.yaml``
(``ideal``, ``encoder_1e-4``, ...), and :class:`Sensor` turns the plant's true state into the
measured one for B runs at once, step by step: the one implementation the plant node, ``tde
sim`` and the batched engine use, so that the same settings and seed give the same
measurements in all three.

The measurement at step k, in this order (``r`` the resolution, ``h`` the period):

1. **Quantised positions** (``encoder_resolution`` r > 0 rad per count at the joint, per joint):
   ``q_m = r round((q + p) / r) - p``, with a phase ``p`` per joint uniform in [0, r) drawn once
   from the run's seed (where the count edges fall relative to the zero angle); |q_m - q| <=
   r / 2, monotonic in q. Without a resolution, ``q_m = q``.
2. **Gaussian noise on q** (``noise_sd[0]``), added to ``q_m``: ``standard_normal(2 n)`` per step
   from ``default_rng(noise_seed)``, q then q' (the noise of ``tde sim --noise`` since issue 9,
   unchanged).
3. **Velocity** (``velocity_source``): ``true``, the plant's q'; ``difference``, ``(q_m,k -
   q_m,k-1) / h`` (0 at the first sample: no earlier count), what most drives report;
   ``filtered``, that difference through a first-order low-pass of ``velocity_cutoff_hz``
   (``v_k = v_k-1 + a (d_k - v_k-1)``, ``a = 1 - exp(-2 pi f_c h)``, from 0; lag ~ 1 / (2 pi
   f_c) s). Then the noise on q' (``noise_sd[1]``).
4. **Delay** (``delay_steps`` N): the measurement of step k - N is the one seen at step k (the
   first measurement until N steps have passed).

The ideal sensor (no resolution, true velocity, no delay, no noise) returns the plant's arrays
themselves.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from tde_control.control.lag import (
    Transfer,
    delay,
    ideal_measurement,
    lowpass,
    lowpass_gain,
    multiply,
)
from tde_control.errors import ConfigError
from tde_control.share import package_share

__all__ = [
    "IDEAL",
    "SENSOR_KEYS",
    "VELOCITY_SOURCES",
    "Sensor",
    "SensorSettings",
    "sensor_profile",
    "sensor_profiles",
    "sensor_settings",
]

VELOCITY_SOURCES = ("true", "difference", "filtered")
PROFILES_FILE = "config/sensors.yaml"
_PHASE_KEY = 0x5E4  # spawn key of the phase generator: a stream apart from the noise's
_NOISE_BLOCK = 1024  # steps of noise drawn at once per run (the same stream as step by step)


@dataclass(frozen=True)
class SensorSettings:
    """One sensor (module docstring). ``encoder_resolution``: rad per count at the joint, one
    number for every joint or one per joint; None: not quantised."""

    encoder_resolution: float | tuple[float, ...] | None = None
    velocity_source: str = "true"
    velocity_cutoff_hz: float | None = None
    delay_steps: int = 0
    noise_sd: tuple[float, float] = (0.0, 0.0)

    @property
    def ideal(self) -> bool:
        """Whether the law sees the plant's state itself."""
        return (
            self.encoder_resolution is None
            and self.velocity_source == "true"
            and self.delay_steps == 0
            and not any(self.noise_sd)
        )

    def resolution(self, n: int) -> NDArray[np.float64]:
        """The resolution per joint (0 where not quantised); ConfigError for a wrong count."""
        r = self.encoder_resolution
        if r is None:
            return np.zeros(n)
        values = np.broadcast_to(np.asarray(r, dtype=float), (n,)) if np.ndim(r) == 0 else (
            np.asarray(r, dtype=float))  # fmt: skip
        if values.shape != (n,):
            raise ConfigError(
                f"encoder_resolution = {list(values)!r}: one number or one per joint ({n})"
            )
        return values.copy()

    def lag_steps(self, h: float) -> float:
        """The measured velocity's delay behind the true one in samples, at low frequency:
        ``delay_steps``, plus half a sample for a difference (the slope over the last
        sample belongs to its middle), plus the low-pass's time constant for ``filtered``."""
        lag = float(self.delay_steps)
        if self.velocity_source in ("difference", "filtered"):
            lag += 0.5
        if self.velocity_source == "filtered" and self.velocity_cutoff_hz:
            a = float(lowpass_gain(self.velocity_cutoff_hz, h))
            lag += (1.0 - a) / a
        return lag

    def transfer(self, h: float) -> tuple[Transfer, Transfer]:
        """The second difference of the measured positions and the first difference of the
        measured velocity as transfers of the per-step accelerations ``a`` (pairs of
        coefficient arrays in ``x = z^-1``, lowest order first; :mod:`tde_control.control.lag`):
        ``h^2 x (1 + x) / 2`` and ``h x`` for the ideal sensor (zero-order hold: ``q_k+1 - q_k
        = h v_k + h^2 a_k / 2``), the differenced velocity ``d2q / h``, the filtered one that
        through the low-pass, both delayed by ``x^delay_steps``. Quantisation and noise add
        no lag and are left out."""
        d2q, dv = ideal_measurement(h)
        if self.velocity_source != "true":
            dv = (d2q[0] / h, d2q[1])
            if self.velocity_source == "filtered" and self.velocity_cutoff_hz:
                dv = multiply(dv, lowpass(float(lowpass_gain(self.velocity_cutoff_hz, h))))
        shift = delay(self.delay_steps)
        return multiply(shift, d2q), multiply(shift, dv)

    def check(self, n: int, h: float) -> SensorSettings:
        """This sensor, checked for ``n`` joints and the period ``h`` (ConfigError, one line,
        naming the key)."""
        r = self.resolution(n)
        if self.encoder_resolution is not None and not np.all(np.isfinite(r) & (r > 0.0)):
            raise ConfigError(
                f"encoder_resolution = {self.encoder_resolution!r}: must be > 0 rad per count "
                "(every joint; leave it unset for unquantised positions)"
            )
        if self.velocity_source not in VELOCITY_SOURCES:
            close = difflib.get_close_matches(str(self.velocity_source), VELOCITY_SOURCES, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(
                f"velocity_source = {self.velocity_source!r}: one of "
                f"{', '.join(VELOCITY_SOURCES)}{hint}"
            )
        nyquist = 0.5 / h
        if self.velocity_source == "filtered":
            fc = self.velocity_cutoff_hz
            if fc is None or not (math.isfinite(fc) and 0.0 < fc < nyquist):
                raise ConfigError(
                    f"velocity_cutoff_hz = {fc!r}: velocity_source filtered needs a cutoff in "
                    f"(0, {nyquist:g}) Hz (below the Nyquist rate of the {h:g} s period)"
                )
        elif self.velocity_cutoff_hz is not None:
            raise ConfigError(
                f"velocity_cutoff_hz = {self.velocity_cutoff_hz!r}: only with velocity_source "
                f"filtered (here {self.velocity_source})"
            )
        d = self.delay_steps
        if isinstance(d, bool) or not isinstance(d, int | np.integer) or d < 0:
            raise ConfigError(f"sensor_delay_steps = {d!r}: must be an integer >= 0")
        sd = self.noise_sd
        if len(sd) != 2 or not all(math.isfinite(v) and v >= 0.0 for v in sd):
            raise ConfigError(
                f"noise_sd = {list(sd)!r}: must be two standard deviations >= 0 (q in rad, q' "
                "in rad/s)"
            )
        return self


IDEAL = SensorSettings()

#: The keys of a sensor (profile file, robot files' plant sections, sweeps, the plant node):
#: their names as parameters, and the :class:`SensorSettings` field of each.
SENSOR_KEYS = {
    "encoder_resolution": "encoder_resolution",
    "velocity_source": "velocity_source",
    "velocity_cutoff_hz": "velocity_cutoff_hz",
    "sensor_delay_steps": "delay_steps",
}


def _profiles_path() -> Path:
    return package_share() / PROFILES_FILE


@cache
def sensor_profiles() -> dict[str, SensorSettings]:
    """The named profiles of ``config/sensors.yaml``."""
    path = _profiles_path()
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f"sensor profiles {path}: {err}") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"sensor profiles {path}: expected a mapping of names to settings")
    return {str(name): _from_keys(body or {}, f"sensor profile {name!r}")
            for name, body in doc.items()}  # fmt: skip


def _from_keys(body: Mapping[str, Any], where: str, base: SensorSettings = IDEAL) -> SensorSettings:
    unknown = sorted(set(body) - set(SENSOR_KEYS))
    if unknown:
        close = difflib.get_close_matches(unknown[0], SENSOR_KEYS, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ConfigError(f"{where}: {unknown[0]!r} is not a sensor key{hint} (keys: "
                          f"{', '.join(SENSOR_KEYS)})")  # fmt: skip
    values: dict[str, Any] = {}
    for key, value in body.items():
        if key == "encoder_resolution" and isinstance(value, list):
            value = tuple(float(v) for v in value)
        elif key in ("encoder_resolution", "velocity_cutoff_hz") and value is not None:
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ConfigError(f"{where}: {key} = {value!r}: must be a number") from None
        values[SENSOR_KEYS[key]] = value
    return replace(base, **values)


def sensor_profile(name: str) -> SensorSettings:
    """The profile ``name`` of ``config/sensors.yaml``; ConfigError with the closest name."""
    profiles = sensor_profiles()
    if name not in profiles:
        close = difflib.get_close_matches(str(name), profiles, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ConfigError(
            f"sensor = {name!r}: not a profile of {PROFILES_FILE}{hint} (profiles: "
            f"{', '.join(profiles)})"
        )
    return profiles[name]


def sensor_settings(
    profile: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    noise_sd: Sequence[float] = (0.0, 0.0),
) -> SensorSettings:
    """A sensor: the profile ``profile`` (None: ``ideal``) with the keys of :data:`SENSOR_KEYS`
    in ``overrides`` (None values ignored) and the Gaussian noise ``noise_sd``."""
    base = sensor_profile(profile) if profile is not None else IDEAL
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    out = _from_keys(given, "sensor", base) if given else base
    return replace(out, noise_sd=(float(noise_sd[0]), float(noise_sd[1])))


class Sensor:
    """The sensors of B runs (``settings``, ``seeds``: the noise seed of each) of ``n`` joints
    at the period ``h``: :meth:`measure` once per step, in step order."""

    def __init__(
        self, settings: Sequence[SensorSettings], seeds: Sequence[int], n: int, h: float
    ) -> None:
        self.settings = [s.check(n, h) for s in settings]
        b = len(self.settings)
        self.n, self.h = n, h
        self.ideal = all(s.ideal for s in self.settings)
        self.res = np.array([s.resolution(n) for s in self.settings])  # (B, n), 0: none
        self.quantised = np.flatnonzero(np.any(self.res > 0.0, axis=1))
        self.phase = np.zeros((b, n))
        for i in self.quantised:
            rng = np.random.default_rng(
                np.random.SeedSequence(int(seeds[i]), spawn_key=(_PHASE_KEY,))
            )
            self.phase[i] = rng.uniform(0.0, 1.0, n) * self.res[i]  # fmt: skip
        sd = np.array([s.noise_sd for s in self.settings], dtype=float).reshape(b, 2)
        self.noisy = np.flatnonzero(np.any(sd > 0.0, axis=1))
        self.sd_q, self.sd_qd = sd[self.noisy, :1], sd[self.noisy, 1:]
        self.rngs = [np.random.default_rng(int(seeds[i])) for i in self.noisy]
        self.block = np.zeros((0, len(self.noisy), 2 * n))
        sources = [s.velocity_source for s in self.settings]
        self.differenced = np.array([v != "true" for v in sources])
        self.filtered = np.array([v == "filtered" for v in sources])
        self.gain = np.array([
            float(lowpass_gain(s.velocity_cutoff_hz, h)) if v == "filtered" else 1.0
            for s, v in zip(self.settings, sources, strict=True)])[:, None]  # fmt: skip
        self.any_difference = bool(self.differenced.any())
        self.all_differenced = bool(self.differenced.all())
        self.any_filtered = bool(self.filtered.any())
        self.all_quantised = bool(np.all(self.res > 0.0))
        self.delay = np.array([s.delay_steps for s in self.settings], dtype=np.int64)
        self.size = int(self.delay.max(initial=0)) + 1
        self.rows = np.arange(b)
        self.q_prev: NDArray[np.float64] | None = None
        self.v_prev = np.zeros((b, n))
        self.ring_q = np.zeros((self.size, b, n))
        self.ring_qd = np.zeros((self.size, b, n))

    def measure(
        self, k: int, q: NDArray[np.float64], qd: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The measured ``(q, q')`` (B, n) of step ``k`` from the true ones."""
        if self.ideal:
            return q, qd
        if self.all_quantised:  # (every run: no indexing; the same arithmetic as below)
            q_m = self.res * np.round((q + self.phase) / self.res) - self.phase
        else:
            q_m = q.copy()
            if len(self.quantised):
                i = self.quantised
                r, p = self.res[i], self.phase[i]
                safe = np.where(r > 0.0, r, 1.0)
                q_m[i] = np.where(r > 0.0, safe * np.round((q[i] + p) / safe) - p, q[i])
        if len(self.noisy):
            j = k % _NOISE_BLOCK
            if j == 0:
                self.block = np.stack(
                    [g.standard_normal((_NOISE_BLOCK, 2 * self.n)) for g in self.rngs], 1
                )
            z = self.block[j]
            q_m[self.noisy] = q_m[self.noisy] + self.sd_q * z[:, : self.n]
        qd_m = qd.copy()
        if self.any_difference:
            d = np.zeros_like(q_m) if self.q_prev is None else (q_m - self.q_prev) / self.h
            if self.any_filtered:
                d = np.where(self.filtered[:, None], self.v_prev + self.gain * (d - self.v_prev), d)
            self.v_prev = d
            mask = self.differenced[:, None]
            qd_m = d.copy() if self.all_differenced else np.where(mask, d, qd_m)
        self.q_prev = q_m.copy()
        if len(self.noisy):
            qd_m[self.noisy] = qd_m[self.noisy] + self.sd_qd * z[:, self.n :]
        if self.size == 1:
            return q_m, qd_m
        slot = k % self.size
        if k == 0:
            self.ring_q[:], self.ring_qd[:] = q_m, qd_m  # the first measurement until N passed
        self.ring_q[slot], self.ring_qd[slot] = q_m, qd_m
        back = np.maximum(k - self.delay, 0) % self.size
        return self.ring_q[back, self.rows], self.ring_qd[back, self.rows]
