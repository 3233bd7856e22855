"""A lockstep recording as Foxglove reads it: typed schemas on every channel, the fleet's picture in
Foxglove's own schemas, alerts as logs, geographic fixes, and log times on the simulated clock."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from sim_harness.recording import read_mcap
from sim_harness.scenarios import load_scenario
from swarm.cli import main
from swarm.wire import codec, schemas
from tests.foxglove_helpers import Protobuf, flat_earth, foxglove_readable, matches, message_fields
from tests.zenoh_helpers import ROOT

DURATION_S = 8.0
RATE_HZ = 20.0
ORIGIN = (47.3769, 8.5417)
FLEET = "swarm/paper-straight"


def test_schemas_are_the_codec_dataclasses_in_foxglove_form():
    """Every field codec.flat writes is named in the schema, with one type Foxglove can read."""
    from vessel.model.dynamics import BodyAcceleration, HullState

    hull, accel = HullState(1.0, 2.0, 0.1, 0.5, 0.0, 0.01), BodyAcceleration(0.0, 0.0, 0.0)
    samples = [codec.VesselState("F1", 3, 1.5, hull, accel, "formation", 1, tuple(range(15))),
               codec.Telemetry("F1", 3, 1.5, "init", "why", 10.0, 0.1, (1.0, math.nan), (1.0, 2.0), (0.0, 0.0),
                               (1.0, 1.0), math.nan, 0, 0, {"L1": 0.05}, (0.0, 0.0, 0.0), 0.2),
               codec.Alert("F1", 1.5, "warning", "mode", "text"), codec.FormationMessage("f", "fleet = 'f'"),
               codec.Nav("F1", 3, 0.15, hull, accel), codec.Act("F1", 3, 10.0, 0.1), codec.Clock(3, 0.15)]
    for msg in samples:
        schema = schemas.json_schema(type(msg))
        assert foxglove_readable(schema) == [], type(msg)
        payload = json.loads(json.dumps(codec.flat(msg), allow_nan=True).replace("NaN", "null"))
        assert set(payload) == set(schema["properties"]) == set(schema["required"]), type(msg)
        assert all(matches(v, schema["properties"][k]) for k, v in payload.items()), type(msg)
    assert foxglove_readable(schemas.STATUS_SCHEMA) == []


@pytest.mark.slow
def test_a_lockstep_recording_for_foxglove(tmp_path, capsys):
    source = (ROOT / "formation_config" / "examples" / "paper-straight.toml").read_text(encoding="utf-8")
    formation = tmp_path / "straight.toml"
    formation.write_text(source.replace('rate_hz = 20.0\n', f'rate_hz = 20.0\norigin = {{ lat = {ORIGIN[0]}, '
                                        f'lon = {ORIGIN[1]} }}\n'), encoding="utf-8")
    out = tmp_path / "run"
    began = time.time_ns()
    assert main(["sim", "run", str(formation), "--engine", "processes", "--clock", "lockstep",
                 "--duration", f"{DURATION_S:g}", "--out", str(out), "--json"]) == 0
    ended = time.time_ns()
    capsys.readouterr()
    decoder = Protobuf()
    with (out / "run.mcap").open("rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "x-usv-swarm"
        summary = reader.get_summary()
        messages = list(reader.iter_messages(log_time_order=False))
    assert summary is not None
    by_topic: dict[str, list[tuple[int, int, object]]] = {}
    for schema, channel, message in messages:
        # Every channel has a schema that names its fields, and says what it carries.
        assert schema is not None and schema.name and channel.metadata["fleet"] == "paper-straight"
        assert ended >= message.publish_time >= began  # publish time: the wall clock
        if channel.message_encoding == "json":
            assert schema.encoding == "jsonschema"
            body = json.loads(schema.data)
            assert foxglove_readable(body) == [], channel.topic
            data = json.loads(message.data)
            assert set(data) == set(body["properties"]), channel.topic
            assert all(matches(v, body["properties"][k]) for k, v in data.items()), channel.topic
        else:
            assert (channel.message_encoding, schema.encoding) == ("protobuf", "protobuf")
            assert message_fields(schema.data, schema.name), schema.name
            data = decoder.decode(schema.name, schema.data, message.data)
            assert data.DESCRIPTOR.full_name == schema.name
        by_topic.setdefault(channel.topic, []).append((message.log_time, message.publish_time, data))
    kinds = {c.topic: c.metadata["kind"] for c in summary.channels.values()}
    assert {f"{FLEET}/view/scene", f"{FLEET}/view/tf", f"{FLEET}/view/log", f"{FLEET}/view/fix/F1",
            f"{FLEET}/view/fix/L1", f"{FLEET}/sim/clock", f"{FLEET}/vessel/F1/state"} <= set(kinds)

    # Log time is simulated time: a state of tick k at k / rate, from 0 to the end of the run.
    ticks = round(DURATION_S * RATE_HZ)
    f1 = {d["seq"]: (lt, d) for lt, _pt, d in by_topic[f"{FLEET}/vessel/F1/state"]}
    # The states of the picture's ticks (every 4th: 5 Hz of simulated time), from the first recorded
    # one to the end, and the state channels say so. Zenoh can lose the very first samples of a
    # publisher to a subscriber whose route is still being set up (seen on main as well): allow those.
    first = min(f1)
    assert first <= 20 and sorted(f1) == list(range(first, ticks + 1, 4)) and first % 4 == 0
    assert {c.metadata.get("every") for c in summary.channels.values() if c.metadata["kind"] == "state"} == {"4"}
    # The world's truth: one message a tick, every tick, with every vessel's hull, actuators and record.
    truth = {d["tick"]: (lt, d) for lt, _pt, d in by_topic[f"{FLEET}/vessel/world/truth"]}
    assert sorted(truth) == list(range(ticks + 1)) and kinds[f"{FLEET}/vessel/world/truth"] == "truth"
    assert all(lt == round(k / RATE_HZ * 1e9) and [x["id"] for x in d["hulls"]] == ["F1"]
               and [x["id"] for x in d["actuators"]] == ["F1"] for k, (lt, d) in truth.items())
    assert all(lt == round(seq / RATE_HZ * 1e9) for seq, (lt, _d) in f1.items())
    every = [lt for items in by_topic.values() for lt, _pt, _d in items]
    assert min(every) == 0 and f1[ticks][0] == round(DURATION_S * 1e9)
    assert max(every) <= round((DURATION_S + 1.0) * 1e9)  # virtual leaders publish up to 20 ticks ahead

    # The scene: every node drawn where its state of that tick puts it; F1's slot is where its own
    # controller measured its error from.
    tel = {d["seq"]: d for _lt, _pt, d in by_topic[f"{FLEET}/vessel/F1/telemetry"]}
    leaders = {lid: {d["seq"]: d for _lt, _pt, d in by_topic[f"{FLEET}/vessel/{lid}/state"]} for lid in ("L1", "L2")}
    scenes = by_topic[f"{FLEET}/view/scene"]
    # 5 Hz of simulated time at 20 Hz ticks, on the telemetry's ticks (multiples of 4) to the end.
    scene_ticks = [round(lt * RATE_HZ / 1e9) for lt, _pt, _scene in scenes]
    assert scene_ticks[0] % 4 == 0 and scene_ticks == list(range(scene_ticks[0], ticks + 1, 4))
    assert scene_ticks[0] <= first + 3
    compared = 0
    for lt, _pt, scene in scenes:
        k = round(lt * RATE_HZ / 1e9)
        if k not in f1:
            continue  # before F1's first recorded state (see above)
        entities = {e.id: e for e in scene.entities}
        assert {"hull/F1", "point/F1"} <= set(entities)
        hull = entities["hull/F1"].cubes[0].pose
        state = f1[k][1]
        assert (hull.position.x, hull.position.y) == (state["x"], state["y"])
        assert hull.orientation.z == pytest.approx(math.sin(state["theta"] / 2), abs=1e-12)
        if not all(k in leaders[lid] for lid in ("L1", "L2")):
            continue  # a leader's first states lost on the way (see above): no slot to draw
        for lid in ("L1", "L2"):
            arrow = entities[f"leader/{lid}"].arrows[0].pose.position
            assert (arrow.x, arrow.y) == (leaders[lid][k]["x"], leaders[lid][k]["y"]), (lid, k)
        assert {"slot/F1", "links/F1"} <= set(entities)
        p = entities["point/F1"].spheres[0].pose.position
        s = entities["slot/F1"].spheres[0].pose.position
        if k in tel and tel[k]["error_m"] is not None:  # telemetry of that tick can be lost like a state
            assert math.hypot(p.x - s.x, p.y - s.y) == pytest.approx(tel[k]["error_m"], abs=1e-9)
            compared += 1
    assert compared > len(scenes) // 2

    # Geographic fixes about the formation's origin, and one log line per alert.
    for lt, _pt, fix in by_topic[f"{FLEET}/view/fix/F1"]:
        state = f1[round(lt * RATE_HZ / 1e9)][1]
        lat, lon = flat_earth(state["x"], state["y"], *ORIGIN)
        assert (fix.latitude, fix.longitude) == (pytest.approx(lat, abs=1e-8), pytest.approx(lon, abs=1e-8))
    alerts = sorted((lt, d["id"], f"{d['code']}: {d['text']}") for topic, items in by_topic.items()
                    if topic.endswith("/alert") for lt, _pt, d in items)
    logs = sorted((lt, d.name, d.message) for lt, _pt, d in by_topic[f"{FLEET}/view/log"])
    assert alerts == logs and any(name == "F1" and "mode formation" in text for _lt, name, text in logs)

    # The reader of `swarm report` still finds its states and telemetry.
    _formation, states, telemetry = read_mcap(out / "run.mcap")
    # Telemetry at the formation's telemetry_hz (default 5 Hz: every 4th tick) and at each change of mode.
    assert len(states["F1"]) == len(f1) and len(telemetry["F1"]) >= (ticks + 1 - first) // 4


def test_a_picture_waits_for_a_leader_whose_states_come_late():
    """Lockstep: L2's states after its first stop arriving for 0.15 s of wall time, while F1 runs on
    140 ticks (a fast run: 1 ms a tick). Each scene still draws L2 at its own tick, as it draws F1;
    a leader silent for longer than the stall limit is drawn where it stopped."""
    from swarm.observe.bridge import STALL_S, Bridge
    from vessel.model.dynamics import BodyAcceleration, HullState

    formation = load_scenario("paper-straight").formation
    bridge = Bridge(FLEET.split("/")[1], lockstep=True, formation=formation, scene_hz=5.0)
    still = BodyAcceleration(0.0, 0.0, 0.0)

    def state(vid: str, k: int, y: float) -> tuple[str, codec.VesselState]:
        hull = HullState(3.5 + 0.025 * k if vid != "F1" else 0.025 * k, y, 0.0, 0.5, 0.0, 0.0)
        return f"{FLEET}/vessel/{vid}/state", codec.VesselState(vid, k, k / RATE_HZ, hull, still, "formation")

    arrivals: list[tuple[int, tuple[str, codec.VesselState]]] = []
    ms = 1_000_000
    for k in range(0, 141):
        arrivals.append((k * ms, state("F1", k, 0.0)))
        arrivals.append((k * ms, state("L1", k + 20, -0.75)))
        late = 150 * ms if k >= 1 else 0  # L2's ticks 21-160 come in one burst at 150 ms
        arrivals.append((late, state("L2", k + 20, 0.75)))
    arrivals.append((151 * ms, state("F1", 141, 0.0)))
    arrivals += [(0, state(lid, k, y)) for lid, y in (("L1", -0.75), ("L2", 0.75)) for k in range(20)]
    scenes = []
    for arrived, (key, msg) in sorted(arrivals, key=lambda item: item[0]):
        scenes += [o for o in bridge.accept(key, msg, arrived) if o.channel.topic.endswith("/scene")]
    decoder = Protobuf()
    spec = scenes[0].channel
    drawn = {round(o.log_time_ns * RATE_HZ / 1e9): {e.id: e for e in decoder.decode(
        spec.schema_name, spec.schema, o.data).entities} for o in scenes}
    assert sorted(drawn) == list(range(0, 141, 4))
    for k, entities in drawn.items():
        for lid in ("L1", "L2"):
            assert entities[f"leader/{lid}"].arrows[0].pose.position.x == 3.5 + 0.025 * k, (lid, k)
        assert entities["hull/F1"].cubes[0].pose.position.x == 0.025 * k and "slot/F1" in entities
    # L2 goes silent after tick 160; F1 runs on past the stall limit: the pictures go on without it.
    last = 160
    after = []
    for k in range(142, 400):
        key, msg = state("F1", k, 0.0)
        after += [o for o in bridge.accept(key, msg, round((0.2 + STALL_S) * 1e9) + k * ms)
                  if o.channel.topic.endswith("/scene")]
        bridge.accept(*state("L1", k + 20, -0.75), round((0.2 + STALL_S) * 1e9) + k * ms)
    ticks = [round(o.log_time_ns * RATE_HZ / 1e9) for o in after]
    assert ticks[0] == 144 and ticks[-1] >= 396 - 4
    final = {e.id: e for e in decoder.decode(spec.schema_name, spec.schema, after[-1].data).entities}
    assert final["leader/L2"].arrows[0].pose.position.x == 3.5 + 0.025 * last


def test_record_refuses_a_bad_origin(tmp_path, capsys):
    path = Path(tmp_path) / "r.mcap"
    assert main(["record", "-o", str(path), "--fleet", "f", "--origin", "47.1"]) == 2
    assert "--origin '47.1' is not LAT,LON" in capsys.readouterr().err and not path.exists()


def test_the_scene_draws_the_fence_the_hazards_and_a_lost_hull():
    """The scene of a formation with a fence and two hazards draws the fence (its polygon and the
    margin inside it), each hazard by name (a buoy as a ring of its radius, a pier as its polygon)
    and, round a vessel that stopped publishing, a ring of the minimum separation labelled lost."""
    from formation_config.fileformat import formation_from_mapping
    from swarm.observe import foxglove_scene
    from swarm.observe.scene import Boat

    doc = {"fleet": "f", "rate_hz": 20.0,
           "leaders": [{"id": "L1", "trajectory": "line", "start": {"x_m": 0.0, "y_m": 0.0}, "speed_mps": 0.5}],
           "vessels": [{"id": "F1", "follow": {"scheme": "l-psi", "leader": "L1", "l_m": 3.0, "psi_deg": 180.0}}],
           "fence": {"points": [[-20.0, -30.0], [-20.0, 20.0], [200.0, 20.0], [200.0, -30.0]], "margin_m": 2.0},
           "hazards": [{"name": "buoy", "centre": [40.0, 6.0], "radius_m": 0.5},
                       {"name": "pier", "points": [[60.0, -3.0], [64.0, -3.0], [64.0, -0.6], [60.0, -0.6]]}]}
    formation = formation_from_mapping(doc, "f.toml")
    lost = Boat("F1", "vessel", 10, 0.5, 5.0, 1.0, 0.0, "formation", 0, (7.0, 1.0), None, ("L1",), None,
                stopped=True)
    update = foxglove_scene.scene_update([lost], 500_000_000, formation)
    schema = update.get_schema()
    decoded = Protobuf().decode(schema.name, bytes(schema.data), update.encode())
    entities = {e.id: e for e in decoded.entities}
    assert {"fence", "hazard/buoy", "hazard/pier", "lost/F1", "hull/F1"} <= set(entities)
    outer, inner = entities["fence"].lines
    assert [(p.x, p.y) for p in outer.points] == [(-20.0, -30.0), (-20.0, 20.0), (200.0, 20.0), (200.0, -30.0)]
    assert min(p.x for p in inner.points) == pytest.approx(-18.0)
    assert max(p.y for p in inner.points) == pytest.approx(18.0)
    ring = entities["hazard/buoy"].lines[0].points
    assert all(math.hypot(p.x - 40.0, p.y - 6.0) == pytest.approx(0.5) for p in ring)
    assert entities["hazard/buoy"].texts[0].text == "buoy" and len(entities["hazard/pier"].lines[0].points) == 4
    around = entities["lost/F1"].lines[0].points
    assert all(math.hypot(p.x - 5.0, p.y - 1.0) == pytest.approx(1.6) for p in around)
    assert entities["lost/F1"].texts[0].text == "F1 lost"
