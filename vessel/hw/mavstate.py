"""From an autopilot's MAVLink navigation to the vessel's state, and RC override channels (pure).

`MavNavAssembler` takes the fields of GLOBAL_POSITION_INT (latitude, longitude and altitude, the
velocity North and East), ATTITUDE (yaw and yaw rate) and LOCAL_POSITION_NED (the EKF's velocity,
floats rather than GLOBAL_POSITION_INT's centimetres per second) with their reception times and gives
x North, y East [m] about the geodetic origin (WGS84, pymap3d), heading, body velocities u, v, yaw
rate r, and body accelerations by the filtered difference of successive samples, as NMEA's
(`vessel.hw.navstate`): each new GLOBAL_POSITION_INT is an epoch, dt from the autopilot's
time_boot_ms. An autopilot gives no body accelerations free of gravity in these messages, so the
node filters nothing with them (`accel_measured` False).

The channel helpers build RC_CHANNELS_OVERRIDE's 18 values: a pulse width on the two channels,
"ignore" on every other; or "release to the radio" on the two.
"""

from __future__ import annotations

import math

from vessel.hw.navstate import check_origin, low_pass, ned_of
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import wrap_angle

MANUAL_MODE = 0  # ArduPilot Rover's custom_mode of MANUAL
ARMED_FLAG = 128  # MAV_MODE_FLAG_SAFETY_ARMED in base_mode
CHANNELS = 18
IGNORE = 65535  # UINT16_MAX: this channel is not overridden
RELEASE_LOW = 0  # channels 1-8: back to the radio
RELEASE_HIGH = 65534  # channels 9-18: back to the radio (0 there means ignore)
LOCAL_VELOCITY_FRESH_S = 0.3  # LOCAL_POSITION_NED's velocity is used while this fresh


def in_control(custom_mode: int, base_mode: int) -> bool:
    """Whether the autopilot takes the computer's override: MANUAL and armed."""
    return custom_mode == MANUAL_MODE and bool(base_mode & ARMED_FLAG)


def override_channels(throttle_channel: int, steering_channel: int, throttle_us: float,
                      steering_us: float) -> list[int]:
    """The 18 chanN_raw values that set the throttle and steering channels (1-based) and ignore the rest."""
    values = [IGNORE] * CHANNELS
    values[throttle_channel - 1] = round(throttle_us)
    values[steering_channel - 1] = round(steering_us)
    return values


def release_channels(throttle_channel: int, steering_channel: int) -> list[int]:
    """The 18 chanN_raw values that hand the throttle and steering channels back to the radio."""
    values = [IGNORE] * CHANNELS
    for ch in (throttle_channel, steering_channel):
        values[ch - 1] = RELEASE_LOW if ch <= 8 else RELEASE_HIGH
    return values


def channel_pulse(values: list[int] | tuple[int, ...], channel: int) -> float | None:
    """The pulse width [us] an override gives `channel` (1-based); None where it ignores or releases it."""
    if not 1 <= channel <= len(values):
        return None
    raw = values[channel - 1]
    return None if raw in (IGNORE, RELEASE_LOW, RELEASE_HIGH) else float(raw)


class MavNavAssembler:
    """The boat's state from GLOBAL_POSITION_INT, ATTITUDE and (where given) LOCAL_POSITION_NED.

    Needed: a position and an attitude, each received within `max_age_s`. `problem` is "" after a
    solution and otherwise says in one sentence why there is none."""

    def __init__(self, origin: tuple[float, float, float], *, max_age_s: float = 0.5,
                 accel_tau_s: float = 0.2) -> None:
        check_origin(origin)
        self._origin = origin
        self._max_age = max_age_s
        self._tau = accel_tau_s
        self._position: tuple[float, float, float, float, float, float] | None = None  # lat, lon, alt, vn, ve, at
        self._attitude: tuple[float, float, float] | None = None  # yaw, yaw rate, at
        self._local: tuple[float, float, float] | None = None  # vn, ve, at
        self._epoch: tuple[float, float, float, float] | None = None  # boot time, u, v, r of the last epoch
        self._accel = (0.0, 0.0, 0.0)
        self.epochs = 0
        self.problem = "no position yet: no GLOBAL_POSITION_INT received"

    def feed_attitude(self, yaw_rad: float, yaw_rate_rps: float, now: float) -> None:
        self._attitude = (wrap_angle(yaw_rad), yaw_rate_rps, now)

    def feed_local_velocity(self, vn_mps: float, ve_mps: float, now: float) -> None:
        self._local = (vn_mps, ve_mps, now)

    def feed_position(self, lat_deg: float, lon_deg: float, alt_m: float, vn_mps: float, ve_mps: float,
                      boot_s: float | None, now: float) -> None:
        """One GLOBAL_POSITION_INT (in degrees, metres and m/s); `boot_s` its time_boot_ms in seconds."""
        self._position = (lat_deg, lon_deg, alt_m, vn_mps, ve_mps, now)
        rates = self._rates(now)
        if isinstance(rates, str):
            self._epoch = None
            return
        self.epochs += 1
        _, u, v, r = rates
        at = now if boot_s is None else boot_s
        old, self._epoch = self._epoch, (at, u, v, r)
        dt = math.inf if old is None else at - old[0]
        if old is None or not 0.0 < dt <= self._max_age:
            self._accel = (0.0, 0.0, 0.0)  # the first epoch, or after a gap (or a reboot of the autopilot)
            return
        self._accel = (low_pass(self._accel[0], u - old[1], dt, self._tau),
                       low_pass(self._accel[1], v - old[2], dt, self._tau),
                       low_pass(self._accel[2], r - old[3], dt, self._tau))

    def _stale(self, what: str, at: float, now: float) -> str:
        age = now - at
        return f"{what} is {age:.2f} s old (limit {self._max_age:g} s)" if age > self._max_age else ""

    def _rates(self, now: float) -> tuple[float, float, float, float] | str:
        """(theta, u, v, r), or the problem that prevents them."""
        if self._attitude is None:
            return "no heading yet: no ATTITUDE received"
        theta, r, at = self._attitude
        if stale := self._stale("ATTITUDE", at, now):
            return stale
        assert self._position is not None
        vn, ve = self._position[3], self._position[4]
        if self._local is not None and now - self._local[2] <= LOCAL_VELOCITY_FRESH_S:
            vn, ve = self._local[0], self._local[1]
        c, s = math.cos(theta), math.sin(theta)
        return theta, vn * c + ve * s, -vn * s + ve * c, r

    def solution(self, now: float) -> tuple[HullState, BodyAcceleration] | None:
        """The state at `now` [s, the reception clock], or None with `problem` saying why."""
        if self._position is None:
            self.problem = "no position yet: no GLOBAL_POSITION_INT received"
            return None
        lat, lon, alt, _, _, at = self._position
        if stale := self._stale("GLOBAL_POSITION_INT", at, now):
            self.problem = stale
            return None
        rates = self._rates(now)
        if isinstance(rates, str):
            self.problem = rates
            return None
        self.problem = ""
        x, y = ned_of(lat, lon, alt, self._origin)
        theta, u, v, r = rates
        return HullState(x, y, theta, u, v, r), BodyAcceleration(*self._accel)
