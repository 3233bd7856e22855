"""One row of a vessel's series from the messages of one tick, as the world records it
(`sim_harness.engine.SimWorld.record`), and the small helpers of `sim_harness.ticks`."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from sim_harness.engine import MODES, point_error
from sim_harness.recording import Decoded
from vessel.control.modes import Mode
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics, control_point, leader_kinematics
from vessel.model.prediction import predict
from vessel.model.relation import desired_or_nearest

NAN2 = (math.nan, math.nan)
# Real time: a leader state older than this at the follower's time is not used. Not the node's rule
# (`Freshness.of_formation`, some periods): a recording samples the states at the telemetry rate.
STALE_S = 1.0


def _num(x: Any) -> float:
    return math.nan if x is None else float(x)


def hull_of(m: Decoded) -> tuple[HullState, BodyAcceleration]:
    return (HullState(m["x"], m["y"], m["theta"], m["u"], m["v"], m["r"]),
            BodyAcceleration(m["u_dot"], m["v_dot"], m["r_dot"]))


def by_tick(messages: Iterable[Decoded], key: str = "seq") -> dict[int, Decoded]:
    """Messages by their tick or sequence number (the first of each, as recorded)."""
    out: dict[int, Decoded] = {}
    for m in messages:
        if isinstance(m.get(key), int):
            out.setdefault(m[key], m)
    return out


def row(t: float, vessel_d: float, spec: Any, hull: HullState | None, actual: tuple[float, float],
        leaders: tuple[PointKinematics | None, ...], tel: Decoded | None) -> list[float]:
    """One row of `CHANNELS` (the shape column is filled in later), as `SimWorld.record` makes it;
    `tel` None is a vessel without a computer (idle, no command)."""
    if hull is None:
        g = [math.nan] * 12
    else:
        px, py = control_point(hull, vessel_d)
        # l-l with no point: against where the slot would be born, as the stack steers
        known = all(x is not None for x in leaders)
        target = desired_or_nearest(spec, leaders) if known else None  # type: ignore[arg-type]
        g = [hull.x, hull.y, hull.theta, hull.u, hull.v, hull.r, px, py, *point_error(px, py, target)]
    if tel is None:
        mode, cmd, flags, (y, yd, s, k) = Mode.IDLE, (0.0, 0.0), 0, (NAN2,) * 4
    else:
        mode, cmd, flags = Mode(tel["mode"]), (tel["n_rps"], tel["alpha_rad"]), int(tel["flags"])
        y, yd, s, k = ((_num(p[0]), _num(p[1])) for p in (tel["outputs"], tel["desired"], tel["s"], tel["k"]))
    return [t, *g, *cmd, *actual, float(MODES.index(mode)), *y, *yd, *s, *k,
            float(bool(flags & 1) and mode in (Mode.FORMATION, Mode.DEGRADED)), float(bool(flags & 2)),
            float(bool(flags & 4)), math.nan]


def virtual_view(m: Decoded, age_s: float = 0.0) -> PointKinematics:
    """A virtual leader's state is its own reference: its kinematics, as the world takes them."""
    return predict(leader_kinematics(*hull_of(m)), age_s)


def spans(ticks: list[int]) -> str:
    """'3-7, 12' for [3, 4, 5, 6, 7, 12]."""
    out, start = [], None
    for a, b in zip(ticks, [*ticks[1:], None], strict=True):
        start = a if start is None else start
        if b != a + 1:
            out.append(f"{start}" if start == a else f"{start}-{a}")
            start = None
    return ", ".join(out)
