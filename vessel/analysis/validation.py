"""Validation on a held-out leg: the identified model simulated against the measured track.

The model (eq 3 with the identified parameters, RK4) starts from the measured state at the leg's
first sample and is driven by the recorded commands through the same actuator model as the
identification. The fit of a signal is the normalised root-mean-square fit, in percent,

    fit = 100 (1 - |y - y_sim| / |y - mean(y)|)

(100 % is a perfect match, 0 % no better than the mean; it can be negative). The track's fit takes
the positions (x, y) together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vessel.analysis.trial_signals import TrialRecord
from vessel.model.dynamics import HullState, rk4_step
from vessel.model.params import VesselParams
from vessel.model.propulsion import forces_from_inputs

FloatArray = NDArray[np.float64]


def nrmse_fit(measured: FloatArray, simulated: FloatArray) -> float:
    """100 (1 - |y - y_sim| / |y - mean y|) over all elements (rows of a 2-D array: samples)."""
    measured = np.asarray(measured, dtype=float)
    centred = measured - measured.mean(axis=0)
    spread = float(np.linalg.norm(centred))
    if spread == 0.0:
        return math.nan
    return 100.0 * (1.0 - float(np.linalg.norm(measured - simulated)) / spread)


@dataclass(frozen=True, slots=True)
class LegFit:
    """Fit [%] of u, v, r and the track over one leg; track_error_m: rms distance of the positions."""

    leg: int
    duration_s: float
    fit_u: float
    fit_v: float
    fit_r: float
    fit_track: float
    track_error_m: float


def simulate_leg(rec: TrialRecord, mask: NDArray[np.bool_], params: VesselParams,
                 substeps: int = 5) -> FloatArray:
    """(x, y, theta, u, v, r) per sample of `mask` (a run of consecutive samples), simulated from the
    measured state at the first."""
    index = np.flatnonzero(mask)
    first = int(index[0])
    state = HullState(rec.x[first], rec.y[first], rec.theta[first], rec.u[first], rec.v[first], rec.r[first])
    n = 0.0  # the leg starts after neutral: propellers stopped, rudder centred
    alpha = 0.0
    limit = params.rudder_limit_rad
    out = np.empty((index.size, 6))
    for row, k in enumerate(index):
        out[row] = (state.x, state.y, state.theta, state.u, state.v, state.r)
        if k + 1 >= rec.t.size:
            break
        dt = (rec.t[k + 1] - rec.t[k]) / substeps
        target_n = min(max(rec.n_cmd_rps[k], 0.0), params.max_rps)
        target_alpha = min(max(rec.alpha_cmd_rad[k], -limit), limit)
        for _ in range(substeps):
            n += (target_n - n) * (1.0 - math.exp(-dt / rec.motor_lag_s) if rec.motor_lag_s > 0 else 1.0)
            move = rec.rudder_rate_rad_s * dt
            alpha += min(max(target_alpha - alpha, -move), move)
            state = rk4_step(state, forces_from_inputs(n, alpha, params), params, dt)
    return out


def leg_fit(rec: TrialRecord, mask: NDArray[np.bool_], params: VesselParams, leg: int) -> LegFit:
    sim = simulate_leg(rec, mask, params)
    pos = np.column_stack([rec.x[mask], rec.y[mask]])
    err = float(np.sqrt(np.mean(np.sum((pos - sim[:, :2]) ** 2, axis=1))))
    t = rec.t[mask]
    return LegFit(leg, float(t[-1] - t[0]), nrmse_fit(rec.u[mask], sim[:, 3]), nrmse_fit(rec.v[mask], sim[:, 4]),
                  nrmse_fit(rec.r[mask], sim[:, 5]), nrmse_fit(pos, sim[:, :2]), err)
