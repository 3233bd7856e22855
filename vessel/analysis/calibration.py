"""A boat's parameters from its trial records: identification, uncertainty, warnings, validation.

`calibrate(records, base, mass_kg)` stacks the samples of every record (each smoothed on its own),
identifies X = [m22, m33, d11, d22, d33, K_t] with m11 = mass_kg (vessel.analysis.identification),
and validates by leaving each leg out in turn: the parameters identified without it drive the model
over it (vessel.analysis.validation). The geometry, limits and measurement bounds come from `base`
(the parameter file the trials were run with); the measurement bounds are the Delta of eq 15. The
noise that the least squares is bias-compensated for is measured on the records themselves
(`vessel.analysis.trial_signals.noise_std`), not taken from the bounds.

The uncertainty written for the gains is the total bound (eq 15 plus three standard deviations) as a
fraction of the value, capped at 0.99: the gains take the box's lower corner, which must stay
positive. A capped value is reported as such.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from vessel.analysis.identification import (
    CHANNELS,
    NAMES,
    ExcitationWarning,
    Identified,
    Samples,
    excitation_warnings,
    identify,
    segments,
)
from vessel.analysis.trial_signals import (
    TrialRecord,
    noise_std,
    samples_of,
    smoothed_noise_variance,
    window_samples,
)
from vessel.analysis.validation import LegFit, leg_fit
from vessel.errors import InputError
from vessel.model.params import MeasurementNoise, ParameterUncertainty, VesselParams

MAX_FRACTION = 0.99  # vessel.model.params refuses 1 and above
MIN_SPEED_MPS = 0.05  # a record whose surge speed never reaches this shows no motion


@dataclass(frozen=True, slots=True)
class Calibration:
    params: VesselParams
    identified: Identified
    warnings: tuple[ExcitationWarning, ...]
    capped: tuple[str, ...]
    validation: tuple[tuple[int, LegFit], ...]  # (record index, fit of one held-out leg)
    accelerations: str  # "navigation" or "smoothing differentiator"
    noise_std: dict[str, float]  # the navigation's noise measured on the recordings, per channel (SI)


def check_record(rec: TrialRecord, name: str, rudder_limit_rad: float) -> None:
    """One sentence for a record that cannot identify anything."""
    top = float(np.max(np.abs(rec.u)))
    if top < MIN_SPEED_MPS:
        raise InputError(f"recording '{name}' shows no motion (surge speed never above {top:.3f} m/s): "
                         f"did the motor run, and does the navigation see the boat move?")
    driven = rec.n_cmd_rps > 0.0
    if not np.any(driven):
        raise InputError(f"recording '{name}' never commands the motor: every tick is neutral")
    at_limit = np.abs(rec.alpha_cmd_rad[driven]) >= rudder_limit_rad - 1e-6
    if np.all(at_limit):
        raise InputError(f"recording '{name}' holds the rudder at its limit of "
                         f"{math.degrees(rudder_limit_rad):g} deg throughout: a saturated servo may not reach "
                         f"the angle recorded, so plan rudder angles inside the limit")


def _deltas(noise: MeasurementNoise) -> dict[str, float]:
    return dict(zip(CHANNELS, (noise.u_mps, noise.v_mps, noise.r_radps, noise.u_dot_mps2, noise.v_dot_mps2,
                               noise.r_dot_radps2), strict=True))


def _stack(parts: Sequence[Samples]) -> Samples:
    return Samples.of({c: np.concatenate([p.channels()[c] for p in parts]) for c in parts[0].channels()})


def params_with(base: VesselParams, mass_kg: float, x: Sequence[float]) -> VesselParams:
    m22, m33, d11, d22, d33, k_t = (float(v) for v in x)
    return replace(base, m11=mass_kg, m22=m22, m33=m33, d11=d11, d22=d22, d33=d33, thrust_coefficient=k_t)


def calibrate(records: Sequence[tuple[str, TrialRecord]], base: VesselParams, mass_kg: float, *,
              use_navigation_accelerations: bool = True, window_s: float = 0.5,
              warn_above: float = 0.2, name: str | None = None, compensate: bool = True) -> Calibration:
    if not records:
        raise InputError("give at least one trial recording")
    if not (math.isfinite(mass_kg) and mass_kg > 0.0):
        raise InputError(f"--mass must be a positive number of kilograms, not {mass_kg:g}")
    for label, rec in records:
        check_record(rec, label, base.rudder_limit_rad)
    gain = 2.0 * base.water_density_kg_m3 * base.propeller_diameter_m**4
    parts = [samples_of(rec, gain, base.max_rps, base.rudder_limit_rad, window_s, use_navigation_accelerations)
             for _, rec in records]
    window = max(window_samples(rec.dt, window_s) for _, rec in records)
    deltas = _deltas(base.noise)
    derived = not (use_navigation_accelerations and all(r.accelerations is not None for _, r in records))
    noise = _pooled_noise_std([rec for _, rec in records], window_s)
    variance = smoothed_noise_variance(records[0][1].dt, window_s, noise, derived) if compensate else None
    try:
        result = identify(_stack(parts), mass_kg, base.lever_arm_m, deltas, window, variance)
    except np.linalg.LinAlgError as exc:
        raise InputError(f"the recordings cannot identify the boat ({exc}): plan ramp legs at two or more "
                         f"rudder angles and a zig-zag") from exc
    warnings = excitation_warnings(result, warn_above)
    bad = [w.parameter for w in warnings if not result.value(w.parameter) > 0.0]
    if bad:
        raise InputError(f"the recordings give {', '.join(bad)} a value that is not positive "
                         f"({'; '.join(w.sentence() for w in warnings if w.parameter in bad)})")
    fractions = []
    capped = []
    for n, rel in zip(NAMES, result.relative_bound, strict=True):
        fractions.append(min(rel, MAX_FRACTION))
        if rel > MAX_FRACTION:
            capped.append(n)
    params = replace(params_with(base, mass_kg, result.estimate), name=name or base.name,
                     uncertainty=ParameterUncertainty(*fractions))
    validation = tuple(_leave_one_out(records, parts, base, mass_kg, window, variance))
    return Calibration(params, result, tuple(warnings), tuple(capped), validation,
                       "smoothing differentiator" if derived else "navigation", noise)


def _pooled_noise_std(records: Sequence[TrialRecord], window_s: float) -> dict[str, float]:
    """Each channel's noise measured on every record (`noise_std`), variances pooled by sample count."""
    stds = [(rec.t.size, noise_std(rec, window_s)) for rec in records]
    names = set.intersection(*(set(s) for _, s in stds))
    total = sum(n for n, _ in stds)
    return {c: math.sqrt(sum(n * s[c] ** 2 for n, s in stds) / total) for c in CHANNELS if c in names}


def _leave_one_out(records: Sequence[tuple[str, TrialRecord]], parts: Sequence[Samples], base: VesselParams,
                   mass_kg: float, window: int, variance: dict[str, float] | None) -> list[tuple[int, LegFit]]:
    segs = [segments(rec.leg) for _, rec in records]
    legs = [(i, int(leg)) for i, seg in enumerate(segs) for leg in np.unique(seg) if leg >= 0]
    out: list[tuple[int, LegFit]] = []
    if len(legs) < 2:
        return out
    for i, leg in legs:
        kept = [p.select(segs[j] != leg) if j == i else p for j, p in enumerate(parts)]
        try:
            x = identify(_stack(kept), mass_kg, base.lever_arm_m, {}, window, variance).estimate
        except np.linalg.LinAlgError:
            continue  # the other legs alone do not identify the boat: no fit for this one
        trial = params_with(base, mass_kg, x)
        if min(x) <= 0.0:
            continue
        out.append((i, leg_fit(records[i][1], segs[i] == leg, trial, leg)))
    return out
