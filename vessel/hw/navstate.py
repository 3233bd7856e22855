"""From NMEA sentences to the vessel's state in the project's global NED frame.

`NavAssembler` takes parsed sentences (vessel.hw.nmea) with their reception times and gives
x North, y East [m] about a geodetic origin (WGS84, pymap3d), heading theta [rad] clockwise from
North wrapped to (-pi, pi], body velocities u, v [m/s] from speed and course over ground and the
heading, the yaw rate r [rad/s] (ROT when fresh, else the filtered heading difference), and body
accelerations by a filtered difference.
"""

from __future__ import annotations

import math

import pymap3d

from vessel.errors import InputError
from vessel.hw.nmea import DAY_S, GGA, HDT, RMC, ROT, SLOW_MPS, VTG, WGS84, Sentence
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import wrap_angle


def _low_pass(previous: float, delta: float, dt: float, tau: float) -> float:
    """previous + alpha (delta / dt - previous), alpha = dt / (tau + dt), rearranged so dt = 0 is safe."""
    return previous if tau + dt <= 0.0 else previous + (delta - previous * dt) / (tau + dt)


low_pass = _low_pass  # (the MAVLink assembler's too)


def check_origin(origin: tuple[float, float, float]) -> None:
    lat, lon, _ = origin
    if not (all(map(math.isfinite, origin)) and -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise InputError(f"NED origin {origin} must be finite (lat_deg in [-90, 90], lon_deg in [-180, 180], alt_m)")


def ned_of(lat_deg: float, lon_deg: float, alt_m: float, origin: tuple[float, float, float]) -> tuple[float, float]:
    north, east, _ = pymap3d.geodetic2ned(lat_deg, lon_deg, alt_m, *origin, ell=WGS84)
    return float(north), float(east)


def _body_velocity(sog_mps: float, cog_deg: float | None, theta: float) -> tuple[float, float]:
    """u, v [m/s] from speed and course over ground and heading; v = 0, u = sog when too slow for a course."""
    if sog_mps < SLOW_MPS or cog_deg is None:
        return sog_mps, 0.0
    course = math.radians(cog_deg)
    north, east = sog_mps * math.cos(course), sog_mps * math.sin(course)
    return north * math.cos(theta) + east * math.sin(theta), -north * math.sin(theta) + east * math.cos(theta)


class NavAssembler:
    """Builds the vessel's HullState and BodyAcceleration from NMEA sentences.

    Needed at minimum: a position (GGA with quality >= min_quality, or RMC with status A), a heading (HDT)
    and speed and course over ground (VTG or RMC), each received within max_age_s. The yaw rate comes from
    ROT while a valid one is fresh, else from the low-passed difference of successive headings (two HDTs).
    When min_quality > 1, RMC positions are not used (RMC cannot say RTK or not); its speed and course are.

    Each new position epoch (a GGA/RMC with a new time, or any with no time) samples u, v, r as they stand
    and differences them against the previous epoch's sample, dt from the sentence times (midnight wrap
    handled) or else the reception times, through a first-order low-pass (alpha = dt / (tau + dt)). The
    first epoch, and any after a gap longer than max_age_s, gives accelerations 0. Sentences that arrive
    after the position sentence of their epoch enter the next epoch's sample: one epoch of lag. HDT has
    no time field, so the heading-difference yaw rate uses reception times (serial jitter shows in it).

    `problem` is "" after a solution and otherwise says, in one sentence, why the last solution() had none.
    Counters: `accepted` sentences fed, `epochs` position epochs with a fix.
    """

    def __init__(self, origin: tuple[float, float, float], *, max_age_s: float = 0.5, min_quality: int = 1,
                 accel_tau_s: float = 0.2) -> None:
        check_origin(origin)
        if not (max_age_s > 0.0 and accel_tau_s >= 0.0 and math.isfinite(max_age_s + accel_tau_s)):
            raise InputError(f"max_age_s {max_age_s} must be > 0 and accel_tau_s {accel_tau_s} >= 0, both finite")
        self._origin = origin
        self._max_age = max_age_s
        self._min_quality = min_quality
        self._tau = accel_tau_s
        self.accepted = 0
        self.epochs = 0
        self._problem = "no position yet: no GGA or RMC sentence received"
        self._position: tuple[float, float] | None = None  # lat, lon [deg] of the last fix
        self._alt_m = origin[2]
        self._position_at: float | None = None  # reception of the last position sentence, fix or not
        self._no_fix = ""  # why the last position sentence had no fix, "" when it had one
        self._epoch: tuple[float | None, float] | None = None  # (sentence time, reception) of the last epoch
        self._speed: tuple[float, float | None, float] | None = None  # sog [m/s], cog [deg], reception
        self._heading: tuple[float, float] | None = None  # theta [rad], reception
        self._heading_rate: float | None = None  # low-passed heading difference [rad/s]
        self._rot: tuple[float, float] | None = None  # r [rad/s], reception
        self._sample: tuple[float, float, float] | None = None  # u, v, r at the last epoch
        self._accel = (0.0, 0.0, 0.0)

    @property
    def problem(self) -> str:
        """Why the last solution() returned None, in one sentence; "" after a solution."""
        return self._problem

    def feed(self, sentence: Sentence, now: float) -> None:
        """Take in one parsed sentence received at `now` [s, monotonic clock]."""
        self.accepted += 1
        match sentence:
            case GGA():
                if sentence.quality < self._min_quality or sentence.lat_deg is None or sentence.lon_deg is None:
                    self._lost_fix(f"GGA fix quality {sentence.quality} is below the minimum {self._min_quality}"
                                   if sentence.quality < self._min_quality else "GGA has no position", now)
                else:
                    if sentence.alt_m is not None:
                        self._alt_m = sentence.alt_m
                    self._fixed(sentence.lat_deg, sentence.lon_deg, sentence.time_s, now)
            case RMC():
                if sentence.valid and sentence.sog_mps is not None:
                    self._speed = (sentence.sog_mps, sentence.cog_deg, now)
                if self._min_quality > 1:
                    return
                if not sentence.valid or sentence.lat_deg is None or sentence.lon_deg is None:
                    self._lost_fix("RMC status is V (void)" if not sentence.valid else "RMC has no position", now)
                else:
                    self._fixed(sentence.lat_deg, sentence.lon_deg, sentence.time_s, now)
            case VTG():
                if sentence.sog_mps is not None:
                    self._speed = (sentence.sog_mps, sentence.cog_true_deg, now)
            case HDT():
                if sentence.heading_deg is not None:
                    self._new_heading(wrap_angle(math.radians(sentence.heading_deg)), now)
            case ROT():
                if sentence.valid and sentence.rate_deg_per_min is not None:
                    self._rot = (math.radians(sentence.rate_deg_per_min) / 60.0, now)

    def _lost_fix(self, why: str, now: float) -> None:
        self._no_fix = f"GNSS has no fix: {why}"
        self._position_at = now

    def _new_heading(self, theta: float, now: float) -> None:
        if self._heading is not None:
            previous, at = self._heading
            dt, delta = now - at, wrap_angle(theta - previous)
            if not 0.0 <= dt <= self._max_age:
                self._heading_rate = None
            elif self._heading_rate is None:
                self._heading_rate = delta / dt if dt > 0.0 else None
            else:
                self._heading_rate = _low_pass(self._heading_rate, delta, dt, self._tau)
        self._heading = (theta, now)

    def _fixed(self, lat: float, lon: float, time_s: float | None, now: float) -> None:
        self._position, self._position_at, self._no_fix = (lat, lon), now, ""
        previous = self._epoch
        if previous is not None and time_s is not None and time_s == previous[0]:
            return  # GGA and RMC of one epoch
        self._epoch = (time_s, now)
        self.epochs += 1
        rates = self._rates(now)
        if isinstance(rates, str):
            self._sample = None
            return
        sample = rates[1:]
        old, self._sample = self._sample, sample
        if previous is None or old is None:
            dt = math.inf
        elif time_s is not None and previous[0] is not None:
            dt = (time_s - previous[0]) % DAY_S
        else:
            dt = now - previous[1]
        if old is None or not 0.0 <= dt <= self._max_age:
            self._accel = (0.0, 0.0, 0.0)  # first epoch, or a restart after a gap
        else:
            self._accel = (_low_pass(self._accel[0], sample[0] - old[0], dt, self._tau),
                           _low_pass(self._accel[1], sample[1] - old[1], dt, self._tau),
                           _low_pass(self._accel[2], sample[2] - old[2], dt, self._tau))

    def _stale(self, what: str, at: float, now: float) -> str:
        age = now - at
        return f"{what} is {age:.2f} s old (limit {self._max_age:g} s)" if age > self._max_age else ""

    def _rates(self, now: float) -> tuple[float, float, float, float] | str:
        """(theta, u, v, r), or the problem that prevents them."""
        if self._heading is None:
            return "no heading yet: no HDT sentence received"
        theta, heading_at = self._heading
        if stale := self._stale("heading", heading_at, now):
            return stale
        if self._speed is None:
            return "no speed over ground yet: no VTG or valid RMC received"
        sog, cog, speed_at = self._speed
        if stale := self._stale("speed over ground", speed_at, now):
            return stale
        if cog is None and sog >= SLOW_MPS:
            return f"no course over ground while moving at {sog:.2f} m/s"
        if self._rot is not None and not self._stale("ROT", self._rot[1], now):
            r = self._rot[0]
        elif self._heading_rate is not None:
            r = self._heading_rate
        else:
            return "no yaw rate yet: need a fresh valid ROT or two HDT headings"
        u, v = _body_velocity(sog, cog, theta)
        return theta, u, v, r

    def solution(self, now: float) -> tuple[HullState, BodyAcceleration] | None:
        """The state at `now` [s, monotonic], or None with `problem` saying why."""
        if self._position_at is None:
            self._problem = "no position yet: no GGA or RMC sentence received"
        elif stale := self._stale("position", self._position_at, now):
            self._problem = stale
        elif self._no_fix or self._position is None:
            self._problem = self._no_fix or "no position yet"
        elif isinstance(rates := self._rates(now), str):
            self._problem = rates
        else:
            self._problem = ""
            x, y = ned_of(*self._position, self._alt_m, self._origin)
            theta, u, v, r = rates
            return HullState(x, y, theta, u, v, r), BodyAcceleration(*self._accel)
        return None
