"""Parameter identification from open-loop trials: eq 12-15 of the paper, and what it leaves out.

With m11 the boat's mass (taken as exact, Sect. 3.2), eq 3 with w_l = 0 rewritten as eq 12,
-m q_l' + A(q_l) q_l + tau = 0, is linear in X = [m22, m33, d11, d22, d33, K_t]. Writing the
thrust of eq 6-9 as K_t times the known T = 2 rho D^4 n|n| (T_x = T cos alpha, T_y = T sin alpha),
each sample gives three rows of Phi X = y:

    surge:  [ v r,     0,  -u,  0,  0,  T_x    ] X = m11 u'
    sway:   [-v',      0,   0, -v,  0,  T_y    ] X = m11 u r
    yaw:    [-u v,   -r',   0,  0, -r, -L T_y  ] X = -m11 u v

Eq 13 (its norm squared, ERRATA) sets the gradient of (1/2) sum |Phi_k X - y_k|^2 to zero; eq 14 is
the normal equations X = Q^-1 B with Q = Phi^T Phi and B = Phi^T y (solved here with the columns
scaled to unit norm, which changes nothing but the rounding).

Uncertainty, two ways:
- eq 15 (the paper's): every measured channel moved by its bound (u +- Delta u, ...), X' re-solved
  each time, Delta X = max |X - X'| per component (`finite_difference_bounds`).
- statistical (beyond the paper): the covariance of the estimate from the residuals,
  Q^-1 S Q^-1 with S the Newey-West (Bartlett) sum of the per-sample scores, because smoothed
  signals leave the residuals correlated over the smoothing window.
The bound written for the gains is the sum: eq 15's systematic part plus three standard deviations.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
NAMES = ("m22", "m33", "d11", "d22", "d33", "thrust_coefficient")
CHANNELS = ("u", "v", "r", "u_dot", "v_dot", "r_dot")

# The manoeuvre that excites each parameter best, for the poor-excitation warning.
REMEDY = {
    "m22": "rudder steps at speed (a zig-zag), whose sway accelerations and Munk moment carry m22",
    "m33": "a zig-zag of rudder steps, whose sharp changes of yaw rate carry the yaw inertia m33",
    "d11": "engine steps (ramps of half a second) on a straight course, where the speed lags the thrust",
    "d22": "turns at larger fixed rudder angles, for a steady sway speed",
    "d33": "turns at several fixed rudder angles, for steady yaw rates of both signs",
    "thrust_coefficient": "engine steps to two or more speeds, which tell the thrust from the surge damping",
}


@dataclass(frozen=True, slots=True)
class Samples:
    """Measured motion and known thrust at N instants, body frame, SI units.

    u, v [m/s], r [rad/s]; u_dot, v_dot [m/s^2], r_dot [rad/s^2]; thrust_x, thrust_y [N per unit
    K_t]: 2 rho D^4 n|n| (cos alpha, sin alpha) of the propellers as applied.
    """

    u: FloatArray
    v: FloatArray
    r: FloatArray
    u_dot: FloatArray
    v_dot: FloatArray
    r_dot: FloatArray
    thrust_x: FloatArray
    thrust_y: FloatArray

    def channels(self) -> dict[str, FloatArray]:
        return {c: getattr(self, c) for c in (*CHANNELS, "thrust_x", "thrust_y")}

    @staticmethod
    def of(channels: Mapping[str, FloatArray]) -> Samples:
        return Samples(*(np.asarray(channels[c], dtype=float) for c in (*CHANNELS, "thrust_x", "thrust_y")))

    def select(self, mask: NDArray[np.bool_]) -> Samples:
        return Samples.of({c: x[mask] for c, x in self.channels().items()})


def regressors(s: Samples, m11: float, lever_arm_m: float) -> tuple[FloatArray, FloatArray]:
    """Eq 12 stacked: Phi (3N x 6) and y (3N), rows ordered surge, sway, yaw per sample."""
    n = s.u.size
    zero = np.zeros(n)
    surge = np.column_stack([s.v * s.r, zero, -s.u, zero, zero, s.thrust_x])
    sway = np.column_stack([-s.v_dot, zero, zero, -s.v, zero, s.thrust_y])
    yaw = np.column_stack([-s.u * s.v, -s.r_dot, zero, zero, -s.r, -lever_arm_m * s.thrust_y])
    phi = np.stack([surge, sway, yaw], axis=1).reshape(3 * n, 6)
    y = np.stack([m11 * s.u_dot, m11 * s.u * s.r, -m11 * s.u * s.v], axis=1).reshape(3 * n)
    return phi, y


def noise_moments(s: Samples, m11: float, variance: Mapping[str, float]) -> tuple[FloatArray, FloatArray]:
    """What measurement noise adds to Phi^T Phi and Phi^T y in expectation (bias compensation).

    `variance`: the noise variance of each smoothed channel (CHANNELS). Noise on a regressor biases
    least squares towards zero, and most along the weakly excited directions (where Phi^T Phi has its
    small eigenvalues), so a few per cent on (d11, K_t) come from centimetre-per-second noise. With
    independent channels, the products carry v e_r + r e_v and so on, and the yaw row's y = -m11 u v
    shares its noise with the m22 column -u v."""
    var = {c: float(variance.get(c, 0.0)) for c in CHANNELS}
    uu, vv, rr = np.sum(s.u**2), np.sum(s.v**2), np.sum(s.r**2)
    n = float(s.u.size)
    vr = rr * var["v"] + vv * var["r"]  # surge: v r
    uv = vv * var["u"] + uu * var["v"]  # yaw: u v
    c = np.zeros((6, 6))
    c[0, 0] = vr + n * var["v_dot"] + uv
    c[1, 1] = n * var["r_dot"]
    c[2, 2] = n * var["u"]
    c[3, 3] = n * var["v"]
    c[4, 4] = n * var["r"]
    d = np.zeros(6)
    d[0] = m11 * uv
    return c, d


def least_squares(phi: FloatArray, y: FloatArray, compensation: tuple[FloatArray, FloatArray] | None = None
                  ) -> FloatArray:
    """Eq 13-14: X = Q^-1 B, Q = Phi^T Phi, B = Phi^T y (columns scaled to unit norm first); with
    `compensation` (C, c) from `noise_moments`, X = (Q - C)^-1 (B - c), the bias-compensated form."""
    scale = np.linalg.norm(phi, axis=0)
    if np.any(scale == 0.0):
        missing = [NAMES[j] for j in np.flatnonzero(scale == 0.0)] if phi.shape[1] == 6 else []
        raise np.linalg.LinAlgError(f"no sample excites {', '.join(missing) or 'a parameter'}")
    scaled = phi / scale
    q = scaled.T @ scaled
    b = scaled.T @ y
    if compensation is not None:
        q = q - compensation[0] / np.outer(scale, scale)
        b = b - compensation[1] / scale
    return np.asarray(np.linalg.solve(q, b) / scale, dtype=float)


def finite_difference_bounds(estimate: Callable[[Mapping[str, FloatArray]], FloatArray],
                             channels: Mapping[str, FloatArray], deltas: Mapping[str, float]) -> FloatArray:
    """Eq 15: Delta X = max |X - X'| componentwise, X' re-estimated with one measured channel moved
    to each end of its bound (c + Delta c, then c - Delta c), the other channels as measured."""
    nominal = estimate(channels)
    worst = np.zeros_like(nominal)
    for name, delta in deltas.items():
        for sign in (1.0, -1.0):
            moved = dict(channels)
            moved[name] = channels[name] + sign * delta
            worst = np.maximum(worst, np.abs(estimate(moved) - nominal))
    return worst


def newey_west_covariance(phi: FloatArray, residual: FloatArray, rows_per_sample: int, lags: int,
                          compensation: FloatArray | None = None) -> FloatArray:
    """Covariance of the least-squares estimate with residuals correlated over up to `lags` samples:
    Q^-1 S Q^-1, S = sum over lags l of w_l (G_l + G_l^T) (w_0 = 1/2, Bartlett weights 1 - l/(lags+1))."""
    k = phi.shape[1]
    scores = (phi * residual[:, None]).reshape(-1, rows_per_sample, k).sum(axis=1)  # (N, k)
    s = scores.T @ scores
    for lag in range(1, min(lags, scores.shape[0] - 1) + 1):
        g = scores[lag:].T @ scores[:-lag]
        s += (1.0 - lag / (lags + 1.0)) * (g + g.T)
    q_inv = np.linalg.inv(phi.T @ phi - (0.0 if compensation is None else compensation))
    dof = max(1, phi.shape[0] - k)
    return np.asarray(q_inv @ s @ q_inv * phi.shape[0] / dof, dtype=float)


@dataclass(frozen=True, slots=True)
class Identified:
    """Estimate, eq 15 bound, statistical standard deviation and total bound, per parameter (NAMES order)."""

    estimate: tuple[float, ...]
    eq15_bound: tuple[float, ...]
    std: tuple[float, ...]
    samples: int
    condition: float
    residual_rms: tuple[float, float, float]  # surge [N], sway [N], yaw [N m]

    @property
    def bound(self) -> tuple[float, ...]:
        """eq 15's systematic bound plus three standard deviations."""
        return tuple(b + 3.0 * s for b, s in zip(self.eq15_bound, self.std, strict=True))

    @property
    def relative_bound(self) -> tuple[float, ...]:
        return tuple(b / abs(x) if x != 0.0 else np.inf for b, x in zip(self.bound, self.estimate, strict=True))

    def value(self, name: str) -> float:
        return self.estimate[NAMES.index(name)]


def identify(samples: Samples, m11: float, lever_arm_m: float, deltas: Mapping[str, float],
             correlation_samples: int, noise_variance: Mapping[str, float] | None = None) -> Identified:
    """Eq 12-15 and the statistical interval on one set of samples (all recordings stacked).

    `deltas`: measurement bounds per channel (CHANNELS; Table 2 for the paper's boat).
    `correlation_samples`: how many samples the residuals stay correlated (the smoothing window).
    `noise_variance`: variance of each smoothed channel's noise; given, the estimate is bias-compensated.
    """

    def solve(channels: Mapping[str, FloatArray]) -> FloatArray:
        s = Samples.of(channels)
        compensation = None if noise_variance is None else noise_moments(s, m11, noise_variance)
        return least_squares(*regressors(s, m11, lever_arm_m), compensation)

    phi, y = regressors(samples, m11, lever_arm_m)
    estimate = solve(samples.channels())

    eq15 = finite_difference_bounds(solve, samples.channels(), deltas)
    residual = y - phi @ estimate
    compensation = None if noise_variance is None else noise_moments(samples, m11, noise_variance)[0]
    cov = newey_west_covariance(phi, residual, 3, correlation_samples, compensation)
    scaled = phi / np.linalg.norm(phi, axis=0)
    rms = np.sqrt(np.mean(residual.reshape(-1, 3) ** 2, axis=0))
    return Identified(tuple(float(x) for x in estimate), tuple(float(x) for x in eq15),
                      tuple(float(x) for x in np.sqrt(np.clip(np.diag(cov), 0.0, None))), samples.u.size,
                      float(np.linalg.cond(scaled.T @ scaled)), (float(rms[0]), float(rms[1]), float(rms[2])))


@dataclass(frozen=True, slots=True)
class ExcitationWarning:
    parameter: str
    relative_bound: float
    remedy: str

    def sentence(self) -> str:
        shown = "more than 1000 %" if self.relative_bound > 10.0 else f"{100 * self.relative_bound:.0f} %"
        return (f"{self.parameter} is poorly excited by these trials (uncertain by {shown}); "
                f"add {self.remedy}")


def excitation_warnings(result: Identified, limit: float = 0.2) -> list[ExcitationWarning]:
    """A warning per parameter whose total bound exceeds `limit` of its value, or whose value is not
    positive (a mass or damping can only be positive), naming the manoeuvre that would help."""
    out = []
    for name, x, rel in zip(NAMES, result.estimate, result.relative_bound, strict=True):
        if x <= 0.0 or rel > limit:
            out.append(ExcitationWarning(name, float(rel) if x > 0.0 else np.inf, REMEDY[name]))
    return out


def segments(leg: Sequence[int] | NDArray[np.int64]) -> NDArray[np.int64]:
    """Leg index per sample with the neutral after a leg counted with that leg (the boat coasts down);
    the neutral before the first leg is -1."""
    out = np.asarray(leg, dtype=np.int64).copy()
    current = -1
    for i, value in enumerate(out):
        current = int(value) if value >= 0 else current
        out[i] = current
    return out
