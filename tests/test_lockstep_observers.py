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
from swarm.core.supervision import SupervisorCore
from swarm.core.supervisor_bus import LoopbackSupervisorBus
from swarm.observe.bridge import Bridge
from swarm.observe.recorder import Recorder
from swarm.roles.supervisor import sampling
from swarm.wire import codec, keys, schemas
from tests.foxglove_helpers import foxglove_readable, matches
from tests.zenoh_helpers import ROOT
from vessel.model.dynamics import BodyAcceleration, HullState

FORMATION = load_scenario("paper-straight").formation
FLEET = FORMATION.fleet
HULL, ACCEL = HullState(1.0, 2.0, 0.1, 0.5, 0.0, 0.01), BodyAcceleration(0.0, 0.0, 0.0)
REF = tuple(float(i) for i in range(15))


def _truth(k: int, state: bytes | None = None) -> codec.WorldTruth:
    record = codec.Act("F1", k, 10.0, 0.1, "init", codec.FLAG_RECORD, (1.0, math.nan), (1.0, 2.0), (0.0, 0.0),
                       (math.nan, 1.0), math.nan, REF, state)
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
    # The virtual leaders' states come on their keys; F1's in the truth (its act brought it to the world).
    assert recorder.states_from_truth
    for k in range(10):
        for node in ("L1", "L2"):
            arrive(keys.state(FLEET, node), _state(node, k))
        arrive(keys.world_truth(FLEET), codec.encode(_truth(k, _state("F1", k))))
    arrive(keys.state(FLEET, "L1"), b"\x93garbage")  # not a state: kept for the decoder, which counts it
    arrive(keys.world_truth(FLEET), codec.encode(_truth(12, b"\x93garbage")))  # nor is this one
    arrive(keys.world_truth(FLEET), codec.encode(_truth(16, _state("F2", 16))))  # F2's state as F1's: refused
    assert recorder.sampled_out == 2 * 7  # the leaders' states between the picture's ticks, on arrival
    recorder._write_queued()
    assert recorder.sampled_out == 3 * 7  # ... and F1's, once their truth is decoded
    recorder.writer.finish()
    recorder._file.close()
    assert recorder.rejected == 3
    rec = read_recording(path)
    assert rec.state_every == 4
    kept = {node: [m["seq"] for m in ms] for node, ms in rec.states.items()}
    assert kept == {n: [0, 4, 8] for n in ("F1", "L1", "L2")}
    assert rec.states["F1"][1] == json.loads(json.dumps(codec.flat(codec.decode(_state("F1", 4)))))
    assert [m["tick"] for m in rec.hulls["F1"]] == [*range(10), 12, 16]
    assert [m["tick"] for m in rec.actuators["F1"]] == [*range(10), 12, 16]
    assert [m["tick"] for m in rec.records["F1"]] == [*range(10), 12, 16]
    assert "state_payload" not in rec.records["F1"][0]  # the state is on its own channel, not in the record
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
    bus = LoopbackSupervisorBus(FLEET)
    sup = SupervisorCore(FORMATION, text, bus, clock=lambda: now[0], traffic_advice=False, lockstep=True)
    sup.start()
    bus.deliver_truth(codec.encode(_truth(12)))
    state = sup.nodes["F1"].state
    assert state is not None and (state.id, state.seq, state.t, state.mode) == ("F1", 12, 12 * 0.05, "init")
    assert state.ref == REF
    assert (state.state, state.accel, state.flags) == (HULL, ACCEL, 0) and sup.nodes["F1"].received == 100.0
    assert sup.nodes["L1"].state is None and sup.rejected == 0
    bus.deliver_truth(b"\x91\xa1W")
    assert sup.rejected == 1
    now[0] = 100.7  # stale after 3 sampling periods of 0.2 s, as a state would be
    sup.tick()
    ages = {n["id"]: n["state_age_s"] for n in sup.status()["nodes"]}
    assert sup.nodes["F1"].stale and ages["F1"] > 0.6 and ages["L1"] is None
    assert [a.code for a in sup.published_alerts] == ["state.stale", "input.rejected"]  # (the undecodable truth)
    assert [codec.decode(p, "A").code for p in bus.alerts] == ["state.stale", "input.rejected"]  # type: ignore[union-attr]


class _Session:
    """What a recorder declares on its session (keys only)."""

    def __init__(self) -> None:
        self.keys: list[str] = []

    def declare_subscriber(self, key: str, handler: object) -> object:
        self.keys.append(key)
        return SimpleNamespace(undeclare=lambda: None)

    def liveliness(self) -> SimpleNamespace:
        return SimpleNamespace(declare_token=lambda key: SimpleNamespace(undeclare=lambda: None))


def test_a_lockstep_recorder_takes_no_vessel_state_from_the_fleets_keys_but_a_new_leaders(tmp_path: Path,
                                                                                          monkeypatch):
    """Lockstep with the formation: the vessels' states come in the truth, so the recorder subscribes
    to the virtual leaders' states alone (and to a leader a new version names); in real time, or
    with a fleet too large for the truth to carry its states, to every vessel key."""
    session = _Session()
    recorder = Recorder(session, FLEET, tmp_path / "a.mcap", lockstep=True, formation=FORMATION)  # type: ignore[arg-type]
    recorder.start()
    base = {keys.all_telemetry(FLEET), keys.all_alerts(FLEET), keys.world_truth(FLEET), keys.formation(FLEET),
            keys.all_contacts(FLEET), keys.sim_clock(FLEET)}
    assert set(session.keys) == base | {keys.state(FLEET, x) for x in ("L1", "L2")}
    assert len(session.keys) == len(set(session.keys))
    # A new version with a third virtual leader (an applied file): its states are subscribed to, once.
    text = (ROOT / "formation_config" / "examples" / "paper-straight.toml").read_text(encoding="utf-8")
    second = '[[leaders]]\nid = "L2"'
    assert second in text
    more = text.replace(second, '[[leaders]]\nid = "L3"\ntrajectory = "line"\n'
                        'start = { x_m = 3.5, y_m = 2.25, heading_deg = 0.0 }\nspeed_mps = 0.5\n\n' + second)
    for version in (1, 2):
        recorder._on_sample(SimpleNamespace(key_expr=keys.formation(FLEET), payload=SimpleNamespace(
            to_bytes=lambda v=version: codec.encode(codec.FormationMessage(FLEET, more, v)))))
        recorder._write_queued()
    assert recorder.bridge.rejected_formations == 0 and recorder.bridge.version == 2
    assert session.keys.count(keys.state(FLEET, "L3")) == 1, session.keys
    recorder.writer.finish()
    recorder._file.close()
    monkeypatch.setattr(codec, "TRUTH_STATES_MAX_VESSELS", 0)
    for lockstep in (False, True):
        session = _Session()
        other = Recorder(session, FLEET, tmp_path / f"{lockstep}.mcap", lockstep=lockstep,  # type: ignore[arg-type]
                         formation=FORMATION)
        other.start()
        assert keys.all_vessel_keys(FLEET) in session.keys and not other.states_from_truth
        other.writer.finish()
        other._file.close()


def test_a_lockstep_vessels_act_carries_the_state_it_put_on_its_key():
    """The node hands the world, with its act's record, the very bytes of the state it puts on its
    key, in lockstep only; the world's truth carries them on in the record, undecoded."""
    from swarm.core.boat import LocalHull
    from swarm.core.bus import LoopbackBus
    from swarm.core.node import NodeCore

    class NotingHull(LocalHull):  # a boat that takes the tick's record, as the simulation world's link does
        def note(self, record: codec.Act) -> None:
            self.records.append(record)

    f = FORMATION
    for lockstep in (False, True):
        hull = NotingHull(f.vessel("F1").settings.params, HullState(0.0, 0.0, 0.0, 0.3, 0.0, 0.0))
        hull.records = []
        bus = LoopbackBus()
        core = NodeCore(f, "F1", hull, bus, clock=lambda: 1.0, wall_clock=lambda: 1.0)
        core.publication.states_in_acts = lockstep
        for _ in range(3):
            core.tick()
        assert len(hull.records) == len(bus.states) == 3
        for record, state in zip(hull.records, bus.states, strict=True):
            assert record.state_payload == (state if lockstep else None)
        if lockstep:
            sent = codec.decode(codec.encode(codec.WorldTruth(3, 0.15, (), (), tuple(hull.records))))
            assert isinstance(sent, codec.WorldTruth)
            assert [r.state_payload for r in sent.records] == bus.states
            assert codec.decode(bus.states[-1], "S", "F1").seq == hull.records[-1].tick
