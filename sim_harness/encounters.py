"""`swarm sim encounters`: a formation meets another craft from every side, with the rules of the road and without.

Each encounter puts one scripted contact (`swarm.core.contact_tracks`) on a collision course with
a point of the formation: the contact comes from a relative bearing (8 round the compass, 0 dead
ahead, clockwise) at a closing speed (the speed along the line of sight, relative to the fleet:
0.5, 1 and 2 m/s by default), aimed at one of four points of the formation (its centre, half its
length ahead of it and astern, half its breadth to starboard). It meets its aim `RANGE_M / closing`
after `FORMED_S`, when the boats are in formation, or later, so that it first comes within the
rule's horizon (`RISK_HORIZON_S` ahead) no earlier than `FIRST_SEEN_S` after that; the run goes on
`AFTER_S` past the meeting. Closing speeds, not speeds over the ground: at 0.5 m/s over
the ground a craft cannot close a fleet making 0.5 m/s from abaft the beam, and most of the grid
would meet nothing; each row gives the contact's speed over the ground too.

The contact keeps its course and speed whatever happens (it neither gives way nor stands on), so
the fleet's last-moment action is what keeps it clear when it is the stand-on vessel. Every
encounter runs with the rule and again without (`RunSettings.colregs`), the same plant and noise.
Each run is judged (`judge`): the closest approach of any hull's CG to the contact, a near miss
(within the minimum separation plus 1 m) and a collision (within the minimum separation); and with
the rule the situation and role the fleet took, whether a give-way manoeuvre turned to starboard,
whether the stand-on fleet held its course and speed (each boat within `HOLD_COURSE_DEG` and
`HOLD_SPEED_MPS`, over means of `HOLD_WINDOW_S`) until it acted, and how long after the contact was
past the formation was back under `REFORMED_M`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from formation_config.model import Formation
from formation_config.references import formation_references
from sim_harness.engine import RunResult, RunSettings, leader_samples, run
from swarm.core.contact_tracks import ScriptedContact
from swarm.core.fleet_watch import plan_velocity
from swarm.core.rules_of_road import RISK_HORIZON_S, situation
from vessel.errors import InputError

RANGE_M = 100.0  # the contact's distance from the formation's centre at FORMED_S, at the least [m]
FORMED_S = 30.0  # the boats are in formation by then [s]
FIRST_SEEN_S = 10.0  # ... and the contact comes inside the rule's horizon this much later, at the earliest [s]
AFTER_S = 160.0  # the run goes on this long after the contact meets its aim [s]
AIMS = ("centre", "ahead", "astern", "starboard")
HOLD_COURSE_DEG = 5.0
HOLD_SPEED_MPS = 0.05
REFORMED_M = 0.10
REFORMED_WITHIN_S = 90.0
NEAR_EXTRA_M = 1.0  # a near miss is within the minimum separation plus this [m]
ENCOUNTER_M = 20.0  # a contact that came this near counts as an encounter [m]
HOLD_WINDOW_S = 5.0  # a boat's course and speed are judged as their means over this: longer than the
# environment's longest wave period (4.7 s), whose yaw is not an alteration, far shorter than one


@dataclass(frozen=True, slots=True)
class Case:
    bearing_deg: float
    closing_mps: float
    aim: str
    colregs: bool = True


@dataclass(frozen=True, slots=True)
class EncounterJob:
    """Everything one run needs: `evaluate_encounter(job)` depends on nothing else."""

    index: int
    case: Case
    formation: Formation
    settings: RunSettings
    contact: ScriptedContact
    meets_s: float


def cases(bearings: int, closing_mps: Sequence[float], aims: int, compare: bool = True) -> list[Case]:
    if bearings < 1:
        raise InputError(f"--bearings must be at least 1, not {bearings}")
    if not 1 <= aims <= len(AIMS):
        raise InputError(f"--aims must be 1 to {len(AIMS)} (of {', '.join(AIMS)}), not {aims}")
    if not closing_mps or any(not math.isfinite(k) or k <= 0.0 for k in closing_mps):
        raise InputError(f"--speeds must be closing speeds above 0 m/s, not {list(closing_mps)}")
    out = [Case(b * 360.0 / bearings, float(k), aim, rule) for rule in ((True, False) if compare else (True,))
           for b in range(bearings) for k in closing_mps for aim in AIMS[:aims]]
    return out


def _fleet_at(formation: Formation, t: float) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """The formation's centre (its hulls' CGs' mean), the plan's velocity and the CGs, at t of the plan."""
    refs, _ = formation_references(formation, t)
    points = [np.array([refs[v.id].cg_x[0], refs[v.id].cg_y[0]]) for v in formation.vessels if v.id in refs]
    if not points:
        raise InputError(f"formation '{formation.fleet}' has no vessel in formation at {t:g} s to meet a contact")
    return np.mean(points, axis=0), np.array(plan_velocity(leader_samples(formation, t))), points


def contact_for(formation: Formation, case: Case) -> tuple[ScriptedContact, float]:
    """The contact of a case and when it meets its aim [s] (the module docstring)."""
    meets = FORMED_S + max(RANGE_M / case.closing_mps, RISK_HORIZON_S + FIRST_SEEN_S)
    centre, velocity, points = _fleet_at(formation, meets)
    speed = float(np.hypot(*velocity))
    if speed < 1e-6:
        raise InputError(f"formation '{formation.fleet}' does not move at {meets:g} s: no encounter to meet")
    ahead = velocity / speed
    right = np.array([-ahead[1], ahead[0]])  # starboard in North-East
    along = [float((p - centre) @ ahead) for p in points]
    across = [float((p - centre) @ right) for p in points]
    half_length = max(1.5, 0.5 * (max(along) - min(along)))
    half_breadth = max(1.5, 0.5 * (max(across) - min(across)))
    aim = centre + {"centre": 0.0 * ahead, "ahead": half_length * ahead, "astern": -half_length * ahead,
                    "starboard": half_breadth * right}[case.aim]
    course = math.atan2(ahead[1], ahead[0]) + math.radians(case.bearing_deg)
    sight = np.array([math.cos(course), math.sin(course)])  # from the fleet towards the contact
    v = velocity - case.closing_mps * sight
    start = aim - v * meets
    return (ScriptedContact("K1", float(start[0]), float(start[1]), math.degrees(math.atan2(v[1], v[0])) % 360.0,
                            float(np.hypot(*v))), meets)


def plan(formation: Formation, base: RunSettings, all_cases: Sequence[Case]) -> list[EncounterJob]:
    jobs = []
    for k, case in enumerate(all_cases):
        contact, meets = contact_for(formation, case)
        settings = replace(base, duration_s=meets + AFTER_S, contacts=(contact,), colregs=case.colregs)
        jobs.append(EncounterJob(k, case, formation, settings, contact, meets))
    return jobs


def _course_speed(s: dict[str, np.ndarray], rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """A boat's course over ground [rad] and speed [m/s], from its velocity's mean over `HOLD_WINDOW_S`."""
    c, n = np.cos(s["theta"]), np.sin(s["theta"])
    vx, vy = s["u"] * c - s["v"] * n, s["u"] * n + s["v"] * c
    ticks = max(1, round(HOLD_WINDOW_S * rate_hz))
    kernel = np.ones(ticks) / ticks
    vx, vy = np.convolve(vx, kernel, mode="same"), np.convolve(vy, kernel, mode="same")
    return np.arctan2(vy, vx), np.hypot(vx, vy)


def _wrap(a: np.ndarray) -> np.ndarray:
    wrapped: np.ndarray = (a + np.pi) % (2.0 * np.pi) - np.pi
    return wrapped


def judge(result: RunResult, job: EncounterJob) -> dict[str, Any]:
    """One run's row (the module docstring)."""
    f, case = job.formation, job.case
    separation = f.checks.min_separation_m
    contact = result.contacts[job.contact.id]
    best = (math.inf, "", 0.0)
    for vid, s in result.series.items():
        d = np.hypot(s["x"] - contact["x"], s["y"] - contact["y"])
        k = int(np.argmin(d))
        if float(d[k]) < best[0]:
            best = (float(d[k]), vid, float(s["t"][k]))
    centre, velocity, _ = _fleet_at(f, FORMED_S)
    at_formed = job.contact.at(FORMED_S)
    geometric = situation((float(centre[0]), float(centre[1])), (float(velocity[0]), float(velocity[1])), at_formed)
    row: dict[str, Any] = {
        "bearing_deg": case.bearing_deg, "closing_mps": case.closing_mps, "aim": case.aim, "colregs": case.colregs,
        "contact_speed_mps": round(job.contact.speed_mps, 3), "contact_course_deg": round(job.contact.course_deg, 1),
        "meets_s": job.meets_s, "situation": geometric.value, "cpa_m": best[0], "cpa_vessel": best[1],
        "cpa_t": best[2], "encounter": best[0] < ENCOUNTER_M, "near_miss": best[0] < separation + NEAR_EXTRA_M,
        "collision": best[0] < separation}
    if case.colregs:
        row.update(_compliance(result, job, separation))
    return row


def _compliance(result: RunResult, job: EncounterJob, separation: float) -> dict[str, Any]:
    enc = result.encounters[0] if result.encounters else None
    out: dict[str, Any] = {"role": None, "acted_s": None, "passed_s": None, "last_moment": None,
                           "turned_starboard": None, "stood_on": None, "reformed_s": None, "reformed": None}
    if enc is None:
        out["reformed"] = True
        return out
    out.update({k: enc[k] for k in ("role", "acted_s", "passed_s", "last_moment")})
    series = result.series
    t = next(iter(series.values()))["t"]
    acted, detected = enc["acted_s"], float(enc["detected_s"])  # type: ignore[arg-type]
    tracks = {vid: _course_speed(s, job.formation.rate_hz) for vid, s in series.items()}
    if enc["role"] == "give-way" and acted is not None and enc["passed_s"] is not None:
        # the boats' mean course against the plan's between acting and the contact's passing: its
        # greatest departure is to starboard
        plan = np.array([math.atan2(*plan_velocity(leader_samples(job.formation, float(x)))[::-1]) for x in t])
        mean = _wrap(np.mean([_wrap(c - plan) for c, _ in tracks.values()], axis=0))
        window = (t >= max(float(acted), FORMED_S)) & (t <= float(enc["passed_s"]))  # type: ignore[arg-type]
        if window.any():
            k = int(np.argmax(np.abs(mean[window])))
            out["turned_starboard"] = bool(mean[window][k] > math.radians(HOLD_COURSE_DEG))
    if enc["role"] == "stand-on":
        k0 = int(np.searchsorted(t, max(detected, FORMED_S)))
        end = float(acted) if acted is not None else float(enc["passed_s"] or t[-1])  # type: ignore[arg-type]
        k1 = int(np.searchsorted(t, end))
        if k1 > k0:
            held = all(np.all(np.abs(_wrap(c[k0:k1] - c[k0])) <= math.radians(HOLD_COURSE_DEG))
                       and np.all(np.abs(v[k0:k1] - v[k0]) <= HOLD_SPEED_MPS) for c, v in tracks.values())
            out["stood_on"] = bool(held)
    passed = enc["passed_s"]
    if passed is not None:
        worst = np.nanmax(np.vstack([s["error"] for s in series.values()]), axis=0)
        late = np.nonzero((t >= float(passed)) & ~(worst <= REFORMED_M))[0]  # type: ignore[arg-type]
        last = float(t[late[-1]]) if len(late) else float(passed)  # type: ignore[arg-type]
        out["reformed_s"] = last - float(passed)  # type: ignore[arg-type]
        out["reformed"] = bool(out["reformed_s"] <= REFORMED_WITHIN_S and t[-1] - last > 1.0)
    return out


def evaluate_encounter(job: EncounterJob) -> dict[str, Any]:
    """Run one encounter in the in-process engine and judge it (the function the workers run)."""
    return judge(run(job.formation, job.settings), job)


def passes(row: dict[str, Any], min_separation_m: float) -> bool:
    """A run with the rule passes: clear by the separation plus 1 m, and every judged item held."""
    if row["cpa_m"] < min_separation_m + NEAR_EXTRA_M:
        return False
    return all(row.get(k) is not False for k in ("turned_starboard", "stood_on", "reformed"))
