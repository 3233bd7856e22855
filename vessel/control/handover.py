"""The hand-over checks of one follower's stack: when a mode may give way to the next.

Each tick the stack (`vessel.control.stack`) asks what the mode machine needs to know of the slot:
whether course keeping is in tune with its reference (`in_tune`), why formation cannot hold the
slot (`slot_checks`: the l-l mirror point near, the propeller stopped), whether a rejoin is over,
whether a boat that has held a slot is far behind it (`far_behind`), and whether the geometry the
sliding-mode law needs holds (`geometry_ok`: the control point off its leaders, det(b_hat) away from
0). Course keeping's reference, leaning back to the slot's lane, is worked out here too
(`course_reference`, `lean`). `HandOver` keeps what these checks remember between ticks; the rest
are pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from vessel.control.base import ControlContext
from vessel.control.modes import Mode
from vessel.control.paths import transition_time
from vessel.control.pid import CourseReference
from vessel.model.dynamics import HullState
from vessel.model.geometry import PointKinematics

Slot = tuple[tuple[float, float], tuple[float, float]]  # the slot's point and velocity [m, m/s]


def along_across(point: tuple[float, float], target: Slot | None
                  ) -> tuple[float, float] | None:
    """Where `point` is from the slot, ahead along the slot's course and to starboard of it [m];
    None without a slot or with a slot at rest."""
    if target is None:
        return None
    (sx, sy), (vx, vy) = target
    speed = math.hypot(vx, vy)
    if speed < 1e-6:
        return None
    dx, dy = point[0] - sx, point[1] - sy
    return (dx * vx + dy * vy) / speed, (-dx * vy + dy * vx) / speed



@dataclass(slots=True)
class HandOver:
    """What the hand-over checks remember between ticks: since when course keeping has been in
    tune, since when the propeller has been stopped in formation, whether the control point is off
    its side of the leaders' line, and whether the boat has held a slot (kept over a new relation)."""

    flown: bool = False  # it has held a slot in formation (from then on, far behind one it rejoins)
    tuned_since: float | None = None
    no_thrust_since: float | None = None
    off_side: bool = False

    def reset(self) -> None:
        """A new relation: the checks start again (the boat has still held a slot)."""
        self.tuned_since = None
        self.no_thrust_since = None
        self.off_side = False

    @staticmethod
    def switched(context: ControlContext, point: tuple[float, float], target: Slot | None) -> str:
        """Why the relation changed, as the transition's reason: how far the new slot is and how
        long the way there takes."""
        if target is None:
            return "a new relation, with no slot where its leaders are now"
        distance, duration = transition_time(point, target, context.transition)
        return f"a new relation: {distance:.2f} m to its slot, over {duration:.0f} s"

    def slot_checks(self, context: ControlContext, mode: Mode, n_rps: float, t: float, point: tuple[float, float],
                    leaders: tuple[PointKinematics, ...], target: Slot | None, side: bool = True) -> tuple[str, bool]:
        """Why formation cannot hold the slot now ("" when it can), and whether a rejoin is over.

        l-l: the control point's distance from the line of its leaders, on the file's side, against
        the slot's; under `side_fraction` of it the mirror point is near, and formation gives way to
        rejoin until it is out past `side_back_fraction` again. Any scheme: the propeller stopped in
        formation for `no_thrust_s` (the law asks for a force astern: the slot is behind). A rejoin
        is over when p (`point`) is behind the slot by `rejoin_box_m[1]`-`[0]` m and within `[2]` m abeam.
        `mode`: the mode on the tick before; `n_rps`: the propeller speed it last applied."""
        m = context.monitor
        spec = context.spec
        px, py = point
        reason = ""
        if side and spec.scheme == "l-l" and len(leaders) == 2 and target is not None:
            q1, q2 = leaders
            ex, ey = q2.x - q1.x, q2.y - q1.y
            base = math.hypot(ex, ey)
            if base > 1e-9:
                sign = 1.0 if spec.side == "right" else -1.0
                h = sign * (ex * (py - q1.y) - ey * (px - q1.x)) / base
                (sx, sy), _ = target
                h_slot = sign * (ex * (sy - q1.y) - ey * (sx - q1.x)) / base
                limit = m.side_back_fraction if self.off_side else m.side_fraction
                self.off_side = h < limit * h_slot
                if self.off_side and h < 0.0:  # across the line: say so, "near" would mislead
                    reason = (f"{-h:.2f} m across the line of its leaders, on the mirror side "
                              f"(its slot is {h_slot:.2f} m on the other side)")
                elif self.off_side:
                    reason = (f"{h:.2f} m from the line of its leaders on its side (the slot {h_slot:.2f} m): "
                              "the mirror point is near")
        if mode in (Mode.FORMATION, Mode.TRANSITION) and n_rps < 1.0:
            if self.no_thrust_since is None:
                self.no_thrust_since = t
            if not reason and t - self.no_thrust_since >= m.no_thrust_s:
                reason = f"no thrust for {t - self.no_thrust_since:.1f} s: the slot is behind"
        else:
            self.no_thrust_since = None
        if target is None:
            if side and not reason and spec.scheme == "l-l" and len(leaders) == 2:  # (a transition flies to its point)
                base = math.hypot(leaders[1].x - leaders[0].x, leaders[1].y - leaders[0].y)
                l13, l23 = spec.targets
                reason = (f"no slot: its leaders are {base:.2f} m apart, and l13 = {l13:.2f} m and "
                          f"l23 = {l23:.2f} m meet only between {abs(l13 - l23):.2f} and {l13 + l23:.2f} m")
            return reason, False
        offset = along_across(point, target)
        if offset is None:
            return reason, False
        far, near, abeam = m.rejoin_box_m
        return reason, -far <= offset[0] <= -near and abs(offset[1]) <= abeam

    def far_behind(self, context: ControlContext, point: tuple[float, float], target: Slot | None, mode: Mode) -> str:
        """Why a boat that has held a slot rejoins rather than closes through the planner: more than
        `far_behind_m` behind it along the slot's course, or in course keeping (which cannot get in
        tune there) more than `init_off_m` off it ("" if neither)."""
        m, offset = context.monitor, along_across(point, target) if self.flown else None
        if offset is not None and mode is Mode.INIT and math.hypot(*offset) > m.init_off_m:
            return f"{math.hypot(*offset):.1f} m off its slot in course keeping: rejoin steers to it"
        if offset is None or mode not in (Mode.INIT, Mode.FORMATION) or offset[0] >= -m.far_behind_m:
            return ""
        return f"{-offset[0]:.1f} m behind its slot: rejoin catches up at up to its top speed"

    def in_tune(self, context: ControlContext, t: float, own: HullState, ref: CourseReference | None) -> bool:
        """Whether course keeping has held its reference's speed and heading within the monitor's
        bounds for `tune_hold_s`."""
        m = context.monitor
        ok = (ref is not None and abs(own.u - ref.u) < m.tune_speed_mps
              and abs(math.remainder(own.theta - ref.theta, math.tau)) < m.tune_heading_rad)
        if not ok:
            self.tuned_since = None
            return False
        if self.tuned_since is None:
            self.tuned_since = t
        return t - self.tuned_since >= m.tune_hold_s


def course_reference(target: Slot | None, usable: tuple[PointKinematics, ...]) -> CourseReference | None:
    """Course keeping's reference: the desired point's speed and course (the leader's own
    velocity where the relation has no point), and the leader's yaw rate."""
    if not usable:
        return None
    lead = usable[0]
    if target is None:
        vx, vy = lead.x_dot, lead.y_dot
    else:
        vx, vy = target[1]
    speed = math.hypot(vx, vy)
    heading = math.atan2(vy, vx) if speed > 1e-6 else lead.theta
    return CourseReference(speed, 0.0, heading, lead.theta_dot)

def lean(context: ControlContext, formation_enabled: bool, ref: CourseReference | None, target: Slot | None,
         point: tuple[float, float]) -> CourseReference | None:
    """What course keeping steers: its reference, leaning back to the slot's lane by `lane_gain`
    per metre the control point is abeam of the slot beyond `lane_m` (up to `lane_max_rad`): a
    side force, a plant unlike the model and the hulls it keeps clear of set it aside, and a boat
    kept out of tune by its neighbours would drift into the next lane. In tune only once back in
    its lane; along it the planner closes after the hand-over. Not with formation off."""
    offset = along_across(point, target)
    m = context.monitor
    if ref is None or offset is None or not formation_enabled or abs(offset[1]) <= m.lane_m:
        return ref
    lean = min(m.lane_max_rad, m.lane_gain_rad_per_m * (abs(offset[1]) - m.lane_m))
    return replace(ref, theta=ref.theta - math.copysign(lean, offset[1]))


def geometry_ok(context: ControlContext, point: tuple[float, float], leaders: tuple[PointKinematics, ...],
                relation: bool = True) -> bool:
    """The control point (`point`) is off every leader, and for l-l (`relation`: its model is the
    one flown) the leaders are not nearly collinear with it (det(b_hat) away from 0, half the
    monitor's margin)."""
    px, py = point
    for q in leaders:
        if math.hypot(px - q.x, py - q.y) < 1e-3:
            return False
    if relation and context.spec.scheme == "l-l" and len(leaders) == 2:
        a1 = math.atan2(py - leaders[0].y, px - leaders[0].x)
        a2 = math.atan2(py - leaders[1].y, px - leaders[1].x)
        return abs(math.sin(a2 - a1)) >= 0.5 * context.monitor.det_margin
    return True

