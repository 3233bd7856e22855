"""The failsafe action: hold station where failsafe began, go home and hold there, or drift.

The figures of issue 25's acceptance: both virtual leaders cut at 40 s under 4.2 N (paper-straight
and the 7-vessel wedge), every follower within 3 m of its failsafe point for 120 s with `hold`, at
`home` within 5 m and holding with `return`; and `drift`, thrust off, for comparison (the boat goes
with the wind). A vessel leader in failsafe is followed by none: its followers fail safe in their
turn, and the lockstep processes do all of it as the in-process engine does, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from formation_config.errors import FormationFileError
from formation_config.fileformat import formation_from_mapping, load_formation
from formation_config.shapes import generate
from sim_harness.engine import MODES, RunResult, RunSettings, run
from sim_harness.environment import EnvironmentSpec, Event
from sim_harness.scenarios import load_scenario, scenario_settings
from swarm.cli import main
from tests.zenoh_helpers import ROOT, assert_series_equal
from vessel.control.base import NEUTRAL, ControlContext, ControlInputs, FailsafeSettings
from vessel.control.failsafe import Failsafe
from vessel.control.modes import Mode
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import control_point
from vessel.model.relation import FollowSpec

STRAIGHT = ROOT / "formation_config" / "examples" / "paper-straight.toml"
WEDGE = ROOT / "formation_config" / "examples" / "wedge-7.toml"
FAILSAFE = MODES.index(Mode.FAILSAFE)
CUT_AT_S = 40.0
HELD_S = 120.0


def _inputs(own: HullState, thrust_allowed: bool = True) -> ControlInputs:
    return ControlInputs(0.0, 0.05, own, BodyAcceleration(0.0, 0.0, 0.0), (), (), thrust_allowed=thrust_allowed)


def _context(boat, **failsafe) -> ControlContext:
    return ControlContext(boat, FollowSpec("l-psi", (3.0, math.pi)), failsafe=FailsafeSettings(**failsafe))


def test_hold_keeps_the_entry_point_and_drifts_only_inside_the_dead_band(boat):
    ctl = Failsafe(_context(boat))
    here = HullState(10.0, 5.0, 0.0, 0.5, 0.0, 0.0)
    ctl.enter(_inputs(here))
    assert ctl.station == pytest.approx(control_point(here, 2.0))
    assert ctl.step(_inputs(here)).command == NEUTRAL  # on the station
    away = HullState(0.0, 5.0, 0.0, 0.0, 0.0, 0.0)  # 10 m South of it, bow North: towards it
    out = ctl.step(_inputs(away)).command
    assert out.n_rps > 0.0 and abs(out.alpha_rad) < 0.05


def test_without_usable_thrust_the_boat_drifts_and_takes_its_station_once_it_may(boat):
    ctl = Failsafe(_context(boat))
    lost = HullState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # navigation invalid: a state of zeros
    ctl.enter(_inputs(lost, thrust_allowed=False))
    assert ctl.station is None and ctl.step(_inputs(lost, thrust_allowed=False)).command == NEUTRAL
    back = HullState(30.0, -4.0, 1.0, 0.2, 0.0, 0.0)
    ctl.step(_inputs(back))
    assert ctl.station == pytest.approx(control_point(back, 2.0))  # where it is, not the zeros


def test_return_goes_home_and_drift_is_thrust_off(boat):
    home = Failsafe(_context(boat, action="return", home=(50.0, 0.0), return_speed_mps=0.3))
    here = HullState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    home.enter(_inputs(here))
    assert home.station == (50.0, 0.0) and home.keeper.settings.max_speed_mps == 0.3
    assert home.step(_inputs(here)).command.n_rps > 0.0
    drift = Failsafe(_context(boat, action="drift"))
    drift.enter(_inputs(HullState(-20.0, 0.0, 0.0, 0.0, 0.0, 0.0)))
    assert drift.step(_inputs(HullState(-20.0, 0.0, 0.0, 0.0, 0.0, 0.0))).command == NEUTRAL


def test_the_operators_return_sends_a_boat_home_whatever_its_action_until_start(boat):
    from vessel.control.modes import Command, ModeInputs, ModeState, next_state

    flying = ModeState(Mode.FORMATION, 0.0, running=True, reason="speed and heading in tune")
    inputs = ModeInputs(t=5.0, navigation_ok=True, leaders_fresh=(True,), converged=True, command=Command.RETURN)
    homing = next_state(flying, inputs)
    assert (homing.mode, homing.homing, homing.running, homing.reason) == (Mode.FAILSAFE, True, False,
                                                                           "return commanded")
    assert next_state(homing, replace(inputs, t=6.0, command=None)).mode is Mode.FAILSAFE  # it stays there
    started = next_state(homing, replace(inputs, t=7.0, command=Command.START, converged=False))
    assert started.mode is Mode.INIT and not started.homing  # until start
    ctl = Failsafe(_context(boat, action="drift", home=(50.0, 0.0), return_speed_mps=0.3))  # a drifting boat's file
    here = HullState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    ctl.enter(replace(_inputs(here), go_home=True))
    assert ctl.station == (50.0, 0.0) and ctl.step(replace(_inputs(here), go_home=True)).command.n_rps > 0.0
    assert ctl.homeward.settings.max_speed_mps == 0.3
    assert ctl.step(_inputs(here)).command == NEUTRAL  # the return over: its own action again (drift)


def test_settings_refuse_an_unknown_action_and_a_return_with_no_home():
    with pytest.raises(ValueError, match="not one of hold, return, drift"):
        FailsafeSettings("hover")
    with pytest.raises(ValueError, match="needs a home"):
        FailsafeSettings("return")


def _document(**top: object) -> dict[str, object]:
    return {"fleet": "f", "rate_hz": 20.0, **generate("wedge", 3, 3.0), **top}


def test_the_file_gives_the_action_per_formation_and_per_vessel():
    doc = _document(home={"x_m": -5.0, "y_m": 2.0}, defaults={"failsafe": "return"})
    doc["vessels"][2]["failsafe"] = "drift"  # type: ignore[index]
    f = formation_from_mapping(doc, "f.toml")
    assert [(v.settings.failsafe, v.settings.home) for v in f.vessels] == [
        ("return", (-5.0, 2.0)), ("return", (-5.0, 2.0)), ("drift", (-5.0, 2.0))]
    assert {v.settings.failsafe for v in formation_from_mapping(_document(), "f.toml").vessels} == {"hold"}


@pytest.mark.parametrize(("top", "words"), [
    ({"defaults": {"failsafe": "hodl"}}, "'hodl' is not a failsafe action; did you mean 'hold'"),
    ({"defaults": {"failsafe": "return"}}, "\"return\" needs the file's home point"),
    ({"home": {"x_m": 1.0}}, "home.y_m"),
    ({"home": [1.0, 2.0]}, "key 'home' in formation file 'f.toml' must be a table with x_m and y_m"),
])
def test_a_bad_failsafe_in_the_file_is_one_sentence(top, words):
    with pytest.raises(FormationFileError) as info:
        formation_from_mapping(_document(**top), "f.toml")
    assert words in str(info.value)


def _cut_both_leaders(formation, action: str, home: tuple[float, float] | None = None) -> RunResult:
    """Both virtual leaders cut at 40 s under 4.2 N from the West, then 120 s more."""
    formation = replace(formation, vessels=tuple(replace(v, settings=replace(v.settings, failsafe=action, home=home))
                                                 for v in formation.vessels))
    events = tuple(Event(CUT_AT_S, cut=leader.id) for leader in formation.leaders)
    return run(formation, RunSettings(duration_s=CUT_AT_S + HELD_S, environment=EnvironmentSpec(4.2),
                                      events=events))


def _from_failsafe_point(result: RunResult, vid: str) -> np.ndarray:
    """The control point's distance from where it was on entering failsafe after the cut, from then on."""
    s = result.series[vid]
    after = s["t"] > CUT_AT_S
    assert (s["mode"][after] == FAILSAFE).all(), sorted({MODES[int(m)].value for m in s["mode"][after]})
    k = int(np.argmax(after))
    return np.hypot(s["px"][k:] - s["px"][k], s["py"][k:] - s["py"][k])


@pytest.mark.parametrize("path", [STRAIGHT, WEDGE], ids=["paper-straight", "wedge-7"])
def test_hold_keeps_every_follower_within_3_m_of_its_failsafe_point_for_120_s(path):
    result = _cut_both_leaders(load_formation(path), "hold")
    for vid in result.series:
        distance = _from_failsafe_point(result, vid)
        assert distance.max() <= 3.0, (vid, float(distance.max()))
        assert result.series[vid]["n_cmd"][result.series[vid]["t"] > CUT_AT_S].max() > 0.0  # it did work


def test_return_goes_home_and_holds_there_and_drift_goes_with_the_wind():
    home = (0.0, 10.0)  # 25 m from where F1 is at the cut, upwind
    s = _cut_both_leaders(load_formation(STRAIGHT), "return", home).series["F1"]
    to_home = np.hypot(s["px"] - home[0], s["py"] - home[1])
    last = s["t"] >= s["t"][-1] - 30.0
    assert to_home[int(np.argmax(s["t"] > CUT_AT_S))] > 20.0 and to_home[last].max() <= 5.0, to_home[last].max()
    drifted = _from_failsafe_point(_cut_both_leaders(load_formation(STRAIGHT), "drift"), "F1")
    assert drifted[-1] > 10.0  # thrust off: 4.2 N carries it off, about 10 m a minute


def test_lockstep_processes_hold_as_the_in_process_engine_does(tmp_path, capsys):
    """A column: F1's process killed at 8 s; F2, its follower, fails safe and holds; F3 sees F2 in
    failsafe and holds too; after the repair both fly again. The processes equal the engine to the bit."""
    column = tmp_path / "column.toml"
    assert main(["formation", "new", str(column), "--fleet", "col", "--shape", "column", "--count", "3"]) == 0
    # A chain F1 <- F2 <- F3 (the generator has F2 follow the leader and F3 follow F1).
    assert main(["formation", "set", str(column), 'F2.follow={scheme="l-psi", leader="F1", l_m=1.0, psi_deg=180.0}',
                 'F3.follow={scheme="l-psi", leader="F2", l_m=1.0, psi_deg=180.0}']) == 0
    scenario = tmp_path / "kill.toml"
    scenario.write_text(f'formation = "{column}"\nduration_s = 16.0\n[environment]\ndisturbance_n = 3.0\n'
                        '[[events]]\nat_s = 8.0\nkill = "F1"\n')
    out = tmp_path / "run"
    assert main(["sim", "run", str(scenario), "--engine", "processes", "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    loaded = load_scenario(str(scenario))
    reference = run(loaded.formation, scenario_settings(loaded))
    assert_series_equal(out / "series.npz", reference)
    for vid in ("F2", "F3"):
        s = reference.series[vid]
        held = (s["t"] > 8.0) & (s["mode"] == FAILSAFE)
        assert held.any(), (vid, sorted({MODES[int(m)].value for m in s["mode"][s["t"] > 8.0]}))
        assert s["mode"][-1] != FAILSAFE  # repaired: flying again
