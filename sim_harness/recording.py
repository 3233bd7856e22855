"""Reading a run back: an MCAP recording (or a run folder) as time series per follower.

From an MCAP file, each follower's series comes from its published states (the navigation it
measured) and its telemetry, matched by sequence number; its desired control point and error come
from its leaders' states nearest in time. From a run folder, the world's own `series.npz` (the true
states) is used, with the formation from the folder's recording.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader

from formation_config.fileformat import parse_formation
from formation_config.model import Formation
from sim_harness.engine import CHANNELS, MODES, RunResult, RunSettings, point_error
from vessel.control.modes import Mode
from vessel.errors import InputError
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import control_point, leader_kinematics
from vessel.model.relation import desired_point


def read_mcap(path: Path) -> tuple[Formation, dict[str, list[dict[str, Any]]], dict[str, list[dict[str, Any]]]]:
    """The formation and, per id, its states and telemetry (each a list of decoded messages)."""
    if not path.is_file():
        raise InputError(f"recording '{path}' does not exist")
    formation_text = None
    states: dict[str, list[dict[str, Any]]] = {}
    telemetry: dict[str, list[dict[str, Any]]] = {}
    try:
        with path.open("rb") as fh:
            for _schema, channel, message in make_reader(fh).iter_messages(log_time_order=True):
                if channel.message_encoding != "json":  # the Foxglove picture (protobuf)
                    continue
                data = json.loads(message.data)
                topic = channel.topic
                if topic.endswith("/formation"):
                    formation_text = data["toml"]
                elif topic.endswith("/state"):
                    data["_log"] = message.log_time
                    states.setdefault(data["id"], []).append(data)
                elif topic.endswith("/telemetry"):
                    telemetry.setdefault(data["id"], []).append(data)
    except Exception as exc:
        raise InputError(f"recording '{path}' cannot be read ({type(exc).__name__}: {exc})") from exc
    if formation_text is None:
        raise InputError(f"recording '{path}' holds no formation (was the supervisor running?)")
    return parse_formation(formation_text, f"{path}:formation"), states, telemetry


def _kin(s: dict[str, Any]) -> Any:
    return leader_kinematics(HullState(s["x"], s["y"], s["theta"], s["u"], s["v"], s["r"]),
                             BodyAcceleration(s["u_dot"], s["v_dot"], s["r_dot"]))


def _num(x: Any) -> float:
    return math.nan if x is None else float(x)


def series_from_recording(path: Path) -> RunResult:
    formation, states, telemetry = read_mcap(path)
    series: dict[str, dict[str, np.ndarray]] = {}
    for vessel in formation.vessels:
        own = {s["seq"]: s for s in states.get(vessel.id, [])}
        tels = [t for t in telemetry.get(vessel.id, []) if t["seq"] in own]
        if not tels:
            continue
        leader_states = {lid: states.get(lid, []) for lid in vessel.follow.leaders}
        leader_times = {lid: np.array([s["_log"] for s in v]) for lid, v in leader_states.items()}
        seq0 = tels[0]["seq"]
        period = 1.0 / formation.rate_hz  # one state and telemetry per tick: time from the sequence
        rows = []
        spec = vessel.follow_spec()
        for tel in tels:
            st = own[tel["seq"]]
            px, py = control_point(HullState(st["x"], st["y"], st["theta"], 0.0, 0.0, 0.0), vessel.settings.d_m)
            leads = []
            for lid in vessel.follow.leaders:
                times = leader_times[lid]
                if times.size == 0:
                    break
                i = int(np.clip(np.searchsorted(times, st["_log"]), 0, times.size - 1))
                leads.append(_kin(leader_states[lid][i]))
            target = desired_point(spec, tuple(leads)) if len(leads) == len(vessel.follow.leaders) else None
            pdx, pdy, err, lat = point_error(px, py, target)
            out = tel["outputs"], tel["desired"], tel["s"], tel["k"]
            y, yd, s, k = ([_num(v) for v in pair] for pair in out)
            mode = Mode(tel["mode"])
            rows.append(((tel["seq"] - seq0) * period, st["x"], st["y"], st["theta"], st["u"], st["v"], st["r"],
                         px, py, pdx, pdy, err, lat, tel["n_rps"], tel["alpha_rad"], tel["n_rps"], tel["alpha_rad"],
                         float(MODES.index(mode)), y[0], y[1], yd[0], yd[1], s[0], s[1], k[0], k[1],
                         float(bool(tel["flags"] & 1) and mode in (Mode.FORMATION, Mode.DEGRADED)),
                         float(bool(tel["flags"] & 2)), float(bool(tel["flags"] & 4)),
                         _num(tel.get("shape_error_m"))))
        arr = np.array(rows, dtype=float)
        series[vessel.id] = {c: arr[:, i] for i, c in enumerate(CHANNELS)}
    if not series:
        raise InputError(f"recording '{path}' holds no follower with both states and telemetry")
    return RunResult(formation, RunSettings(), series, {})


def series_from_folder(folder: Path) -> RunResult:
    mcap_path = folder / "run.mcap"
    npz = folder / "series.npz"
    if not npz.is_file():
        return series_from_recording(mcap_path)
    formation = read_mcap(mcap_path)[0]
    data = np.load(npz)
    series: dict[str, dict[str, np.ndarray]] = {}
    for key in data.files:
        vid, channel = key.split("/", 1)
        series.setdefault(vid, {})[channel] = data[key]
    return RunResult(formation, RunSettings(), series, {})


def load_run(path: Path) -> RunResult:
    if path.is_dir():
        return series_from_folder(path)
    if path.suffix == ".mcap":
        return series_from_recording(path)
    raise InputError(f"'{path}' is neither a run folder nor an .mcap recording")
