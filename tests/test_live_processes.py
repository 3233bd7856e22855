"""Live formations on processes (lockstep): a new version applied through the supervisor, a version
refused, and the same run in the in-process engine, equal bit for bit. The kill-and-repair case is
tests/test_processes.py (timed events)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from formation_config.model import LPsi
from sim_harness.engine import MODES, run
from sim_harness.scenarios import load_scenario, scenario_settings
from swarm.cli import main
from tests.zenoh_helpers import assert_series_equal
from vessel.control.modes import Mode

pytestmark = pytest.mark.slow


def _files(tmp_path):
    assert main(["formation", "new", str(tmp_path / "w.toml"), "--fleet", "w7", "--shape", "wedge",
                 "--count", "7"]) == 0
    text = (tmp_path / "w.toml").read_text()
    wider = text.replace('"F4", l_m = 3.1623, psi_deg = -108.4349', '"F4", l_m = 3.1623, psi_deg = -135.0')
    wider = wider.replace('"F5", l_m = 3.1623, psi_deg = 108.4349', '"F5", l_m = 3.1623, psi_deg = 135.0')
    assert wider != text
    (tmp_path / "wider.toml").write_text(wider)
    singular = text.replace('leaders = ["L1", "L2"], l_m = [3.3541', 'leaders = ["L1", "L1"], l_m = [3.3541')
    (tmp_path / "singular.toml").write_text(singular)
    (tmp_path / "run.toml").write_text(
        'formation = "w.toml"\nduration_s = 12.0\nseed = 3\n[environment]\ndisturbance_n = 2.0\n'
        '[[events]]\nat_s = 3.0\napply = "singular.toml"\n'
        '[[events]]\nat_s = 4.0\napply = "wider.toml"\n')
    return tmp_path / "run.toml"


def test_an_applied_version_switches_every_node_at_its_time_and_a_bad_one_is_refused(tmp_path, capsys):
    """At 3 s a version with a singular l-l pair is refused (nothing changes); at 4 s a version that
    moves F6 and F7 further astern is accepted by the supervisor, announced for 6 s, and both nodes
    switch then, into their transitions. Lockstep processes equal the in-process engine to the bit."""
    scenario = _files(tmp_path)
    loaded = load_scenario(str(scenario))
    assert [e.apply is not None for e in loaded.events] == [True, True]
    reference = run(loaded.formation, scenario_settings(loaded))
    assert [e.level for e in reference.log] == ["error", "info", "info"], reference.log
    assert "refused" in reference.log[0].text and "F1" in reference.log[0].text
    assert reference.log[2].t == pytest.approx(6.0)
    f6 = reference.formation.vessel("F6").follow
    assert isinstance(f6, LPsi) and f6.psi_rad == pytest.approx(np.radians(-135.0))
    out = tmp_path / "out"
    assert main(["sim", "run", str(scenario), "--engine", "processes", "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    assert_series_equal(out / "series.npz", reference)
    for vid in ("F6", "F7"):
        s = reference.series[vid]
        k = int(np.argmin(np.abs(s["t"] - 6.0)))
        # The slot moved at the switch time exactly, and the boat flies its transition towards it
        # (a straight path over at least 60 s that starts slowly, docs/model.md; tests/test_transition.py
        # follows one to the end): its error already falls.
        assert np.hypot(s["pdx"][k] - s["pdx"][k - 1], s["pdy"][k] - s["pdy"][k - 1]) > 0.5, vid
        assert MODES[int(s["mode"][k - 1])] is Mode.FORMATION and MODES[int(s["mode"][k + 1])] is Mode.TRANSITION, vid
        assert float(s["error"][-1]) < float(np.max(s["error"][k:k + 20])), vid
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["followers"]) >= {"F6", "F7"}
