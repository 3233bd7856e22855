"""From a fleet's keys to Foxglove channels: the same topics, schemas and times for a recording
(`swarm record`) and for the live view (`swarm view`).

    topic                                    schema                    message encoding
    swarm/<fleet>/vessel/<id>/state          swarm.VesselState         json (codec.flat)
    swarm/<fleet>/vessel/<id>/telemetry      swarm.Telemetry           json
    swarm/<fleet>/vessel/<id>/alert          swarm.Alert               json
    swarm/<fleet>/formation                  swarm.Formation           json
    swarm/<fleet>/sim/clock                  swarm.Clock               json
    swarm/<fleet>/vessel/world/truth         swarm.WorldTruth          json (a lockstep world's tick: every true
                                                                         hull, true actuators, recorded act)
    swarm/<fleet>/status                     swarm.Status              json (the live view only)
    swarm/<fleet>/view/scene                 foxglove.SceneUpdate      protobuf
    swarm/<fleet>/view/tf                    foxglove.FrameTransform   protobuf
    swarm/<fleet>/view/log                   foxglove.Log              protobuf (one per alert)
    swarm/<fleet>/view/fix/<id>              foxglove.LocationFix      protobuf (with a geodetic origin)

The JSON schemas come from the codec's dataclasses (`swarm.wire.schemas`), Foxglove's from the Foxglove
SDK. Every channel's metadata names the fleet and the kind (and the id, for a node's own).

Log times are on the run's clock. In lockstep that is simulated time: a state or telemetry of tick
k is logged at k / rate (its sequence number is the tick), the world's clock at its t, an alert of a
vessel at the newest tick of that vessel, anything else (the supervisor's alerts and status, the
formation) at the newest tick of the fleet. In real time it is the wall clock: a message that
carries its sender's time (state, telemetry, alert) at that time, anything else when it arrived.
Publish times are the wall clock when the message arrived.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from foxglove.messages import FrameTransform, LocationFix, Log, SceneUpdate

from formation_config.fileformat import parse_formation
from formation_config.live import replay
from formation_config.model import Formation
from swarm.observe import foxglove_scene
from swarm.observe.scene import KEEP_TICKS, Boat, FleetPicture
from swarm.wire import codec, schemas

NS = 1_000_000_000
# Lockstep: a picture of tick k waits for every node's state of k (a leader's states can reach this
# process by another route than its followers', and late: a stall of 0.2 s of wall time at start-up
# is tens of ticks, hundreds in a fast run). A node behind k counts as stopped once nothing of it
# has arrived for STALL_S of wall time; and no picture waits for more than WAIT_TICKS ticks of the
# newest vessel's, so that its states are still held (`scene.KEEP_TICKS`, with the virtual leaders'
# 20 ticks ahead): then it is drawn with what is there.
STALL_S = 1.0
WAIT_TICKS = KEEP_TICKS - 32


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    """A channel as a sink declares it. `sampled`: a live view may forward only the newest message
    of each interval (states, telemetry, the picture), not every one (alerts, logs, the formation)."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema: bytes
    encoding: str
    metadata: tuple[tuple[str, str], ...]
    sampled: bool


@dataclass(frozen=True, slots=True)
class Out:
    channel: ChannelSpec
    data: bytes
    log_time_ns: int


def clean(value: Any) -> Any:
    """JSON has no NaN or infinity: such numbers become null."""
    if type(value) is float:
        return value if value - value == 0.0 else None  # NaN and infinities
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v) for v in value]
    return value


def json_payload(msg: codec.Message) -> bytes:
    """A message as recordings keep it: `codec.flat` in JSON, non-finite numbers as null."""
    fields = codec.flat(msg)
    try:  # most messages hold no NaN: one pass in C (the same text as through `clean`)
        return json.dumps(fields, allow_nan=False).encode()
    except ValueError:
        return json.dumps(clean(fields)).encode()


def _finite(value: Any) -> Any:
    """A number, or a tuple of numbers, with the non-finite ones as None (JSON has no NaN)."""
    if type(value) is float:
        return value if value - value == 0.0 else None
    if type(value) is tuple:
        return [v if type(v) is not float or v - v == 0.0 else None for v in value]
    return value


def truth_payload(msg: codec.WorldTruth) -> bytes:
    """A WorldTruth as recordings keep it: `tick`, `t`, `hulls` (each `codec.flat` of its Nav),
    `actuators` (id, tick, n_rps, alpha_rad) and `records` (each `codec.flat` of its Act, non-finite
    numbers as null, as `json_payload` writes them), in one JSON text."""
    records = [{k: _finite(v) for k, v in codec.flat(a).items()} for a in msg.records]
    body = {"tick": msg.tick, "t": msg.t, "hulls": [codec.flat(h) for h in msg.hulls],
            "actuators": [{"id": a.id, "tick": a.tick, "n_rps": a.n_rps, "alpha_rad": a.alpha_rad}
                          for a in msg.actuators], "records": records}
    try:
        return json.dumps(body, allow_nan=False).encode()
    except ValueError:  # a hull or actuator that is not finite
        return json.dumps(clean(body)).encode()


_FOXGLOVE: dict[str, type[SceneUpdate] | type[FrameTransform] | type[Log] | type[LocationFix]] = {
    "scene": SceneUpdate, "tf": FrameTransform, "log": Log, "fix": LocationFix}


class Bridge:
    """Turns decoded messages of one fleet into channel messages (`Out`) and keeps the fleet's
    picture. With `scenes` set it adds the picture at `scene_hz` of the run's clock as messages
    arrive (the recorder); without, the caller asks for it with `scene` (the live view)."""

    def __init__(self, fleet: str, lockstep: bool, formation: Formation | None = None,
                 origin: tuple[float, float] | None = None, scene_hz: float = 5.0, scenes: bool = True,
                 wall_ns: Callable[[], int] = time.time_ns) -> None:
        if lockstep and formation is None:
            raise ValueError("lockstep needs the formation: its rate turns ticks into time")
        self.fleet = fleet
        self.lockstep = lockstep
        self.origin_option = origin
        self.scene_hz = scene_hz
        self.scenes = scenes
        self.wall_ns = wall_ns
        self.picture: FleetPicture | None = None
        self._channels: dict[str, ChannelSpec] = {}
        self._run_now_s = 0.0
        self._vessel_time_s: dict[str, float] = {}
        self._next_tick: int | None = None
        self._last_scene_s = -math.inf
        self._heard_ns: dict[str, int] = {}  # lockstep: when each node's newest state arrived (wall)
        self.rejected_formations = 0
        self.picture_errors = 0
        self.version = 0  # of the formation drawn
        self.leader_ids: set[str] = set()  # every virtual leader of every version seen
        self.contacts: dict[str, codec.ContactReport] = {}  # other craft, the newest report of each
        if formation is not None:
            self.set_formation(formation)

    # --- the formation and its picture ----------------------------------------------------------

    def set_formation(self, formation: Formation) -> None:
        self.picture = FleetPicture(formation, self.lockstep)
        self.leader_ids |= {x.id for x in formation.leaders}
        self.period = 1.0 / formation.rate_hz
        self.scene_every = max(1, round(formation.rate_hz / self.scene_hz))

    @property
    def origin(self) -> tuple[float, float] | None:
        """The geodetic origin of the NED frame: the formation's, else the one given."""
        own = self.picture.formation.origin if self.picture is not None else None
        return own or self.origin_option

    # --- channels -------------------------------------------------------------------------------

    def _spec(self, topic: str, kind: str, node_id: str | None = None) -> ChannelSpec:
        spec = self._channels.get(topic)
        if spec is not None:
            return spec
        meta = [("fleet", self.fleet), ("kind", kind)] + ([("id", node_id)] if node_id else [])
        if kind in _FOXGLOVE:
            schema = _FOXGLOVE[kind].get_schema()
            spec = ChannelSpec(topic, schema.name, schema.encoding, bytes(schema.data), "protobuf", tuple(meta),
                               kind != "log")
        else:
            body = (schemas.STATUS_SCHEMA if kind == "status" else schemas.TRUTH_SCHEMA if kind == "truth"
                    else schemas.json_schema(_TYPES[kind]))
            spec = ChannelSpec(topic, body["title"], "jsonschema", schemas.schema_bytes(body), "json", tuple(meta),
                               kind in ("state", "telemetry", "clock", "status", "truth"))
        self._channels[topic] = spec
        return spec

    def view_topic(self, part: str) -> str:
        return f"swarm/{self.fleet}/view/{part}"

    # --- the run's clock ------------------------------------------------------------------------

    def _time_s(self, msg: codec.Message) -> float | None:
        """The message's own time on the run's clock, or None when it has none."""
        if isinstance(msg, codec.Clock):
            return msg.t if self.lockstep else None
        if isinstance(msg, codec.VesselState | codec.Telemetry):
            return msg.seq * self.period if self.lockstep else msg.t
        if isinstance(msg, codec.Alert):
            if self.lockstep:
                return self._vessel_time_s.get(msg.id)
            return msg.t
        return None

    def now_s(self) -> float:
        """The run's clock now: the newest tick of the fleet (lockstep), the wall clock (real time)."""
        return self._run_now_s if self.lockstep else self.wall_ns() / NS

    # --- messages in ----------------------------------------------------------------------------

    def accept(self, key: str, msg: codec.Message, arrived_ns: int | None = None) -> list[Out]:
        """The channel messages of one decoded message on `key` (nothing for commands and acks);
        `arrived_ns`: when it arrived (wall clock; default now)."""
        kind = key.rsplit("/", 1)[-1]
        if kind == "truth" and isinstance(msg, codec.WorldTruth):
            return self._truth(key, msg)
        if isinstance(msg, codec.ContactReport):
            return self._contact(key, msg)
        if kind not in _TYPES or not isinstance(msg, _TYPES[kind]):
            return []
        if isinstance(msg, codec.FormationMessage) and (self.picture is None or msg.version > self.version):
            try:
                announced = replay(parse_formation(msg.toml, f"zenoh:{key}"), msg.changes,
                                   self.picture.formation if self.picture is not None else None)
                if self.picture is None:
                    self.set_formation(announced)
                else:  # a new version (a repair, a join, an applied file): the links and slots it gives
                    self.picture.adopt(announced)
                    self.leader_ids |= {x.id for x in announced.leaders}
                self.version = msg.version
            except Exception:  # a formation the supervisor published but this process cannot read
                self.rejected_formations += 1
        own = self._time_s(msg)
        vessel = self.picture is not None and getattr(msg, "id", None) in self.picture.vessels
        if own is not None and self.lockstep and vessel and not isinstance(msg, codec.Alert):
            self._vessel_time_s[msg.id] = max(own, self._vessel_time_s.get(msg.id, 0.0))  # type: ignore[union-attr]
            self._run_now_s = max(self._run_now_s, own)
        if isinstance(msg, codec.Clock) and self.lockstep:
            self._run_now_s = max(self._run_now_s, msg.t)
        t_s = own if own is not None else self.now_s()
        t_ns = max(0, round(t_s * NS))
        node_id = getattr(msg, "id", None)
        outs = [Out(self._spec(key, kind, node_id), json_payload(msg), t_ns)]
        try:
            if self.picture is not None:
                self.picture.add(msg)
            if isinstance(msg, codec.Alert):
                log = foxglove_scene.log(msg, t_ns).encode()
                outs.append(Out(self._spec(self.view_topic("log"), "log"), log, t_ns))
            if self.scenes and self.lockstep and isinstance(msg, codec.VesselState):
                self._heard_ns[msg.id] = self.wall_ns() if arrived_ns is None else arrived_ns
            if self.scenes and vessel and isinstance(msg, codec.VesselState):
                outs += self._due_scenes(msg)
        except Exception:  # the picture is an addition: the message itself is kept whatever happens to it
            self.picture_errors += 1
        return outs

    def _truth(self, key: str, msg: codec.WorldTruth) -> list[Out]:
        """A lockstep world's truth of one tick as one message (`truth_payload`): one JSON text a
        tick for every hull, where a channel per vessel and part cost 3 messages a vessel."""
        t_s = msg.tick * self.period if self.lockstep and self.picture is not None else msg.t
        if self.lockstep and self.picture is not None:
            for hull in msg.hulls:  # each vessel's newest tick (an alert of it is logged there)
                if hull.id in self.picture.vessels:
                    self._vessel_time_s[hull.id] = max(t_s, self._vessel_time_s.get(hull.id, 0.0))
            self._run_now_s = max(self._run_now_s, t_s)
        return [Out(self._spec(key, "truth", None), truth_payload(msg), max(0, round(t_s * NS)))]

    def _contact(self, key: str, msg: codec.ContactReport) -> list[Out]:
        """Another craft's report: kept for the pictures (forgotten when cleared), on its own channel."""
        if msg.cleared:
            self.contacts.pop(msg.id, None)
        else:
            self.contacts[msg.id] = msg
        t_ns = max(0, round((msg.t if not self.lockstep else self.now_s()) * NS))
        return [Out(self._spec(key, "contact", msg.id), json_payload(msg), t_ns)]

    def _due_scenes(self, msg: codec.VesselState) -> list[Out]:
        picture = self.picture
        assert picture is not None
        outs: list[Out] = []
        if not self.lockstep:
            if msg.t >= self._last_scene_s + 1.0 / self.scene_hz:
                self._last_scene_s = msg.t
                outs += self.scene(None, msg.t)[1]
            return outs
        newest = picture.newest_tick()
        assert newest is not None
        if self._next_tick is None:  # on the telemetry's ticks: a multiple of the sampling interval
            self._next_tick = -(-msg.seq // self.scene_every) * self.scene_every
        now = self._heard_ns[msg.id]
        stopped = {n for n, heard in self._heard_ns.items() if now - heard >= STALL_S * NS}
        tick = self._next_tick
        while tick <= newest and (picture.has_tick(tick, stopped) or newest >= tick + WAIT_TICKS):
            outs += self.scene(tick)[1]
            tick += self.scene_every
        self._next_tick = tick
        return outs

    def flush(self) -> list[Out]:
        """The pictures still waiting for a late state, drawn with what is there (the end of a
        recording), up to the newest vessel's tick."""
        picture = self.picture
        if not (self.scenes and self.lockstep) or picture is None or self._next_tick is None:
            return []
        newest = picture.newest_tick()
        outs: list[Out] = []
        tick = self._next_tick
        while newest is not None and tick <= newest:
            try:
                outs += self.scene(tick)[1]
            except Exception:  # as in `accept`: the picture is an addition
                self.picture_errors += 1
            tick += self.scene_every
        self._next_tick = tick
        return outs

    def scene(self, tick: int | None, t_s: float | None = None) -> tuple[list[Boat], list[Out]]:
        """The picture at `tick` (lockstep) or now, and its channel messages: the scene, the frame
        transform, and a fix per node where there is a geodetic origin."""
        if self.picture is None:
            return [], []
        boats = self.picture.boats(tick)
        if t_s is None:
            t_s = tick * self.period if tick is not None else self.now_s()
        t_ns = max(0, round(t_s * NS))
        scene = foxglove_scene.scene_update(boats, t_ns, self.picture.formation, tuple(self.contacts.values())).encode()
        outs = [Out(self._spec(self.view_topic("scene"), "scene"), scene, t_ns),
                Out(self._spec(self.view_topic("tf"), "tf"), foxglove_scene.frame_transform(t_ns).encode(), t_ns)]
        origin = self.origin
        if origin is not None:
            for boat in boats:
                fix = foxglove_scene.location_fix(boat, origin, t_ns).encode()
                outs.append(Out(self._spec(self.view_topic(f"fix/{boat.id}"), "fix", boat.id), fix, t_ns))
        return boats, outs

    def status(self, report: dict[str, Any]) -> Out:
        """The supervisor's status as a channel message, at the run's clock now."""
        t_ns = max(0, round(self.now_s() * NS))
        return Out(self._spec(f"swarm/{self.fleet}/status", "status"), json.dumps(clean(report)).encode(), t_ns)


_TYPES: dict[str, type] = {"state": codec.VesselState, "telemetry": codec.Telemetry, "alert": codec.Alert,
                           "formation": codec.FormationMessage, "clock": codec.Clock, "contact": codec.ContactReport}
