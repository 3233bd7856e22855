"""Every check: a minimal formation that triggers it and one that just passes it."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import pytest

from formation_config.checks import check_formation
from tests.formations import base, formation, ll_behind

PAPER_BOAT = Path(__file__).resolve().parents[1] / "vessel" / "data" / "paper_boat.toml"


def codes(doc, source="test.toml"):
    return {f.code: f for f in check_formation(formation(doc, source))}


def assert_triggers(doc, code, subject=None, source="test.toml"):
    found = codes(doc, source)
    assert code in found, f"{code} not in {sorted(found)}"
    finding = found[code]
    if subject is not None:
        assert finding.subject == subject
    assert re.search(r"\d", finding.message), finding.message  # messages carry numbers
    for name in finding.subject.replace("->", "~").split("~"):  # ... and name their subjects
        assert name == "formation" or name in finding.message, finding.message
    assert finding.hint
    return finding


def assert_passes(doc, code, source="test.toml"):
    found = codes(doc, source)
    assert code not in found, found.get(code)


def vessel(doc, **changes):
    out = copy.deepcopy(doc)
    out["vessels"][0].update(changes)
    return out


def test_base_formation_is_clean():
    assert check_formation(formation(base())) == []


# --- structure ----------------------------------------------------------------------------------


@pytest.mark.parametrize(("bad", "good"), [(0.5, 1.0), (60.0, 50.0)])
def test_rate(bad, good):
    assert_triggers({**base(), "rate_hz": bad}, "structure.rate", "formation")
    assert_passes({**base(), "rate_hz": good}, "structure.rate")


def test_duplicate_id():
    doc = base()
    doc["vessels"].append(copy.deepcopy(doc["vessels"][0]))
    f = assert_triggers(doc, "structure.duplicate-id", "F1")
    assert "2 times" in f.message
    doc["vessels"][1]["id"] = "F2"
    assert_passes(doc, "structure.duplicate-id")


def test_no_virtual_leader():
    doc = {"fleet": "t", "rate_hz": 20.0, "vessels": [
        {"id": "F1", "follow": {"scheme": "l-psi", "leader": "F2", "l_m": 3.0, "psi_deg": 180.0}},
        {"id": "F2", "follow": {"scheme": "l-psi", "leader": "F1", "l_m": 3.0, "psi_deg": 180.0}}]}
    assert_triggers(doc, "structure.no-virtual-leader", "formation")
    assert_passes(base(), "structure.no-virtual-leader")


def test_unknown_leader_and_self_follow():
    doc = vessel(base(), follow={**ll_behind(1.5), "leaders": ["L1", "L3"]})
    f = assert_triggers(doc, "structure.unknown-leader", "F1->L3")
    assert "'L3'" in f.message
    assert_passes(base(), "structure.unknown-leader")
    doc = vessel(base(), follow={"scheme": "l-psi", "leader": "F1", "l_m": 3.0, "psi_deg": 180.0})
    assert_triggers(doc, "structure.self-follow", "F1")
    doc = vessel(base(), follow={"scheme": "l-psi", "leader": "L1", "l_m": 3.0, "psi_deg": 180.0})
    assert_passes(doc, "structure.self-follow")


def test_leader_counts_and_same_leader():
    doc = vessel(base(), follow={"scheme": "l-psi", "leaders": ["L1", "L2"], "l_m": 3.0,
                                 "psi_deg": 180.0})
    assert_triggers(doc, "structure.leader-count", "F1")
    doc = vessel(base(), follow={**ll_behind(1.5), "leaders": ["L1"], "l_m": [1.677]})
    assert_triggers(doc, "structure.leader-count", "F1")
    assert_passes(base(), "structure.leader-count")
    doc = vessel(base(), follow={**ll_behind(1.5), "leaders": ["L1", "L1"]})
    assert_triggers(doc, "structure.same-leader", "F1")
    assert_passes(base(), "structure.same-leader")


def test_distance_count_and_positive_distances():
    doc = vessel(base(), follow={**ll_behind(1.5), "l_m": [1.677]})
    assert_triggers(doc, "structure.distance-count", "F1")
    assert_passes(base(), "structure.distance-count")
    doc = vessel(base(), follow={"scheme": "l-psi", "leader": "L1", "l_m": 0.0, "psi_deg": 180.0})
    assert_triggers(doc, "structure.distance", "F1")
    doc = vessel(base(), follow={"scheme": "l-psi", "leader": "L1", "l_m": 0.1, "psi_deg": 180.0})
    assert_passes(doc, "structure.distance")
    assert_triggers(vessel(base(), d_m=0.0), "structure.distance", "F1")
    assert_passes(vessel(base(), d_m=2.0), "structure.distance")


def test_cycle_and_unreachable():
    follow = {"scheme": "l-psi", "l_m": 3.0, "psi_deg": 180.0}
    doc = base()
    doc["vessels"] = [
        {"id": "F1", "follow": {**follow, "leader": "F3"}},
        {"id": "F3", "follow": {**follow, "leader": "F1"}},
        {"id": "F2", "follow": {**follow, "leader": "F1"}},
    ]
    found = [f for f in check_formation(formation(doc))]
    cycle = {f.subject for f in found if f.code == "structure.cycle"}
    unreachable = {f.subject for f in found if f.code == "structure.unreachable"}
    assert cycle == {"F1", "F3"} and unreachable == {"F2"}
    doc["vessels"][0]["follow"]["leader"] = "L1"
    found = codes(doc)
    assert "structure.cycle" not in found and "structure.unreachable" not in found


# --- singular -------------------------------------------------------------------------------------


def test_d_in_and_near_the_singular_band():
    f = assert_triggers(vessel(base(), d_m=0.3), "singular.d-band", "F1")
    assert "0.008" in f.message and "0.468" in f.message
    assert_passes(vessel(base(), d_m=0.469), "singular.d-band")
    assert_triggers(vessel(base(), d_m=0.6), "singular.d-near", "F1")
    assert_passes(vessel(base(), d_m=0.71), "singular.d-near")


def test_collinear_control_point():
    # Behind the middle of two leaders 1.5 m apart at distance a, the angle at p is 2 atan(0.75/a).
    def behind(angle_deg):
        return vessel(base(), follow=ll_behind(0.75 / math.tan(math.radians(angle_deg / 2))))

    f = assert_triggers(behind(14.0), "singular.collinear", "F1")
    assert "14.0 deg" in f.message
    assert_passes(behind(16.0), "singular.collinear")


def test_collinear_along_the_planned_trajectories():
    doc = base()
    # L2 slowly pulls ahead: after a while F1's control point lines up with the two leaders.
    doc["leaders"][1]["speed_mps"] = 0.55
    f = assert_triggers(doc, "singular.collinear", "F1")
    assert "t = 0.0 s" not in f.message
    assert_passes(base(), "singular.collinear")


# --- realisable ---------------------------------------------------------------------------------


def test_triangle_inequality():
    too_short = {**ll_behind(1.5), "l_m": [0.74, 0.74]}
    f = assert_triggers(vessel(base(), follow=too_short), "realisable.triangle", "F1")
    assert "1.50 m apart" in f.message
    assert_passes(vessel(base(), follow={**ll_behind(1.5), "l_m": [0.76, 0.76]}),
                  "realisable.triangle")
    lopsided = {**ll_behind(1.5), "l_m": [3.0, 1.4]}  # |l13 - l23| = 1.6 > 1.5
    assert_triggers(vessel(base(), follow=lopsided), "realisable.triangle")
    assert_passes(vessel(base(), follow={**ll_behind(1.5), "l_m": [3.0, 1.6]}), "realisable.triangle")


def test_a_triangle_refused_says_by_how_much_and_one_that_just_closes_is_a_line():
    f = assert_triggers(vessel(base(), follow={**ll_behind(1.5), "l_m": [0.7, 0.7]}), "realisable.triangle")
    assert "1.50 m apart at" in f.message and ": 0.1 m too far apart (needs 0.00 m <= distance <= 1.40 m)" in f.message
    f = assert_triggers(vessel(base(), follow={**ll_behind(1.5), "l_m": [3.0, 1.3]}), "realisable.triangle")
    assert ": 0.2 m too close" in f.message
    # l13 + l23 equal to the leaders' spacing: the point is on their line, named as such, and not as
    # a triangle that cannot close (whose bounds, printed to the centimetre, would hold the value).
    on_line = vessel(base(), follow={**ll_behind(1.5), "l_m": [0.75, 0.75]})
    assert_passes(on_line, "realisable.triangle")
    assert_triggers(on_line, "singular.collinear")


# --- zero dynamics (a boat whose m33 is known to 5 %, so that small d is not in the band) -----------


@pytest.fixture()
def precise_boat(tmp_path):
    path = tmp_path / "precise.toml"
    path.write_text(PAPER_BOAT.read_text().replace("m33 = 0.963", "m33 = 0.05"))
    return path


def test_unstable_and_underdamped_zero_dynamics(precise_boat):
    source = str(precise_boat.parent / "f.toml")
    doc = {**base(), "defaults": {"params": str(precise_boat)}}
    # At 0.5 m/s the model gives unstable below kappa 1.74 and underdamped below 5.15 (L = 0.21 m).
    assert_triggers(vessel(doc, d_m=1.70 * 0.21), "zero-dynamics.unstable", "F1", source)
    assert_passes(vessel(doc, d_m=1.78 * 0.21), "zero-dynamics.unstable", source)
    assert_triggers(vessel(doc, d_m=1.78 * 0.21), "zero-dynamics.underdamped", "F1", source)
    assert_passes(vessel(doc, d_m=5.2 * 0.21), "zero-dynamics.underdamped", source)


def test_heading_offset_on_tight_curves():
    def circle(speed, rate_deg):
        return {"fleet": "t", "rate_hz": 20.0,
                "leaders": [{"id": "L1", "trajectory": "circle", "speed_mps": speed,
                             "yaw_rate_deg_s": rate_deg,
                             "start": {"x_m": 0.0, "y_m": 0.0, "heading_deg": 0.0}}],
                "vessels": [{"id": "F1", "follow": {"scheme": "l-psi", "leader": "L1", "l_m": 2.0,
                                                    "psi_deg": 180.0}}]}

    assert_triggers(circle(0.5, -25.0), "zero-dynamics.heading-offset", "F1")
    assert_passes(circle(0.5, -10.0), "zero-dynamics.heading-offset")


# --- feasible -------------------------------------------------------------------------------------


def test_speed_limit():
    f = assert_triggers(base(speed=1.05), "feasible.speed", "F1")
    assert "1.05 m/s" in f.message
    assert_passes(base(speed=0.95), "feasible.speed")


def test_outer_boat_on_a_curve_is_faster():
    # Leaders turning at 0.1 rad/s; a follower 6 m to the outside of the turn moves faster.
    def outside(l_m):
        return {"fleet": "t", "rate_hz": 20.0,
                "leaders": [{"id": "L1", "trajectory": "circle", "speed_mps": 0.6,
                             "yaw_rate_deg_s": -5.7296,
                             "start": {"x_m": 0.0, "y_m": 0.0, "heading_deg": 0.0}}],
                "vessels": [{"id": "F1", "follow": {"scheme": "l-psi", "leader": "L1", "l_m": l_m,
                                                    "psi_deg": 90.0}}]}

    assert_triggers(outside(4.6), "feasible.speed", "F1")  # radius 6 + 4.6 -> 1.06 m/s
    assert_passes(outside(3.6), "feasible.speed")


def test_thrust_margin():
    f = assert_triggers(base(speed=0.9), "feasible.thrust", "F1")
    assert f.severity == "error" and "22.1 N" in f.message
    f = assert_triggers(base(speed=0.76), "feasible.thrust", "F1")
    assert f.severity == "warning"
    assert_passes(base(speed=0.6), "feasible.thrust")
    calm = {**base(speed=0.93), "defaults": {"max_disturbance_n": [0.5, 0.5]}}
    assert codes(calm)["feasible.thrust"].severity == "warning"


# --- separation -----------------------------------------------------------------------------------


def _pair(l_m, d2=2.0):
    doc = base()
    doc["vessels"].append({"id": "F2", "d_m": d2,
                           "follow": {"scheme": "l-psi", "leader": "F1", "l_m": l_m, "psi_deg": 0.0}})
    return doc


def test_hull_separation():
    # F2's control point l ahead of F1's CG, its own CG d2 behind that: CG distance l - d2.
    f = assert_triggers(_pair(3.5), "separation.hulls", "F1~F2")
    assert "1.50 m" in f.message
    assert_passes(_pair(3.7), "separation.hulls")


def test_control_point_separation():
    assert_triggers(_pair(2.8, d2=4.5), "separation.control-points", "F1~F2")
    assert_passes(_pair(2.8, d2=4.5), "separation.hulls")
    assert_passes(_pair(3.7), "separation.control-points")


def test_the_separation_check_in_chunks_finds_what_the_whole_array_finds(monkeypatch):
    """The pair distances are taken a chunk of the horizon at a time (memory N x N x chunk): with a
    chunk of one sample and with the whole horizon at once, the same findings to the last digit."""
    from formation_config import checks
    from formation_config.checks import check_formation
    from formation_config.fileformat import parse_formation
    from tests.test_floods import big_fleet_text

    beside = '[[vessels]]\nid = "G1"\nfollow = { scheme = "l-psi", leader = "L1", l_m = 3.0, psi_deg = 190.0 }\n'
    f = parse_formation(big_fleet_text(12) + beside, "column.toml")
    whole = [(x.code, x.subject, x.message) for x in check_formation(f) if x.code.startswith("separation")]
    assert len(whole) == 2  # G1 0.52 m beside F1, hulls and control points: findings to compare
    monkeypatch.setattr(checks, "SEPARATION_CHUNK", 1)
    assert [(x.code, x.subject, x.message) for x in check_formation(f) if x.code.startswith("separation")] == whole
