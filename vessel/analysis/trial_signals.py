"""From a recorded trial to the samples of eq 12: smoothing, accelerations, applied thrust.

- Velocities are smoothed with a Savitzky-Golay filter (scipy.signal.savgol_filter): a local
  least-squares polynomial fit over a centred window. Centred means no lag between a velocity and
  its derivative (the navigation's own filtered difference is causal and lags); the smoothed value
  and the derivative come from one fit; and for the same noise reduction it keeps the shape of a
  short transient (a rudder step's yaw rate, time constant m33/d33 = 0.18 s for the paper's boat)
  better than a moving average. The smoothing matters for more than the accelerations: noise on a
  regressor (v in the sway row) biases least squares towards zero by var(noise) / var(signal).
- Accelerations come from the navigation when it measures them (an INS; the simulation), smoothed
  with the same filter so that every term of eq 12 sees the same smoothing, or else from the
  derivative of the Savitzky-Golay fit.
- The noise that the bias compensation of the least squares removes is measured on the recording
  itself (`noise_std`): what the smoothing takes out of each raw channel is the noise, less the
  little of a transient that a cubic over the window misses, so its robust spread (a median of
  absolute deviations, which a few rudder steps do not move) scaled by the filter's gain is the
  noise's standard deviation. The parameter file's measurement bounds are eq 15's Delta, not the
  noise: a navigation quieter than its bounds would be over-compensated, and a noise-free one (a
  simulation without noise) biased by several per cent.
- The recording holds the commanded (n, alpha); the propellers lag the command. The applied inputs
  are rebuilt with the actuator model the trial names (first-order motor lag, rudder rate limit),
  the command of tick k acting from t_k on: n and alpha at t_k result from the commands before k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import savgol_coeffs, savgol_filter

from vessel.analysis.identification import Samples

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class TrialRecord:
    """One recorded trial at a fixed rate: time [s], navigation (x, y [m; NED], theta [rad], body
    u, v [m/s], r [rad/s], accelerations or None), commands n [rev/s], alpha [rad], the leg of each
    sample (-1 neutral) and the actuator model of the boat (motor lag [s], rudder rate [rad/s])."""

    t: FloatArray
    x: FloatArray
    y: FloatArray
    theta: FloatArray
    u: FloatArray
    v: FloatArray
    r: FloatArray
    accelerations: tuple[FloatArray, FloatArray, FloatArray] | None
    n_cmd_rps: FloatArray
    alpha_cmd_rad: FloatArray
    leg: NDArray[np.int64]
    motor_lag_s: float
    rudder_rate_rad_s: float

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t)))


def applied_inputs(rec: TrialRecord, max_rps: float, limit_rad: float) -> tuple[FloatArray, FloatArray]:
    """n [rev/s] and alpha [rad] as the propellers had them at each sample (see the module text)."""
    n = np.zeros(rec.t.size)
    alpha = np.zeros(rec.t.size)
    dt = np.diff(rec.t, prepend=rec.t[0])
    for k in range(1, rec.t.size):
        target_n = min(max(rec.n_cmd_rps[k - 1], 0.0), max_rps)
        a = 1.0 - math.exp(-dt[k] / rec.motor_lag_s) if rec.motor_lag_s > 0.0 else 1.0
        n[k] = n[k - 1] + (target_n - n[k - 1]) * a
        target_alpha = min(max(rec.alpha_cmd_rad[k - 1], -limit_rad), limit_rad)
        move = rec.rudder_rate_rad_s * dt[k]
        alpha[k] = alpha[k - 1] + min(max(target_alpha - alpha[k - 1], -move), move)
    return n, alpha


def window_samples(dt: float, window_s: float) -> int:
    """The odd number of samples nearest to window_s (at least 5: a cubic fit needs them)."""
    count = max(5, round(window_s / dt))
    return count if count % 2 == 1 else count + 1


def samples_of(rec: TrialRecord, thrust_gain_per_kt: float, max_rps: float, limit_rad: float,
               window_s: float, use_navigation_accelerations: bool) -> Samples:
    """Eq 12's samples from one record: smoothed velocities, accelerations, applied thrust per unit K_t.

    `thrust_gain_per_kt` is 2 rho D^4 [N s^2]."""
    dt = rec.dt
    window = window_samples(dt, window_s)
    if rec.t.size < window:
        raise ValueError(f"{rec.t.size} samples are fewer than the smoothing window of {window}")

    def smooth(x: FloatArray, deriv: int = 0) -> FloatArray:
        return np.asarray(savgol_filter(x, window, 3, deriv=deriv, delta=dt, mode="interp"), dtype=float)

    if use_navigation_accelerations and rec.accelerations is not None:
        du, dv, dr = (smooth(a) for a in rec.accelerations)
    else:
        du, dv, dr = smooth(rec.u, 1), smooth(rec.v, 1), smooth(rec.r, 1)
    n, alpha = applied_inputs(rec, max_rps, limit_rad)
    thrust = thrust_gain_per_kt * n * np.abs(n)
    return Samples(smooth(rec.u), smooth(rec.v), smooth(rec.r), du, dv, dr,
                   smooth(thrust * np.cos(alpha)), smooth(thrust * np.sin(alpha)))


def noise_std(rec: TrialRecord, window_s: float) -> dict[str, float]:
    """Standard deviation of the white noise on each raw channel, measured on the record: for the
    Savitzky-Golay projection S (centre weight c0, sum of squared weights also c0), x - S x of white
    noise of variance s^2 has variance s^2 (1 - c0); a smooth signal leaves almost nothing in it.
    Accelerations only where the navigation measures them."""
    window = window_samples(rec.dt, window_s)
    c0 = float(savgol_coeffs(window, 3)[window // 2])
    channels = {"u": rec.u, "v": rec.v, "r": rec.r}
    if rec.accelerations is not None:
        channels.update(zip(("u_dot", "v_dot", "r_dot"), rec.accelerations, strict=True))
    out = {}
    for name, x in channels.items():
        rest = x - savgol_filter(x, window, 3, mode="interp")
        mad = float(np.median(np.abs(rest - np.median(rest))))
        out[name] = 1.4826 * mad / math.sqrt(1.0 - c0)
    return out


def smoothed_noise_variance(dt: float, window_s: float, std: dict[str, float], derived_accelerations: bool
                            ) -> dict[str, float]:
    """Variance of white noise of standard deviation `std[channel]` after the smoothing above; with
    `derived_accelerations`, the accelerations carry the velocity noise through the derivative fit
    (for a centred window the fit's value and slope are uncorrelated, so the channels stay independent)."""
    window = window_samples(dt, window_s)
    gain = float(np.sum(savgol_coeffs(window, 3) ** 2))
    slope = float(np.sum(savgol_coeffs(window, 3, deriv=1, delta=dt) ** 2))
    out = {c: gain * std[c] ** 2 for c in ("u", "v", "r")}
    for c in ("u", "v", "r"):
        out[f"{c}_dot"] = slope * std[c] ** 2 if derived_accelerations else gain * std[f"{c}_dot"] ** 2
    return out
