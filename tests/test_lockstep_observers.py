"""What the observers of a lockstep run take: the recorder keeps the states of the picture's ticks and
one truth message a tick, the reader splits the truth per vessel as older recordings had it, and the
supervisor takes the truth for the vessels' states and samples it and telemetry (no processes, no
zenoh: the mechanisms alone)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

from sim_harness.recording import read_recording
from sim_harness.scenarios import load_scenario
from swarm import codec, keys, schemas
from swarm.bridge import Bridge
from swarm.recorder import Recorder
from swarm.supervisor import Supervisor, sampling
from tests.foxglove_helpers import foxglove_readable, matches
from tests.zenoh_helpers import ROOT
from vessel.model.dynamics import BodyAcceleration, HullState

FORMATION = load_scenario("paper-straight").formation
FLEET = FORMATION.fleet
HULL, ACCEL = HullState(1.0, 2.0, 0.1, 0.5, 0.0, 0.01), BodyAcceleration(0.0, 0.0, 0.0)
REF = tuple(float(i) for i in range(15))


def _truth(k: int) -> codec.WorldTruth:
    record = codec.Act("F1", k, 10.0, 0.1, "init", codec.FLAG_RECORD, (1.0, math.nan), (1.0, 2.0), (0.0, 0.0),
                       (math.nan, 1.0), math.nan, REF)
    return codec.WorldTruth(k, k * 0.05, (codec.Nav("F1", k, k * 0.05, HULL, ACCEL),), (codec.Act("F1", k, 9.5, 0.05),),
                            (record,))


def _state(node: str, k: int) -> bytes:
    return codec.encode(codec.VesselState(node, k, k * 0.05, HULL, ACCEL, "formation", 0, REF, 7))


def test_the_truth_of_a_tick_is_one_message_foxglove_reads():
    bridge = Bridge(FLEET, True, FORMATION)
    outs = bridge.accept(keys.world_truth(FLEET), _truth(12))
    assert len(outs) == 1 and outs[0].channel.topic == keys.world_truth(FLEET)
    assert outs[0].log_time_ns == round(12 / FORMATION.rate_hz * 1e9)
    assert outs[0].channel.schema_name == "swarm.WorldTruth" and dict(outs[0].channel.metadata)["kind"] == "truth"
    schema = json.loads(outs[0].channel.schema)
    assert schema == schemas.TRUTH_SCHEMA and foxglove_readable(schema) == []
    data = json.loads(outs[0].data)
    assert set(data) == set(schema["properties"]) and all(matches(v, schema["properties"][k]) for k, v in data.items())
    for part in ("hulls", "actuators", "records"):
        item = schema["properties"][part]["items"]
        assert all(set(x) == set(item["properties"]) for x in data[part]), part
    # Non-finite numbers as null, as a message of its own channel had them.
    assert data["records"][0]["outputs"] == [1.0, None] and data["records"][0]["error_m"] is None
    assert data["actuators"] == [{"id": "F1", "tick": 12, "n_rps": 9.5, "alpha_rad": 0.05}]


def test_a_lockstep_recording_keeps_the_states_of_the_pictures_ticks_and_every_truth(tmp_path: Path):
    path = tmp_path / "run.mcap"
    recorder = Recorder(None, FLEET, path, lockstep=True, formation=FORMATION)  # type: ignore[arg-type]
    assert recorder.state_every == 4  # 5 Hz pictures at 20 Hz ticks

    def arrive(key: str, payload: bytes) -> None:
        recorder._on_sample(SimpleNamespace(key_expr=key, payload=SimpleNamespace(to_bytes=lambda: payload)))

    text = (ROOT / "formation_config" / "examples" / "paper-straight.toml").read_text(encoding="utf-8")
    arrive(keys.formation(FLEET), codec.encode(codec.FormationMessage(FLEET, text)))
    for k in range(10):
        for node in ("F1", "L1", "L2"):
            arrive(keys.state(FLEET, node), _state(node, k))
        arrive(keys.world_truth(FLEET), codec.encode(_truth(k)))
    arrive(keys.state(FLEET, "F1"), b"\x93garbage")  # not a state: kept for the decoder, which counts it
    assert recorder.sampled_out == 3 * 7
    recorder._write_queued()
    recorder.writer.finish()
    recorder._file.close()
    assert recorder.rejected == 1
    rec = read_recording(path)
    assert rec.state_every == 4
    kept = {node: [m["seq"] for m in ms] for node, ms in rec.states.items()}
    assert kept == {n: [0, 4, 8] for n in ("F1", "L1", "L2")}
    assert [m["tick"] for m in rec.hulls["F1"]] == list(range(10))
    assert [m["tick"] for m in rec.actuators["F1"]] == list(range(10))
    assert [m["tick"] for m in rec.records["F1"]] == list(range(10))
    assert rec.hulls["F1"][3] == json.loads(json.dumps(codec.flat(_truth(3).hulls[0])))
    assert rec.records["F1"][3]["ref"] == list(REF) and rec.records["F1"][3]["k"] == [None, 1.0]


def test_a_lockstep_supervisor_samples_the_truth_and_telemetry():
    def rules(**kw: bool) -> set[str]:
        return {r["key_expr"] for r in sampling(FORMATION, **kw)["downsampling"][0]["rules"]}

    # Real time: every node's states (telemetry comes at its rate already, and a mode change's extra).
    assert rules() == {keys.state(FLEET, x) for x in FORMATION.node_ids()}
    assert rules(lockstep=True) == {keys.world_truth(FLEET)} | {keys.telemetry(FLEET, v.id) for v in FORMATION.vessels}


def test_a_lockstep_supervisor_takes_each_vessels_state_from_the_truth():
    """One truth message stands for every vessel's state of its tick: the true hull, and the mode,
    flags (the act's record bit off) and reference of the vessel's act; a virtual leader has none."""
    text = (ROOT / "formation_config" / "examples" / "paper-straight.toml").read_text(encoding="utf-8")
    now = [100.0]
    sup = Supervisor(None, FORMATION, text, clock=lambda: now[0], traffic_advice=False,  # type: ignore[arg-type]
                     lockstep=True)
    sup._on_truth(SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: codec.encode(_truth(12)))))
    state = sup.nodes["F1"].state
    assert state is not None and (state.id, state.seq, state.t, state.mode) == ("F1", 12, 12 * 0.05, "init")
    assert state.ref == REF
    assert (state.state, state.accel, state.flags) == (HULL, ACCEL, 0) and sup.nodes["F1"].received == 100.0
    assert sup.nodes["L1"].state is None and sup.rejected == 0
    sup._on_truth(SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: b"\x91\xa1W")))
    assert sup.rejected == 1
    now[0] = 100.7  # stale after 3 sampling periods of 0.2 s, as a state would be
    sup._closing = True  # no session here: the alerts are kept, not put
    sup.tick()
    ages = {n["id"]: n["state_age_s"] for n in sup.status()["nodes"]}
    assert sup.nodes["F1"].stale and ages["F1"] > 0.6 and ages["L1"] is None
    assert [a.code for a in sup.published_alerts] == ["state.stale"]
