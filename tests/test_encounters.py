"""Other craft and the rules of the road (issue 29): which encounter a contact is, the fleet's
foresight of its own track against an independent answer, its smooth steps, the formation giving
way as one (to starboard when it gives way, holding course and speed when it stands on) and the
same encounter without the rule; scripted contacts in scenario files and on the wire; and one
encounter in lockstep processes equal to the in-process engine, bit for bit."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from formation_config.fileformat import load_formation
from formation_config.references import formation_references
from sim_harness.encounters import Case, evaluate_encounter, passes, plan
from sim_harness.engine import RunSettings, run
from sim_harness.scenarios import load_scenario, scenario_settings
from swarm.core.contact_tracks import Manoeuvre, ScriptedContact
from swarm.core.contacts import Contact
from swarm.core.fleet_pilot import Shift, shifted_references
from swarm.core.fleet_watch import ContactBook
from swarm.core.rules_of_road import DOUBT_MPS, FleetMotion, Situation, margin, situation
from swarm.core.smooth_steps import RAMP_S, Course
from swarm.wire import codec
from tests.zenoh_helpers import ROOT, assert_series_equal
from vessel.errors import UserFileError

EXAMPLES = ROOT / "formation_config" / "examples"
STRAIGHT = EXAMPLES / "paper-straight.toml"


def craft(x: float, y: float, course_deg: float, speed: float, length: float | None = 4.0) -> Contact:
    return Contact("k", 0.0, x, y, math.radians(course_deg) % (2 * math.pi), speed, math.nan, math.nan, "scripted",
                   length, 1.5)


def test_each_encounter_is_named_as_the_rules_name_it():
    north = (0.5, 0.0)  # the fleet at the origin heading North at 0.5 m/s
    cases = [(craft(50, 0, 180, 1.0), Situation.HEAD_ON),  # rule 14: reciprocal, dead ahead
             (craft(30, 30, 270, 1.0), Situation.CROSSING_GIVE_WAY),  # rule 15: she is on our starboard side
             (craft(30, -30, 90, 1.0), Situation.CROSSING_STAND_ON),  # ... on our port side
             (craft(-40, 2, 0, 1.5), Situation.OVERTAKEN),  # rule 13: she comes up from abaft our beam
             (craft(40, 1, 0, 0.3), Situation.OVERTAKING),  # we come up on her from abaft hers
             (craft(40, 0, 0, 0.0), Situation.OVERTAKING)]  # a craft not making way: we keep clear
    for contact, expected in cases:
        assert situation((0.0, 0.0), north, contact) is expected, (contact, expected)
    assert Situation.HEAD_ON.gives_way and not Situation.CROSSING_STAND_ON.gives_way


def test_the_foresight_of_a_straight_run_is_the_closed_form_closest_approach():
    """One hull going on at its velocity against a craft at constant velocity: the margin is the
    least of |r(t)| - (room + doubt t), which a brute force on a 1 ms grid gives (the rule's own grid
    is 1 s: within 1 cm here)."""
    fleet = FleetMotion(((0.0, 0.0),), (0.0,), (0.0, 0.0), (0.5, 0.0))
    contact = craft(60.0, 8.0, 180.0, 1.0)
    got, when = margin(fleet, None, 0.0, contact, 3.0, beyond=False)
    t = np.arange(0.0, 120.0 + 1e-9, 0.001)
    gap = np.hypot(60.0 - 1.0 * t - 0.5 * t, 8.0) - (3.0 + DOUBT_MPS * t)
    assert got == pytest.approx(float(gap.min()), abs=0.01) and when == pytest.approx(float(t[gap.argmin()]), abs=3.0)


def test_a_step_is_smooth_reaches_its_target_and_its_jets_are_its_derivatives():
    course = Course(0.0).then(math.radians(40.0), 5.0, 0.02)
    cruise = course.steps[0][2]
    assert cruise == pytest.approx(math.radians(40.0) / 0.02)
    end = 5.0 + cruise + RAMP_S
    assert course.jet(end + 1.0)[0] == pytest.approx(math.radians(40.0)) and course.jet(0.0) == (0.0,) * 5
    assert max(course.jet(t)[1] for t in np.arange(0.0, end, 0.5)) == pytest.approx(0.02, rel=1e-6)  # its rate
    h = 1e-4
    for t in (6.0, 15.0, 40.0, end - 3.0):
        v0, v1, v2 = (course.jet(t + k * h)[0] for k in (-1, 0, 1))
        rate, half_accel = course.jet(t)[1], course.jet(t)[2]
        assert (v2 - v0) / (2 * h) == pytest.approx(rate, abs=1e-7)
        assert (v2 - 2 * v1 + v0) / h ** 2 == pytest.approx(2 * half_accel, abs=1e-5)
    times = np.arange(0.0, end + 5.0, 0.25)
    assert np.allclose(course.along(times), [course.jet(float(t))[0] for t in times], atol=1e-12)


def test_a_shift_turns_the_leaders_about_the_pivot_as_one():
    f = load_formation(EXAMPLES / "wedge-7.toml")
    refs = {x.id: formation_references(f, 40.0)[0][x.id] for x in f.leaders}
    turn = math.radians(30.0)
    moved = shifted_references(refs, Shift((turn, 0.0, 0.0, 0.0, 0.0), x=1.0, y=2.0, pivot=(-4.0, 0.0)))
    gap = [math.hypot(moved["L1"].cg_x[0] - moved["L2"].cg_x[0], moved["L1"].cg_y[0] - moved["L2"].cg_y[0]),
           math.hypot(refs["L1"].cg_x[0] - refs["L2"].cg_x[0], refs["L1"].cg_y[0] - refs["L2"].cg_y[0])]
    assert gap[0] == pytest.approx(gap[1], abs=1e-12)  # rigid
    assert moved["L1"].heading[0] == pytest.approx(refs["L1"].heading[0] + turn)
    # the pivot 4 m behind the leaders' mean: it moves by the displacement alone
    px = sum(r.cg_x[0] for r in refs.values()) / 2 - 4.0
    py = sum(r.cg_y[0] for r in refs.values()) / 2
    c, s = math.cos(turn), math.sin(turn)
    for x in ("L1", "L2"):
        rx, ry = refs[x].cg_x[0] - px, refs[x].cg_y[0] - py
        assert moved[x].cg_x[0] == pytest.approx(px + 1.0 + c * rx - s * ry, abs=1e-9)
        assert moved[x].cg_y[0] == pytest.approx(py + 2.0 + s * rx + c * ry, abs=1e-9)


@pytest.fixture()
def short(monkeypatch):
    """The suite's encounters, met sooner and run shorter (the one follower of paper-straight is
    formed within seconds): a contact closing at 2 m/s meets F1 at 80 s, and the run ends 110 s after."""
    import sim_harness.encounters as suite

    monkeypatch.setattr(suite, "FIRST_SEEN_S", -90.0)
    monkeypatch.setattr(suite, "AFTER_S", 110.0)


def _encounter(bearing: float, closing: float, rule: bool) -> dict:
    f = load_formation(STRAIGHT)
    job = plan(f, RunSettings(), [Case(bearing, closing, "centre", rule)])[0]
    assert job.settings.duration_s == job.meets_s + 110.0
    return evaluate_encounter(job)


def test_head_on_the_fleet_turns_to_starboard_and_clears_and_without_the_rule_it_collides(short):
    sep = load_formation(STRAIGHT).checks.min_separation_m
    ruled, bare = _encounter(0.0, 2.0, True), _encounter(0.0, 2.0, False)
    assert ruled["situation"] == "head-on" and ruled["role"] == "give-way" and ruled["turned_starboard"] is True
    assert ruled["cpa_m"] >= sep + 1.0 and ruled["reformed"] is True and passes(ruled, sep), ruled
    assert bare["collision"] is True and bare["cpa_m"] < sep, bare  # what the rule prevents


def test_crossing_from_port_the_fleet_stands_on_until_the_last_moment_and_still_clears(short):
    sep = load_formation(STRAIGHT).checks.min_separation_m
    row = _encounter(270.0, 2.0, True)
    assert row["role"] == "stand-on" and row["stood_on"] is True, row
    assert row["cpa_m"] >= sep + 1.0 and passes(row, sep), row


def test_a_scenario_file_scripts_contacts_and_refuses_bad_ones_in_one_sentence(tmp_path):
    good = tmp_path / "enc.toml"
    good.write_text(f'formation = "{STRAIGHT}"\nduration_s = 30.0\n[[contacts]]\nid = "kayak"\nx_m = 80.0\n'
                    'y_m = 0.0\ncourse_deg = 180.0\nspeed_mps = 1.5\n'
                    'manoeuvres = [{ at_s = 10.0, course_deg = 270.0 }]\n')
    sc = load_scenario(str(good))
    (track,) = sc.contacts
    assert track == ScriptedContact("kayak", 80.0, 0.0, 180.0, 1.5, (Manoeuvre(10.0, 270.0, None),))
    here = track.at(20.0)  # 10 s South at 1.5 m/s, then 10 s West
    assert (here.x, here.y) == pytest.approx((65.0, -15.0)) and scenario_settings(sc).contacts == (track,)
    for text, words in (('id = "F1"', "node of the formation"), ('id = "a b"', "part of its key"),
                        ('spede_mps = 1.0', "did you mean 'speed_mps'")):
        bad = tmp_path / "bad.toml"
        bad.write_text(good.read_text().replace('id = "kayak"', text))
        with pytest.raises(UserFileError, match=words):
            load_scenario(str(bad))


def test_the_contact_book_keeps_the_newest_report_ages_out_and_clears():
    book = ContactBook()
    report = codec.ContactReport("ais-211000001", 100.0, 10.0, 0.0, 0.0, 2.0, source="ais-B")
    book.offer(report)
    book.offer(replace(report, t=90.0, x=0.0))  # an older one come late changes nothing
    (c,) = book.fresh(105.0)
    assert (c.x, c.t) == pytest.approx((20.0, 105.0))  # carried on at its course and speed
    assert book.fresh(100.0 + 3 * 30.0 + 1.0) == []  # class B under way: three 30 s intervals
    book.offer(codec.ContactReport("buoy", 0.0, 5.0, 5.0, 0.0, 0.0))  # the operator's: kept until cleared
    assert [c.id for c in book.fresh(1e6)] == ["buoy"]
    book.offer(codec.ContactReport("buoy", 1.0, 0.0, 0.0, 0.0, 0.0, cleared=True))
    assert book.fresh(1e6) == []


def test_no_contact_leaves_the_run_as_it_was_to_the_bit():
    f = load_formation(STRAIGHT)
    plain = run(f, RunSettings(duration_s=20.0))
    far = ScriptedContact("far", 5000.0, 5000.0, 90.0, 1.0)  # never near: the rule never acts
    with_far = run(f, RunSettings(duration_s=20.0, contacts=(far,)))
    assert with_far.encounters == []
    for channel in ("x", "y", "theta", "error", "n_cmd"):
        assert np.array_equal(plain.series["F1"][channel], with_far.series["F1"][channel]), channel


def test_an_encounter_in_lockstep_processes_equals_the_in_process_engine(lockstep_fleet, tmp_path):
    scenario = tmp_path / "enc.toml"
    scenario.write_text(f'formation = "{STRAIGHT}"\nduration_s = 50.0\n[[contacts]]\nid = "kayak"\nx_m = 80.0\n'
                        'y_m = 0.0\ncourse_deg = 180.0\nspeed_mps = 1.5\n')
    sc = load_scenario(str(scenario))
    reference = run(sc.formation, scenario_settings(sc))
    assert reference.encounters and reference.encounters[0]["situation"] == "head-on"  # the fleet gave way
    fleet = lockstep_fleet(scenario)
    assert_series_equal(fleet.folder / "series.npz", reference)


def test_a_leader_hears_the_operators_contact_and_forgets_it_when_cleared(zenoh_hub):
    """`swarm contact add` over loopback Zenoh reaches a running virtual leader's book, the page's
    picture draws it, and `swarm contact clear` makes the leader forget it."""
    import subprocess
    import sys

    from swarm.observe.bridge import Bridge
    from swarm.roles.leader import LeaderNode
    from swarm.testing import wait_until
    from swarm.wire import keys

    f = load_formation(STRAIGHT)
    leader = LeaderNode(zenoh_hub.open(), f, "L1", epoch_wall=None, held=True)
    leader.start()
    bridge = Bridge(f.fleet, False, formation=f)
    heard = zenoh_hub.open().declare_subscriber(
        keys.all_contacts(f.fleet), lambda s: bridge.accept(str(s.key_expr), codec.decode(s.payload.to_bytes())))
    base = [sys.executable, "-m", "swarm", "contact"]
    where = ["--fleet", f.fleet, *zenoh_hub.arguments()]
    added = subprocess.run([*base, "add", "launch", "--at", "40,-5", "--course-deg", "90", "--speed-mps", "0.5",
                            "--length-m", "6", *where], capture_output=True, text=True, timeout=60, check=False)
    assert added.returncode == 0, added.stderr
    assert wait_until(lambda: [c.id for c in leader.watch.book.fresh(1e12)] == ["launch"], 10.0), "heard nothing"
    assert wait_until(lambda: "launch" in bridge.contacts, 10.0), "the picture has no contact"
    (c,) = leader.watch.book.fresh(0.0)  # carried back to t = 0 along its course: East at 0.5 m/s
    assert (c.x, c.length_m, c.source) == (pytest.approx(40.0), 6.0, "operator") and c.y < -5.0
    assert bridge.picture is not None and bridge.picture.snapshot([], 0.0, None, bridge.contacts)["contacts"][0]["id"] \
        == "launch"
    cleared = subprocess.run([*base, "clear", "launch", *where], capture_output=True, text=True, timeout=60,
                             check=False)
    assert cleared.returncode == 0, cleared.stderr
    assert wait_until(lambda: leader.watch.book.fresh(1e12) == [], 10.0), "the leader kept a cleared contact"
    bad = subprocess.run([*base, "add", "k:1", "--at", "1,2", *where], capture_output=True, text=True, timeout=60,
                         check=False)
    assert bad.returncode == 2 and "cannot be part of a key" in bad.stderr and "Traceback" not in bad.stderr
    heard.undeclare()
    leader._declared.close()


def test_a_craft_that_turns_onto_a_boat_too_late_for_the_fleet_is_given_way_by_that_boat():
    """A skiff on the fleet's course 10 m to starboard turns across it 4 m ahead of F1: too late for
    the formation to turn (it turns at a few degrees a second), so F1 itself leaves formation to
    give way (its own look-out, `swarm.core.fleet_watch.contact_keeps`) and comes back after."""
    f = load_formation(STRAIGHT)
    skiff = ScriptedContact("skiff", 6.0, 10.0, 0.0, 0.5, (Manoeuvre(40.0, 270.0, 1.5),))
    ruled, bare = (run(f, RunSettings(duration_s=90.0, contacts=(skiff,), colregs=rule)) for rule in (True, False))

    def closest(r):
        s, c = r.series["F1"], r.contacts["skiff"]
        return float(np.min(np.hypot(s["x"] - c["x"], s["y"] - c["y"])))

    sep = f.checks.min_separation_m
    assert closest(ruled) >= sep + 1.0 and closest(bare) < closest(ruled) - 1.0, (closest(ruled), closest(bare))
    s = ruled.series["F1"]
    left = s["mode"][(s["t"] > 40.0) & (s["t"] < 55.0)]
    assert any(m != 2.0 for m in left) and s["mode"][-1] == 2.0 and s["error"][-1] < 0.10  # left, and came back


def test_only_a_craft_inside_the_room_soon_is_kept_clear_of_by_one_boat():
    from swarm.core.fleet_watch import contact_keeps
    from vessel.model.dynamics import HullState

    own = HullState(0.0, 0.0, 0.0, 0.5, 0.0, 0.0)  # North at 0.5 m/s
    near = craft(10.0, 1.0, 180.0, 1.0)  # 1 m to starboard of the track, closing 1.5 m/s: 7 s away
    far = craft(30.0, 1.0, 180.0, 1.0)  # the same, 20 s away: the fleet's to deal with
    wide = craft(10.0, 8.0, 180.0, 1.0)  # passing 8 m off
    keeps = contact_keeps((near, far, wide), own, 1.6)
    assert [k.name for k in keeps] == ["k"] and keeps[0].at.x == 10.0 and keeps[0].extra_m == 2.0
    assert keeps[0].conflict and keeps[0].by == "look-out" and contact_keeps((near,), own, None) == ()
