"""Checks of a formation: pure functions that collect every finding (`Finding`: a code, a severity,
its subject, a message with the numbers and a hint).

Families (the code's prefix): structure (`formation_config.structure`), singular, realisable,
zero-dynamics, feasible, separation, fence (`formation_config.fences`). The physics families run
on the part of the graph that is structurally sound, over the steady formation sampled along the
leaders' planned trajectories (`CheckSettings.horizon_s`, `step_s`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from formation_config.fences import check_fence, check_hazards
from formation_config.model import LL, Formation, Vessel
from formation_config.steady import Track, evaluation_order, steady_tracks
from formation_config.structure import Finding, check_structure, error, warning
from vessel.analysis.disturbance import singular_distance

__all__ = ["Finding", "check_formation", "check_structure", "has_errors"]

NEAR_BAND_FACTOR = 1.5  # warn when d is within this factor of the singular band's edge
FEASIBLE_THRUST_WARNING = 0.9  # warn above this share of the maximum thrust
HEADING_OFFSET_WARNING_RAD = math.radians(30.0)


# --- physics ---------------------------------------------------------------------------------------


def _sound_vessels(formation: Formation, structure: list[Finding]) -> list[Vessel]:
    bad = {f.subject.split("->")[0] for f in structure if f.severity == "error"}
    if any(f.code == "structure.duplicate-id" for f in structure):
        return []
    sound: list[Vessel] = []
    good_ids = {leader.id for leader in formation.leaders}
    for vessel in evaluation_order(formation):
        if vessel.id in bad or not all(x in good_ids for x in vessel.follow.leaders):
            continue
        sound.append(vessel)
        good_ids.add(vessel.id)
    return sound


def _at(track: Track, k: int) -> str:
    return f"t = {track.t[k]:.1f} s"


def check_singular(vessel: Vessel, tracks: dict[str, Track], margin_rad: float) -> list[Finding]:
    findings = []
    settings = vessel.settings
    band = singular_distance(settings.params).band_m
    d = settings.d_m
    vid = vessel.id
    nominal = singular_distance(settings.params).nominal_m
    if band[0] <= d <= band[1]:
        findings.append(error(
            "singular.d-band", vid,
            f"vessel {vid}: d = {d:g} m lies in the singular band {band[0]:.3f}..{band[1]:.3f} m "
            f"of eq 48 (nominal {nominal:.4f} m) under the Table 2 uncertainty",
            f"choose d well above {band[1]:.2f} m (the paper uses 2 m)"))
    elif band[0] / NEAR_BAND_FACTOR <= d <= band[1] * NEAR_BAND_FACTOR:
        findings.append(warning(
            "singular.d-near", vid,
            f"vessel {vid}: d = {d:g} m is within a factor {NEAR_BAND_FACTOR:g} of the singular band "
            f"{band[0]:.3f}..{band[1]:.3f} m",
            f"det(b_hat) stays small near the band; choose d above {band[1] * NEAR_BAND_FACTOR:.2f} m"))
    if isinstance(vessel.follow, LL) and len(vessel.follow.leaders) == 2:
        me = tracks[vid]
        first, second = (tracks[x] for x in vessel.follow.leaders)
        a1 = np.arctan2(me.point_y - first.cg_y, me.point_x - first.cg_x)
        a2 = np.arctan2(me.point_y - second.cg_y, me.point_x - second.cg_x)
        off = np.abs(np.remainder(a2 - a1 + 0.5 * math.pi, math.pi) - 0.5 * math.pi)
        k = int(np.argmin(off))
        if off[k] < margin_rad:
            findings.append(error(
                "singular.collinear", vid,
                f"vessel {vid}: its control point and leaders {first.id}, {second.id} are within "
                f"{math.degrees(off[k]):.1f} deg of collinear at {_at(me, k)} "
                f"(margin {math.degrees(margin_rad):.0f} deg; det b is proportional to the sine)",
                "move the control point off the line through its two leaders, or use l-psi"))
    return findings


TRIANGLE_TOLERANCE_M = 1e-6  # how far a triangle may miss closing before it is unrealisable [m]


def check_realisable(vessel: Vessel, tracks: dict[str, Track]) -> list[Finding]:
    follow = vessel.follow
    if not isinstance(follow, LL) or len(follow.leaders) != 2:
        return []
    first, second = (tracks[x] for x in follow.leaders)
    dist = np.hypot(second.cg_x - first.cg_x, second.cg_y - first.cg_y)
    l13, l23 = follow.l_m
    # A triangle that closes to within a micrometre is a line, which the collinearity check names.
    low, high = abs(l13 - l23), l13 + l23
    bad = (dist > high + TRIANGLE_TOLERANCE_M) | (dist < low - TRIANGLE_TOLERANCE_M)
    if not bad.any():
        return []
    k = int(np.argmax(bad))
    miss = f"{dist[k] - high:.2g} m too far apart" if dist[k] > high else f"{low - dist[k]:.2g} m too close"
    return [error(
        "realisable.triangle", vessel.id,
        f"vessel {vessel.id}: l13 = {l13:g} m and l23 = {l23:g} m cannot meet with its leaders "
        f"{first.id}, {second.id} {dist[k]:.2f} m apart at {_at(first, k)}: {miss} "
        f"(needs {low:.2f} m <= distance <= {high:.2f} m)",
        "make the distances fit the leaders' spacing (triangle inequality)")]


def check_zero_dynamics(vessel: Vessel, tracks: dict[str, Track]) -> list[Finding]:
    """Model-derived zero dynamics at the vessel's planned speeds (ERRATA coefficients)."""
    me = tracks[vessel.id]
    p = vessel.settings.params
    d = vessel.settings.d_m
    lever = p.lever_arm_m
    u = me.point_speed
    u_dot = np.gradient(u, me.t, edge_order=2) if len(u) > 2 else np.zeros_like(u)
    a = p.m33 - p.m22 * lever * d
    b = (p.m11 - p.m22) * (lever + d) * u - p.d22 * lever * d + p.d33
    c = -p.d22 * lever * u + (p.m11 - p.m22) * u * u - lever * p.m22 * u_dot
    vid, kappa = vessel.id, d / lever
    if a == 0.0:
        return []  # the singular family reports this d
    bn, cn = b / a, c / a
    unstable = (bn < 0.0) | (cn < 0.0)
    findings = []
    if unstable.any():
        k = int(np.argmax(unstable))
        findings.append(error(
            "zero-dynamics.unstable", vid,
            f"vessel {vid}: the zero dynamics are unstable for kappa = {kappa:.2f} (d = {d:g} m) at "
            f"{u[k]:.2f} m/s, {_at(me, k)} (a = {a:.3f}, b = {b[k]:.3f}, c = {c[k]:.3f})",
            "increase d: at 0.5 m/s the paper's boat needs kappa > 1.74"))
        return findings
    under = bn * bn - 4.0 * cn < 0.0
    if under.any():
        k = int(np.argmax(under))
        findings.append(warning(
            "zero-dynamics.underdamped", vid,
            f"vessel {vid}: the heading oscillates (underdamped zero dynamics) for kappa = "
            f"{kappa:.2f} at {u[k]:.2f} m/s, {_at(me, k)}",
            "increase d for overdamped zero dynamics (kappa > 5.15 at 0.5 m/s for the paper's boat)"))
    curvature = me.yaw_rate / np.where(u > 1e-6, u, np.inf)
    radius_inv = np.abs(curvature)
    k = int(np.argmax(radius_inv))
    if radius_inv[k] > 1e-9:
        denom = lever * p.d22 + (p.m22 - p.m11) * u[k]
        offset = ((p.d33 - lever * d * p.d22) + ((lever + d) * p.m11 - d * p.m22) * u[k]) * radius_inv[k]
        offset = offset / denom if denom != 0.0 else math.inf
        if abs(offset) > HEADING_OFFSET_WARNING_RAD:
            findings.append(warning(
                "zero-dynamics.heading-offset", vid,
                f"vessel {vid}: on its tightest curve (radius {1 / radius_inv[k]:.1f} m at "
                f"{u[k]:.2f} m/s) the hull settles {math.degrees(abs(offset)):.0f} deg off its path",
                "widen the turn or slow the formation"))
    return findings


def check_feasible(vessel: Vessel, tracks: dict[str, Track]) -> list[Finding]:
    me = tracks[vessel.id]
    settings = vessel.settings
    p = settings.params
    vid = vessel.id
    findings = []
    speed = me.point_speed
    k = int(np.argmax(speed))
    if speed[k] > settings.max_speed_mps:
        findings.append(error(
            "feasible.speed", vid,
            f"vessel {vid} must reach {speed[k]:.2f} m/s at {_at(me, k)}, above its maximum "
            f"{settings.max_speed_mps:g} m/s",
            "slow the leaders, or tighten the formation on curves (outer boats go faster)"))
    push = math.hypot(settings.max_disturbance_n[0], settings.max_disturbance_n[1])
    accel = np.hypot(me.point_x_ddot, me.point_y_ddot)
    needed = p.d11 * speed + p.m11 * accel + push
    k = int(np.argmax(needed))
    share = needed[k] / p.max_thrust_n
    text = (f"vessel {vid} needs about {needed[k]:.1f} N at {_at(me, k)} (drag {p.d11 * speed[k]:.1f} N "
            f"at {speed[k]:.2f} m/s, inertia {p.m11 * accel[k]:.1f} N, disturbance {push:.1f} N) of "
            f"{p.max_thrust_n:.1f} N")
    if share > 1.0:
        findings.append(error("feasible.thrust", vid, text + ": thrust will saturate",
                               "slow the formation or allow a smaller disturbance"))
    elif share > FEASIBLE_THRUST_WARNING:
        findings.append(warning("feasible.thrust", vid,
                                 text + f" ({100 * share:.0f} %): little margin is left",
                                 "slow the formation for margin against gusts"))
    return findings


SEPARATION_CHUNK = 250_000  # pair-samples of the separation check held at once (2 MB an array)


def check_separation(vessels: list[Vessel], tracks: dict[str, Track], minimum: float) -> list[Finding]:
    if len(vessels) < 2:
        return []
    ids = [v.id for v in vessels]
    findings = []
    for what, xs, ys, code, severity in (
        ("hulls", [tracks[i].cg_x for i in ids], [tracks[i].cg_y for i in ids], "separation.hulls",
         "error"),
        ("control points", [tracks[i].point_x for i in ids], [tracks[i].point_y for i in ids],
         "separation.control-points", "warning"),
    ):
        x = np.stack(xs)
        y = np.stack(ys)
        dist = np.full((len(ids), len(ids)), np.inf)
        step = max(1, SEPARATION_CHUNK // (len(ids) * len(ids)))  # memory N x N x step, whatever the horizon
        for k in range(0, x.shape[1], step):
            xk, yk = x[:, k:k + step], y[:, k:k + step]
            np.minimum(dist, np.hypot(xk[:, None, :] - xk[None, :, :], yk[:, None, :] - yk[None, :, :]).min(axis=2),
                       out=dist)
        close = np.argwhere(np.triu(dist < minimum, k=1))
        for i, j in close:
            first, second = sorted((ids[i], ids[j]))
            findings.append(Finding(
                code, severity, f"{first}~{second}",  # type: ignore[arg-type]
                f"the desired {what} of {first} and {second} come within {dist[i, j]:.2f} m "
                f"(minimum {minimum:g} m)",
                "spread the formation: larger l or other bearings"))
    return findings


def check_formation(formation: Formation) -> list[Finding]:
    """Every finding for `formation`: structure first, then physics on the sound part."""
    findings = check_structure(formation)
    sound = _sound_vessels(formation, findings)
    if sound:
        settings = formation.checks
        steps = max(2, round(settings.horizon_s / settings.step_s) + 1)
        t = np.linspace(0.0, settings.horizon_s, steps)
        tracks = steady_tracks(formation, t)
        for vessel in sound:
            findings.extend(check_singular(vessel, tracks, settings.collinear_margin_rad))
            findings.extend(check_realisable(vessel, tracks))
            findings.extend(check_zero_dynamics(vessel, tracks))
            findings.extend(check_feasible(vessel, tracks))
        findings.extend(check_separation(sound, tracks, settings.min_separation_m))
        findings.extend(check_fence(formation, tracks, sound))
        findings.extend(check_hazards(formation, tracks, sound))
    return findings


def has_errors(findings: Iterable[Finding]) -> bool:
    return any(f.severity == "error" for f in findings)
