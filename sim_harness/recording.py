"""Reading a recording back: the messages of an MCAP file, grouped by vessel and kind.

The file is read front to back as a stream of records (`mcap.stream_reader.StreamReader`), never
through its summary or index, and never in log-time order: a recorder that was killed or a file
cut short has no summary, and the pairing of messages (`sim_harness.ticks`) goes by the tick,
sequence and time fields inside the messages, whatever the log times are (wall or simulated).
Whatever follows the last whole record of a cut file is counted and reported, not raised.

Channels are recognised by their topic's ending (see `swarm.wire.keys`); channels in an encoding other
than JSON (pictures for a viewer, say) are left alone.
"""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Channel, DataEnd, Footer, Header, Message
from mcap.stream_reader import StreamReader

from formation_config.fileformat import parse_formation
from formation_config.model import Formation
from vessel.errors import InputError

Decoded = dict[str, Any]
Progress = Callable[[int, int], None]
"""Called with (bytes read, bytes in the file) now and then while a recording is read."""

KINDS = {"/state": "states", "/telemetry": "telemetry", "/truth/hull": "hulls",
         "/truth/actuators": "actuators", "/truth/record": "records", "/alert": "alerts"}


@dataclass
class Recording:
    """A recording's formation and messages (decoded JSON, in file order) per vessel or leader id.

    `hulls` and `actuators` are the world's true hulls and actuators of each lockstep tick, `records`
    the act it recorded of each vessel's tick (its command, mode, outputs, reference: present only in
    lockstep simulations; one truth message a tick, or older recordings' channel per vessel and
    part). `finished` says whether the file ends with its summary and footer (a recorder that
    stopped cleanly); `unread_bytes` is what follows the last whole record."""

    path: Path
    formation: Formation
    states: dict[str, list[Decoded]] = field(default_factory=dict)
    telemetry: dict[str, list[Decoded]] = field(default_factory=dict)
    hulls: dict[str, list[Decoded]] = field(default_factory=dict)
    actuators: dict[str, list[Decoded]] = field(default_factory=dict)
    alerts: dict[str, list[Decoded]] = field(default_factory=dict)
    records: dict[str, list[Decoded]] = field(default_factory=dict)
    finished: bool = False
    size_bytes: int = 0
    unread_bytes: int = 0
    stop_reason: str = ""
    undecodable: int = 0
    state_every: int = 1  # lockstep: the states kept are those of every n-th tick (the state channels' `every`)

    def notes(self) -> list[str]:
        """What a reader should know about the file itself (empty for a whole, clean file)."""
        out = []
        if not self.finished:
            what = (f"its last {self.unread_bytes} of {self.size_bytes} bytes are not a whole record"
                    if self.unread_bytes else "it ends after a whole record")
            out.append(f"the recording has no summary (its recorder did not finish: it was stopped hard "
                       f"or the file was cut); {what}, and were left out")
        if self.undecodable:
            out.append(f"{self.undecodable} messages were not valid JSON and were left out")
        return out


TRUTH_PARTS = ("hulls", "actuators", "records")
"""A lockstep world's truth of one tick (`swarm/<fleet>/vessel/world/truth`, one message a tick):
its lists, each kept per vessel as the channels of one vessel and part were (older recordings)."""


def _kind(topic: str) -> str | None:
    if topic.endswith("/formation"):
        return "formation"
    if topic.endswith("/world/truth"):
        return "truth"
    for ending, kind in KINDS.items():
        if topic.endswith(ending):
            return kind
    return None


def read_recording(path: Path, progress: Progress | None = None) -> Recording:
    """Every state, telemetry, truth and alert message of the MCAP file at `path`, with its formation.

    Raises InputError (one sentence) for a file that is missing, is not MCAP, or holds no formation."""
    if not path.is_file():
        raise InputError(f"recording '{path}' does not exist")
    size = path.stat().st_size
    channels: dict[int, str | None] = {}
    groups: dict[str, dict[str, list[Decoded]]] = {kind: {} for kind in KINDS.values()}
    formation_text: str | None = None
    finished = False
    undecodable = 0
    stop_reason = ""
    last_whole = 0
    header = False
    state_every = 1
    with path.open("rb") as fh:
        records = iter(StreamReader(fh, skip_magic=False, emit_chunks=False).records)
        next_note = 1 << 20
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except (McapError, struct.error, zlib.error, EOFError, ValueError, UnicodeDecodeError) as exc:
                if not header:
                    raise InputError(f"'{path}' is not an MCAP recording (no MCAP header at its start)") from None
                stop_reason = f"{type(exc).__name__} {exc}".strip()  # a cut file ends mid-record
                break
            last_whole = fh.tell()
            if progress is not None and last_whole >= next_note:
                progress(last_whole, size)
                next_note = last_whole + (1 << 20)
            header = header or isinstance(record, Header)
            if isinstance(record, Channel):
                channels[record.id] = _kind(record.topic) if record.message_encoding == "json" else None
                if channels[record.id] == "states" and str(record.metadata.get("every", "1")).isdigit():
                    state_every = max(state_every, int(record.metadata.get("every", "1")))
            elif isinstance(record, Message):
                kind = channels.get(record.channel_id)
                if kind is None:
                    continue
                try:
                    data = json.loads(record.data)
                except (ValueError, UnicodeDecodeError):
                    undecodable += 1
                    continue
                if kind == "formation":
                    formation_text = formation_text or data.get("toml")
                elif kind == "truth" and isinstance(data, dict):
                    for part in TRUTH_PARTS:
                        for item in data.get(part) or ():
                            if isinstance(item, dict) and isinstance(item.get("id"), str):
                                groups[part].setdefault(item["id"], []).append(item)
                            else:
                                undecodable += 1
                elif isinstance(data, dict) and isinstance(data.get("id"), str):
                    groups[kind].setdefault(data["id"], []).append(data)
                else:
                    undecodable += 1
            elif isinstance(record, DataEnd | Footer):
                finished = True
    if progress is not None:
        progress(size, size)
    if formation_text is None:
        raise InputError(f"recording '{path}' holds no formation (was the supervisor running?)")
    return Recording(path, parse_formation(formation_text, f"{path}:formation"), groups["states"],
                     groups["telemetry"], groups["hulls"], groups["actuators"], groups["alerts"], groups["records"],
                     finished, size, 0 if finished else size - last_whole, stop_reason, undecodable, state_every)


def read_mcap(path: Path) -> tuple[Formation, dict[str, list[Decoded]], dict[str, list[Decoded]]]:
    """The formation and, per id, its states and telemetry (each a list of decoded messages)."""
    rec = read_recording(path)
    return rec.formation, rec.states, rec.telemetry
