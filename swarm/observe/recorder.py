"""`swarm record -o run.mcap`: every state (in lockstep those of the picture's ticks), telemetry and
alert, the formation and the world's clock and truth of a fleet into MCAP, with the fleet's picture
in Foxglove's own schemas (the simulation's nav and act keys are left out; the world writes its own
series).

The channels, their schemas and their log times are `swarm.observe.bridge`'s: one channel per key with the
message as JSON (the decoded msgpack, `codec.flat`) and a JSON schema that names and types every
field; a scene of hulls, control points, slots and leader links; a frame transform; a geographic
fix per node where there is a geodetic origin; a log line per alert. Log time is the run's clock
(simulated time in lockstep), publish time the wall clock. The header's profile is "x-usv-swarm":
every channel's metadata names its fleet and kind ("state", "telemetry", "alert", "formation",
"clock", "scene", "tf", "log", "fix") and, for a node's own channels, its id.

Zenoh's callback only queues what arrives (key, payload, arrival time); the recorder's own loop
decodes and writes, every 50 ms (or sooner when much has come), so that it wakes a few times a
second, not once a sample. A slow write (the first of a channel, a scene) then never holds up Zenoh's
delivery, which would drop samples for this subscriber while it waits.

In lockstep the recorder samples the states (the contract lets observers sample): it keeps each
node's states of the picture's ticks only (every `Bridge.scene_every`-th tick, 5 Hz of simulated
time by default, the telemetry's ticks), and drops the others in zenoh's callback on a look at
their tick, before anything is decoded. The world's truth of every tick carries every vessel's true
hull, actuators and recorded act, which is what a report computes from; each state channel's
metadata says the interval (`every`), so that a reader tells a sampled tick from a lost one.

The truth also carries each vessel's own state of the tick, as the vessel put it on its key (wire
version 7: the act brings it to the world). So with the formation given (and at most
`codec.TRUTH_STATES_MAX_VESSELS` vessels) a lockstep recorder subscribes to the states of the
virtual leaders only, and takes the vessels' from the truth: one delivery a tick in place of one a
vessel, and the vessels send their states to their followers alone. They are decoded (against
the record's id) and written on the same channels, as if they had come on their keys.

The writer is chunked (64 KiB) and indexed: a recorder killed mid-run loses at most its last chunk;
a clean stop (SIGINT/SIGTERM) writes what is queued, then the summary and index.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import IO

import msgpack
import zenoh
from mcap.writer import CompressionType, Writer

from formation_config.model import Formation
from swarm.observe.bridge import Bridge, ChannelSpec, Out
from swarm.runtime.session import Declared, direct
from swarm.wire import codec, keys

RECORDER_ID = "recorder"
PROFILE = "x-usv-swarm"
QUEUE_LIMIT = 200_000  # samples waiting to be written (minutes of a large fleet); beyond, the oldest go
WRITE_EVERY_S = 0.05  # the loop writes what has come in this often (a lockstep run delivers thousands a second)
WAKE_AT = 2000  # ... or as soon as this many wait


def library() -> str:
    try:
        return f"usv-swarm {version('usv-swarm')}"
    except PackageNotFoundError:
        return "usv-swarm"


class Recorder:
    def __init__(self, session: zenoh.Session, fleet: str, path: Path, chunk_bytes: int = 64 * 1024,
                 lockstep: bool = False, formation: Formation | None = None,
                 origin: tuple[float, float] | None = None, scene_hz: float = 5.0) -> None:
        self.session = session
        self.fleet = fleet
        self.path = path
        self.bridge = Bridge(fleet, lockstep, formation, origin, scene_hz)
        self._file: IO[bytes] = path.open("wb")
        self.writer = Writer(self._file, chunk_size=chunk_bytes, compression=CompressionType.NONE)
        self.writer.start(profile=PROFILE, library=library())
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._inbox: deque[tuple[str, bytes, int]] = deque(maxlen=QUEUE_LIMIT)
        self._arrived = threading.Event()
        self._declared = Declared()  # undeclared together at the end
        self.count = 0
        self.rejected = 0
        self.sampled_out = 0  # lockstep: states of ticks between the picture's, dropped on arrival
        self.state_every = self.bridge.scene_every if lockstep else 1  # lockstep: the states kept, every n-th tick
        # Lockstep with the formation known: the vessels' states come in the world's truth (see above).
        self.states_from_truth = (lockstep and formation is not None
                                  and len(formation.vessels) <= codec.TRUTH_STATES_MAX_VESSELS)
        self._leaders_followed: set[str] | None = None  # states_from_truth: the leaders subscribed to (once started)

    def _channel(self, spec: ChannelSpec) -> int:
        channel = self._channels.get(spec.topic)
        if channel is None:
            if spec.schema_name not in self._schemas:
                self._schemas[spec.schema_name] = self.writer.register_schema(
                    name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema)
            metadata = dict(spec.metadata)
            if metadata.get("kind") == "state" and self.state_every > 1:
                metadata["every"] = str(self.state_every)  # the ticks kept: every n-th (lockstep)
            channel = self.writer.register_channel(topic=spec.topic, message_encoding=spec.encoding,
                                                   schema_id=self._schemas[spec.schema_name], metadata=metadata)
            self._channels[spec.topic] = channel
        return channel

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        if self.state_every > 1 and key.endswith("/state") and not self.keeps(payload):
            self.sampled_out += 1
            return
        self._inbox.append((key, payload, time.time_ns()))
        if len(self._inbox) >= WAKE_AT:  # else the loop takes what came every WRITE_EVERY_S: few wake-ups
            self._arrived.set()

    def keeps(self, payload: bytes) -> bool:
        """Lockstep: whether a state is of a tick the recording keeps (one whose tick is a multiple of
        `state_every`); a payload that is not a state is kept, for the decoder to count."""
        try:
            seq = msgpack.unpackb(payload)[4]  # ["S", version, id, epoch, seq, ...] (swarm.wire.codec)
        except Exception:
            return True
        return type(seq) is not int or seq % self.state_every == 0

    def _write_queued(self) -> None:
        while self._inbox:
            key, payload, arrived = self._inbox.popleft()
            try:
                msg = codec.decode(payload)
            except codec.WireError:
                self.rejected += 1
                continue
            if self.states_from_truth and isinstance(msg, codec.WorldTruth):
                for record in msg.records:
                    if record.state_payload is not None:
                        self._write_state(record.id, record.state_payload, arrived)
            self._write(self.bridge.accept(key, msg, arrived), arrived)
            if self.states_from_truth and isinstance(msg, codec.FormationMessage):
                self._follow_leaders()  # a new version may name a new virtual leader

    def _write_state(self, vessel_id: str, payload: bytes, arrived: int) -> None:
        """A vessel's state carried in the world's truth, kept and written as if it had come on its key."""
        if not self.keeps(payload):
            self.sampled_out += 1
            return
        try:
            state = codec.decode(payload, "S", vessel_id)
        except codec.WireError:
            self.rejected += 1
            return
        self._write(self.bridge.accept(keys.state(self.fleet, vessel_id), state, arrived), arrived)

    def _follow_leaders(self) -> None:
        """Subscribe to the state of every virtual leader of the formation not subscribed to yet."""
        if self._leaders_followed is None:  # not started
            return
        for leader in sorted(self.bridge.leader_ids - self._leaders_followed):
            self._leaders_followed.add(leader)
            self._declared.add(self.session.declare_subscriber(keys.state(self.fleet, leader),
                                                                  direct(self._on_sample)))

    def _write(self, outs: list[Out], arrived: int) -> None:
        for out in outs:
            self.writer.add_message(channel_id=self._channel(out.channel), log_time=out.log_time_ns,
                                    publish_time=arrived, data=out.data, sequence=self.count)
            self.count += 1

    def start(self) -> None:
        f = self.fleet
        wanted: tuple[str, ...]
        if self.states_from_truth:  # everything of the vessel keys but the vessels' states, and the leaders'
            wanted = (keys.all_telemetry(f), keys.all_alerts(f), keys.world_truth(f))
        else:
            wanted = (keys.all_vessel_keys(f),)
        for key in (*wanted, keys.formation(f), keys.sim_clock(f), keys.all_contacts(f)):
            self._declared.add(self.session.declare_subscriber(key, direct(self._on_sample)))
        if self.states_from_truth:
            self._leaders_followed = set()
            self._follow_leaders()
        self._declared.add(self.session.liveliness().declare_token(keys.alive(self.fleet, RECORDER_ID)))

    def _fetch_formation(self) -> None:
        """The supervisor's put may have gone before this recorder subscribed: ask for it."""
        for reply in self.session.get(keys.formation(self.fleet), timeout=1.0):
            if reply.ok is not None and not self.has_formation:
                self._on_sample(reply.ok)
                return

    @property
    def has_formation(self) -> bool:
        return keys.formation(self.fleet) in self._channels

    def run(self, stop: threading.Event) -> None:
        try:
            attempts = 0
            next_fetch = time.monotonic() + 0.2
            while not stop.is_set():
                self._arrived.wait(WRITE_EVERY_S)
                self._arrived.clear()
                self._write_queued()
                if not self.has_formation and attempts < 100 and time.monotonic() >= next_fetch:
                    attempts += 1
                    self._fetch_formation()
                    next_fetch = time.monotonic() + 0.2
        finally:
            self._declared.close()
            self._write_queued()
            self._write(self.bridge.flush(), time.time_ns())
            self.writer.finish()
            self._file.close()
