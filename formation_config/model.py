"""The formation graph: virtual leaders with trajectories, and vessels each with one follow relation.

Nodes are identified by id. A vessel follows either one node (`LPsi`: distance l from the leader's
CG to the follower's control point, and bearing psi of that point relative to the leader's heading)
or two distinct nodes (`LL`: distances l13 and l23, and `side`, which of the two mirror solutions:
left or right of the line from the first leader to the second). Leaders may be virtual leaders or
other vessels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from formation_config.trajectories import Trajectory
from vessel.control.base import DEFAULT_FAILSAFE
from vessel.model.fence import Fence
from vessel.model.hazards import Hazard
from vessel.model.params import VesselParams
from vessel.model.relation import FollowSpec, Side


@dataclass(frozen=True, slots=True)
class LPsi:
    """l-psi: `l_m` [m] from the leader's CG to the control point, at `psi_rad` [rad] from the
    leader's heading (clockwise; pi is straight behind). `extra_leaders` holds any further ids a
    file named, so that the checks can report them."""

    leader: str
    l_m: float
    psi_rad: float
    extra_leaders: tuple[str, ...] = ()
    scheme: str = "l-psi"

    @property
    def leaders(self) -> tuple[str, ...]:
        return (self.leader, *self.extra_leaders)


@dataclass(frozen=True, slots=True)
class LL:
    """l-l: `l_m` = (l13, l23) [m] to the CGs of `leaders` = (first, second); `side` of the line
    from the first to the second."""

    leaders: tuple[str, ...]
    l_m: tuple[float, ...]
    side: Side
    scheme: str = "l-l"


Follow = LPsi | LL


@dataclass(frozen=True, slots=True)
class VesselSettings:
    """Per-vessel settings: [defaults] of the file, overridden by the vessel's own keys.

    d_m: control point ahead of the CG [m]. lambda_per_s, phi_mps, eta_mps2: sliding-mode settings
    (Table 4). max_disturbance_n: the largest disturbance (surge, sway, yaw) [N, N, N m] the gains
    must reject. max_speed_mps: the boat's top speed. leader_feedback: the share of a vessel leader's
    deviation from its reference this follower answers (`vessel.model.reference.leader_view`).
    failsafe: what the boat does in failsafe, "hold", "return" (to `home`, the file's) or "drift"
    (`vessel.control.failsafe`).
    """

    params: VesselParams
    params_source: str
    d_m: float
    lambda_per_s: float
    phi_mps: float
    eta_mps2: float
    max_disturbance_n: tuple[float, float, float]
    max_speed_mps: float
    leader_feedback: float = 0.5
    failsafe: str = DEFAULT_FAILSAFE
    home: tuple[float, float] | None = None  # the file's home point [m, NED], where "return" goes
    fence: Fence | None = None  # the file's geofence (`vessel.model.fence`)
    hazards: tuple[Hazard, ...] = ()  # the file's fixed hazards (`vessel.model.hazards`)


@dataclass(frozen=True, slots=True)
class Leader:
    id: str
    trajectory: Trajectory


@dataclass(frozen=True, slots=True)
class Vessel:
    id: str
    follow: Follow
    settings: VesselSettings

    def follow_spec(self) -> FollowSpec:
        """The relation as the controller takes it."""
        f = self.follow
        if isinstance(f, LPsi):
            return FollowSpec("l-psi", (f.l_m, f.psi_rad))
        return FollowSpec("l-l", (f.l_m[0], f.l_m[1]), f.side)


@dataclass(frozen=True, slots=True)
class CheckSettings:
    """How strict the checks are: minimum separation [m], collinearity margin [rad], and the horizon
    [s] and step [s] at which the leaders' planned trajectories are sampled; and at run time, the
    error [m] a follower in formation may keep for 2 s before its node raises `formation.error`,
    and the speed [m/s] at which a lost boat's hull may drift from where it is predicted to be (the
    room every boat keeps from it grows at this rate); None: worked out from the hull's damping and
    its disturbance estimate, or the largest disturbance its gains are built for (docs/model.md)."""

    min_separation_m: float = 1.6
    collinear_margin_rad: float = 0.2617993877991494  # 15 deg
    horizon_s: float = 120.0
    step_s: float = 0.5
    error_alert_m: float = 1.0
    lost_drift_mps: float | None = None


REPAIR_DELAY_S = 3.0  # default of the file's `repair_delay_s` [s]
TELEMETRY_HZ = 5.0  # default of the file's `telemetry_hz` [Hz]
STALE_PERIODS = 3.0  # default of the file's `stale_periods`: a leader is stale after this many periods of silence
LINK_LATENCY_S = 0.0  # default of the file's `link_latency_s`: the mesh's one-way latency bound [s]


@dataclass(frozen=True, slots=True)
class Formation:
    fleet: str
    rate_hz: float
    leaders: tuple[Leader, ...]
    vessels: tuple[Vessel, ...]
    origin: tuple[float, float] | None = None
    checks: CheckSettings = field(default_factory=CheckSettings)
    source: str = "<memory>"
    repair_delay_s: float = REPAIR_DELAY_S  # a leader lost this long: its followers repair the graph
    telemetry_hz: float = TELEMETRY_HZ  # telemetry rate, at most rate_hz (state goes at rate_hz)
    fence: Fence | None = None  # where the boats may go (`vessel.model.fence`); None: anywhere
    hazards: tuple[Hazard, ...] = ()  # what no boat may come near (`vessel.model.hazards`)
    stale_periods: float = STALE_PERIODS  # a leader is stale after this many periods (rate_hz) of silence ...
    link_latency_s: float = LINK_LATENCY_S  # ... beyond the mesh's one-way latency bound [s]

    @property
    def telemetry_every(self) -> int:
        """Telemetry goes out on every this many ticks (the nearest whole divisor of the rate)."""
        return max(1, round(self.rate_hz / self.telemetry_hz))

    def node_ids(self) -> list[str]:
        return [n.id for n in self.leaders] + [v.id for v in self.vessels]

    def vessel(self, vessel_id: str) -> Vessel:
        for v in self.vessels:
            if v.id == vessel_id:
                return v
        raise KeyError(vessel_id)

    def control_distance(self, node_id: str) -> float:
        """d [m] of a vessel; 0 for a virtual leader (its reference point is its CG)."""
        for v in self.vessels:
            if v.id == node_id:
                return v.settings.d_m
        return 0.0

    def followers_of(self, node_id: str) -> list[str]:
        return [v.id for v in self.vessels if node_id in v.follow.leaders]
