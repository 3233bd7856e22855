"""The robustness sweep (`swarm sim sweep`) and the per-follower metrics it judges runs by."""

from __future__ import annotations

import json
import math
import random
import socket
from dataclasses import replace

import numpy as np
import pytest

from formation_config.model import LPsi
from formation_config.steady import steady_at
from sim_harness.engine import CHANNELS, MODES, RunResult, RunSettings
from sim_harness.metrics import follower_metrics, longest_run, right_of_line, run_metrics
from sim_harness.scenarios import built_in
from swarm.cli import main
from vessel.control.modes import Mode
from vessel.model.geometry import PointKinematics
from vessel.model.relation import FollowSpec, desired_point

# ---------------------------------------------------------------- metrics on hand-built series

DT = 0.25
ENTRY = 5.0


def on_slot_series(duration: float = 60.0) -> tuple[RunResult, dict[str, np.ndarray]]:
    """paper-straight's F1 exactly on its steady slot (from `steady_at`, one instant at a time),
    course keeping until ENTRY, formation control after, propeller at 10 rev/s."""
    formation = built_in("paper-straight").formation
    t = np.arange(0.0, duration, DT)
    s = {c: np.zeros_like(t) for c in CHANNELS}
    s["t"] = t
    for k, tk in enumerate(t):
        place = steady_at(formation, float(tk))["F1"]
        s["px"][k], s["py"][k] = place.point
        s["x"][k], s["y"][k] = place.cg
    s["mode"] = np.where(t < ENTRY, MODES.index(Mode.INIT), MODES.index(Mode.FORMATION)).astype(float)
    s["n_cmd"] = np.full_like(t, 10.0)
    return RunResult(formation, RunSettings(), {"F1": s}, {}), s


def between(t: np.ndarray, a: float, b: float) -> np.ndarray:
    return (t >= a - 1e-9) & (t < b - 1e-9)


def test_on_the_steady_slot_the_shape_error_is_zero():
    result, _ = on_slot_series()
    m = run_metrics(result)["F1"]
    assert m["shape_error_rms_m"] < 1e-9 and m["shape_error_max_m"] < 1e-9
    assert m["wrong_side_s"] == 0.0 and m["zero_thrust_formation_s"] == 0.0
    assert m["min_separation_m"] is None  # a lone follower


def test_known_wrong_side_and_zero_thrust_intervals():
    result, s = on_slot_series()
    t = s["t"]
    # The leaders of paper-straight sit abreast (L1 West, L2 East) heading North, so the line from L1
    # to L2 points East and "right" is South of it: mirror the point North across that line.
    leader_x = 3.5 + 0.5 * t
    for a, b in ((2.0, 4.0), (40.0, 42.5)):  # the first before the entry: not counted
        mirror = between(t, a, b)
        s["px"][mirror] = 2.0 * leader_x[mirror] - s["px"][mirror]
    for a, b in ((0.5, 4.75), (20.0, 23.5), (30.0, 31.0)):  # the first in course keeping: not counted
        s["n_cmd"][between(t, a, b)] = 0.3
    m = follower_metrics(result, "F1")
    assert m["wrong_side_s"] == pytest.approx(2.5)
    assert m["zero_thrust_formation_s"] == pytest.approx(3.5)
    assert m["shape_error_max_m"] > 1.0  # the mirrored stretch lies in the window (from 35 s)


def test_wrong_side_is_none_for_l_psi():
    formation = built_in("paper-straight").formation
    vessel = formation.vessels[0]
    lpsi = replace(formation, vessels=(replace(vessel, follow=LPsi("L1", 1.6, math.pi)),))
    result, _ = on_slot_series(20.0)
    assert follower_metrics(replace(result, formation=lpsi), "F1")["wrong_side_s"] is None


def test_right_of_line_agrees_with_desired_point():
    # by hand: the line from (0, 0) to (0, 1) points East; (-1, 0.5) is South of it, to its right
    one = np.array([0.0, 0.0, 0.0, 1.0, -1.0, 0.5])
    assert right_of_line(*(np.array([v]) for v in one))[0] == pytest.approx(1.0)
    rng = random.Random(4)
    for _ in range(200):
        q1 = PointKinematics(rng.uniform(-5, 5), rng.uniform(-5, 5), 0.0, 0.0, 0.0, 0.0)
        q2 = PointKinematics(rng.uniform(-5, 5), rng.uniform(-5, 5), 0.0, 0.0, 0.0, 0.0)
        base = math.hypot(q2.x - q1.x, q2.y - q1.y)
        if base < 0.5:
            continue
        l13, l23 = base * rng.uniform(0.6, 1.5), base * rng.uniform(0.6, 1.5)
        for side, sign in (("right", 1.0), ("left", -1.0)):
            target = desired_point(FollowSpec("l-l", (l13, l23), side), (q1, q2))
            if target is None:
                continue
            (px, py), _ = target
            d = right_of_line(*(np.array([v]) for v in (q1.x, q1.y, q2.x, q2.y, px, py)))[0]
            assert sign * d > 0.0 or abs(d) < 1e-9


def test_longest_run():
    mask = np.array([1, 1, 0, 1, 1, 1, 0, 1], dtype=bool)
    assert longest_run(mask, np.full(8, 0.5)) == pytest.approx(1.5)
    assert longest_run(np.zeros(3, dtype=bool), np.ones(3)) == 0.0


# ---------------------------------------------------------------- the sweep

SMALL = ["paper-straight", "--directions", "2", "--forces", "0,3", "--seeds", "1", "--duration", "40"]


def sweep(tmp_path, name, *extra):
    out = tmp_path / name
    assert main(["sim", "sweep", *SMALL, "--out", str(out), *extra]) == 0
    return json.loads((out / "sweep.json").read_text()), out


def test_grid_and_settings_are_those_of_sim_run():
    import argparse

    from sim_harness.handlers import settings_from_args
    from sim_harness.sweep import SweepSpec, grid, plan

    points = grid(4, (0.0, 6.0), 2)
    assert [(p.force_n, p.direction_deg, p.seed) for p in points[:4]] == [
        (0.0, None, 1), (0.0, None, 2), (6.0, 0.0, 1), (6.0, 0.0, 2)]
    assert sorted({p.direction_deg for p in points if p.force_n}) == [0.0, 90.0, 180.0, 270.0]
    jobs = plan(built_in("paper-straight"), SweepSpec(4, (0.0, 6.0), 2, "worst", 40.0))
    for job in (jobs[1], jobs[7]):
        p = job.point
        args = argparse.Namespace(scenario="paper-straight", seed=p.seed, duration=40.0, disturbance_n=p.force_n,
                                  disturbance_from_deg=p.direction_deg, plant="worst", no_noise=False)
        assert job.settings == settings_from_args(args)[1]


@pytest.mark.slow
def test_sweep_on_the_local_pool_writes_json_and_figure(tmp_path, capsys):
    doc, out = sweep(tmp_path, "a", "--workers", "2")
    printed = capsys.readouterr()
    assert (out / "sweep-polar.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert doc["settings"]["runs"] == 3 and doc["settings"]["directions_deg"] == [0.0, 180.0]
    assert [(r["force_n"], r["direction_deg"], r["seed"]) for r in doc["runs"]] == [
        (0.0, None, 1), (3.0, 0.0, 1), (3.0, 180.0, 1)]
    f1 = doc["runs"][1]["followers"]["F1"]
    assert set(f1) >= {"rms_error_m", "max_error_m", "converged_s", "saturated_fraction", "min_separation_m",
                       "wrong_side_s", "zero_thrust_formation_s", "shape_error_rms_m", "shape_error_max_m",
                       "rejoin_longest_s"}
    assert f1["wrong_side_s"] == 0.0 and f1["rms_error_m"] < 0.1
    assert doc["summary"]["runs"] == 3 and set(doc["summary"]["per_force"]) == {"0", "3"}
    assert all(r["pass"] == (not r["failures"]) for r in doc["runs"])
    assert "pass rate" in printed.out and "sweep: 3/3 runs" in printed.err
    again, _ = sweep(tmp_path, "b", "--workers", "1", "--json")  # the same seed gives the same table
    assert again["runs"] == doc["runs"]
    printed = capsys.readouterr()
    assert json.loads(printed.out)["passed"] == doc["summary"]["passed"] and printed.err == ""


@pytest.mark.slow
def test_sweep_on_a_local_dask_cluster_gives_the_same_table(tmp_path, capsys):
    from distributed import LocalCluster

    from sim_harness.sweep import SweepSpec, execute, plan

    spec = SweepSpec(2, (0.0, 3.0), 1, "worst", 40.0)
    jobs = plan(built_in("paper-straight"), spec)
    local = execute(jobs, workers=2)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp", host="127.0.0.1",
                      dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        doc, _ = sweep(tmp_path, "dask", "--dask", cluster.scheduler_address, "--json")
    assert doc["execution"]["executor"] == "dask"
    assert doc["runs"] == local


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize(("flags", "words"), [
    (["no-such-formation"], "no-such-formation"),
    (["paper-straight", "--directions", "0"], "--directions must be at least 1"),
    (["paper-straight", "--forces", "0,-3"], "not negative"),
    (["paper-straight", "--forces", "abc"], "comma-separated forces"),
    (["paper-straight", "--seeds", "0"], "--seeds must be at least 1"),
    (["paper-straight", "--workers", "0"], "--workers must be at least 1"),
    (["paper-straight", "--duration", "-1"], "--duration"),
    (["paper-straight", "--dask", "tcp://127.0.0.1:PORT"], "cannot reach the Dask scheduler"),
    (["paper-straight", "--dask", "no-port"], "cannot reach the Dask scheduler"),
])
def test_bad_input_gets_one_sentence(tmp_path, capsys, monkeypatch, flags, words):
    import sim_harness.sweep

    monkeypatch.setattr(sim_harness.sweep, "DASK_CONNECT_TIMEOUT_S", 1.0)
    flags = [f.replace("PORT", str(free_port())) for f in flags]
    assert main(["sim", "sweep", *flags, "--out", str(tmp_path / "x"), "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("swarm: error: ") and words in err and "\n" not in err and "Traceback" not in err
