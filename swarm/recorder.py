"""`swarm record -o run.mcap`: every state, telemetry, alert and the formation of a fleet into MCAP
(the simulation's own nav, act and clock keys are left out; the world writes its own series).

Messages are stored as JSON (the decoded msgpack), one channel per key, with a JSON schema per
message type, so that Foxglove and the `mcap` tools open them. The writer is chunked (64 KiB) and
indexed: a recorder killed mid-run loses at most its last chunk; a clean stop (SIGINT/SIGTERM)
writes the summary and index.
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
import time
from pathlib import Path
from typing import IO, Any

import zenoh
from mcap.writer import CompressionType, Writer

from swarm import codec, keys
from swarm.session import direct

RECORDER_ID = "recorder"
SCHEMAS = {
    "S": "swarm.VesselState", "T": "swarm.Telemetry", "A": "swarm.Alert", "F": "swarm.Formation",
    "N": "swarm.Nav", "X": "swarm.Act", "Z": "swarm.Clock",
}


TAGS: dict[type, str] = {codec.VesselState: "S", codec.Telemetry: "T", codec.Alert: "A",
                         codec.FormationMessage: "F", codec.Nav: "N", codec.Act: "X", codec.Clock: "Z"}


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


class Recorder:
    def __init__(self, session: zenoh.Session, fleet: str, path: Path,
                 chunk_bytes: int = 64 * 1024) -> None:
        self.session = session
        self.fleet = fleet
        self.path = path
        self._file: IO[bytes] = path.open("wb")
        self.writer = Writer(self._file, chunk_size=chunk_bytes, compression=CompressionType.NONE)
        self.writer.start(profile="", library="usv-swarm")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._lock = threading.Lock()
        self._declared: list[Any] = []
        self.count = 0
        self.rejected = 0

    def _channel(self, key: str, tag: str) -> int:
        if key not in self._channels:
            if tag not in self._schemas:
                self._schemas[tag] = self.writer.register_schema(
                    name=SCHEMAS[tag], encoding="jsonschema",
                    data=json.dumps({"type": "object", "title": SCHEMAS[tag]}).encode())
            self._channels[key] = self.writer.register_channel(topic=key, message_encoding="json",
                                                               schema_id=self._schemas[tag])
        return self._channels[key]

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            msg = codec.decode(sample.payload.to_bytes())
        except codec.WireError:
            self.rejected += 1
            return
        tag = TAGS.get(type(msg))
        if tag is None:  # commands and acks travel as queries, not samples
            return
        data = json.dumps(_clean(codec.flat(msg))).encode()
        now = time.time_ns()
        with self._lock:
            if self._file.closed:
                return
            self.writer.add_message(channel_id=self._channel(key, tag), log_time=now, publish_time=now,
                                    data=data, sequence=self.count)
            self.count += 1

    def start(self) -> None:
        for key in (f"swarm/{self.fleet}/vessel/**", keys.formation(self.fleet)):
            self._declared.append(self.session.declare_subscriber(key, direct(self._on_sample)))
        self._declared.append(self.session.liveliness().declare_token(keys.alive(self.fleet, RECORDER_ID)))

    def _fetch_formation(self) -> None:
        """The supervisor's put may have gone before this recorder subscribed: ask for it."""
        for reply in self.session.get(keys.formation(self.fleet), timeout=1.0):
            if reply.ok is not None and not self.has_formation:
                self._on_sample(reply.ok)

    @property
    def has_formation(self) -> bool:
        return keys.formation(self.fleet) in self._channels

    def run(self, stop: threading.Event) -> None:
        try:
            attempts = 0
            while not stop.wait(0.2):
                if not self.has_formation and attempts < 100:
                    attempts += 1
                    self._fetch_formation()
        finally:
            for item in reversed(self._declared):
                with contextlib.suppress(Exception):
                    item.undeclare()
            with self._lock:
                self.writer.finish()
                self._file.close()
