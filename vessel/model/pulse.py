"""Pulse widths of the servo switch card: eq 1 (speed controller) and eq 2 (steering servo).

    I_esc   = -0.0002 n^3 + 0.03 n^2 - 2.66 n + 1528   [us], n in rev/s    (eq 1)
    I_servo = 16.25 alpha + 1506                        [us], alpha in deg   (eq 2)

Eq 1 decreases with n (the ESC channel is reversed): 1528 us at rest, about 1240 us at 132 rev/s.
Its derivative never vanishes, so the inverse is found by a safeguarded Newton iteration on the
speed range. Every map clamps to the range and says so in the result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class PulseCalibration:
    """Coefficients of eq 1 and eq 2; the defaults are the paper's boat.

    esc_cubic: (c3, c2, c1, c0) of I = c3 n^3 + c2 n^2 + c1 n + c0 [us], n in rev/s.
    servo_us_per_deg, servo_centre_us: I = servo_us_per_deg * alpha_deg + servo_centre_us.
    """

    esc_cubic: tuple[float, float, float, float] = (-0.0002, 0.03, -2.66, 1528.0)
    servo_us_per_deg: float = 16.25
    servo_centre_us: float = 1506.0


@dataclass(frozen=True, slots=True)
class Clamped:
    """A mapped value, the value asked for, and whether it had to be clamped to the range."""

    value: float
    requested: float
    clamped: bool
    lo: float
    hi: float

    def describe(self, what: str, unit: str) -> str:
        """One sentence for a log or an alert."""
        if not self.clamped:
            return f"{what} {self.value:g} {unit}"
        return (f"{what} {self.requested:g} {unit} is outside [{self.lo:g}, {self.hi:g}] {unit}; "
                f"clamped to {self.value:g} {unit}")


PAPER_CALIBRATION = PulseCalibration()


def _clamp(value: float, lo: float, hi: float) -> tuple[float, bool]:
    if math.isnan(value):
        raise ValueError("cannot map NaN to a pulse width")
    limited = min(max(value, lo), hi)
    return limited, limited != value


def _esc_width(n_rps: float, cal: PulseCalibration) -> float:
    c3, c2, c1, c0 = cal.esc_cubic
    return ((c3 * n_rps + c2) * n_rps + c1) * n_rps + c0


def esc_pulse_us(
    n_rps: float, max_rps: float, cal: PulseCalibration = PAPER_CALIBRATION
) -> Clamped:
    """Eq 1: pulse width [us] for propeller speed n [rev/s], n clamped to [0, max_rps]."""
    n, clamped = _clamp(n_rps, 0.0, max_rps)
    return Clamped(_esc_width(n, cal), n_rps, clamped, 0.0, max_rps)


def esc_speed_rps(
    width_us: float, max_rps: float, cal: PulseCalibration = PAPER_CALIBRATION
) -> Clamped:
    """Inverse of eq 1: propeller speed [rev/s] for a pulse width, clamped to [0, max_rps].

    `value` is the speed; `requested`, `lo` and `hi` are in microseconds (the width range).
    """
    w_rest = _esc_width(0.0, cal)
    w_full = _esc_width(max_rps, cal)
    lo_w, hi_w = min(w_rest, w_full), max(w_rest, w_full)
    width, clamped = _clamp(width_us, lo_w, hi_w)
    c3, c2, c1, _ = cal.esc_cubic
    lo_n, hi_n = 0.0, max_rps
    n = max_rps * (width - w_rest) / (w_full - w_rest)  # chord as the first guess
    for _ in range(60):
        residual = _esc_width(n, cal) - width
        if abs(residual) < 1e-10:
            break
        # Keep a bracket so the iteration cannot leave [0, max_rps].
        if (residual > 0.0) == (w_full < w_rest):
            lo_n = n
        else:
            hi_n = n
        slope = (3.0 * c3 * n + 2.0 * c2) * n + c1
        step = n - residual / slope if slope != 0.0 else math.nan
        n = step if lo_n < step < hi_n else 0.5 * (lo_n + hi_n)
    return Clamped(n, width_us, clamped, lo_w, hi_w)


def servo_pulse_us(
    alpha_rad: float, limit_rad: float, cal: PulseCalibration = PAPER_CALIBRATION
) -> Clamped:
    """Eq 2: pulse width [us] for propeller angle alpha [rad], clamped to +-limit."""
    alpha, clamped = _clamp(alpha_rad, -limit_rad, limit_rad)
    width = cal.servo_us_per_deg * math.degrees(alpha) + cal.servo_centre_us
    return Clamped(width, alpha_rad, clamped, -limit_rad, limit_rad)


def servo_angle_rad(
    width_us: float, limit_rad: float, cal: PulseCalibration = PAPER_CALIBRATION
) -> Clamped:
    """Inverse of eq 2: propeller angle [rad] for a pulse width, clamped to the servo range.

    `value` is the angle; `requested`, `lo` and `hi` are in microseconds.
    """
    ends = (servo_pulse_us(-limit_rad, limit_rad, cal).value,
            servo_pulse_us(limit_rad, limit_rad, cal).value)
    lo_w, hi_w = min(ends), max(ends)
    width, clamped = _clamp(width_us, lo_w, hi_w)
    alpha = math.radians((width - cal.servo_centre_us) / cal.servo_us_per_deg)
    return Clamped(alpha, width_us, clamped, lo_w, hi_w)
