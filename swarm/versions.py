"""The supervisor's versions of the formation: repairs it announces, and new versions an operator
applies (`swarm formation apply FILE --fleet NAME`).

The supervisor keeps the same `formation_config.live.LiveFormation` as every node. Its clock is the
fleet's synchronised clock (wall time), or the run's clock where the request gives one (`at`, the
lockstep world's simulated time), so that a switch time means the same moment to every node.

- **Repair.** A vessel whose presence has gone is lost; once the formation's `repair_delay_s` has
  passed the supervisor repairs its graph by the rule every node applies on its own, raises a
  `formation.version` alert naming what changed, and serves the repaired version (the file, the
  version number and the changes that made it, which a late joiner replays).
- **Apply.** A request carries a formation file's text. The supervisor runs every check on it
  (`swarm formation check`), that it is for this fleet, and the transition check (the straight
  paths from where the boats are to their new slots keep the minimum separation). Refused, it
  answers with the findings and nothing changes. Accepted, it announces the version with a switch
  time `SWITCH_DELAY_S` ahead on the formation key; every vessel switches at that moment.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from formation_config.fileformat import parse_formation
from formation_config.live import SWITCH_DELAY_S, LiveFormation, LogEntry
from formation_config.model import Formation
from swarm import codec, keys
from swarm.keys import SUPERVISOR_ID
from swarm.session import MAX_MESSAGE_BYTES, wait_for_tokens
from vessel.errors import SwarmError
from vessel.model.dynamics import HullState
from vessel.model.geometry import control_point

MAX_REQUEST = MAX_MESSAGE_BYTES  # bytes of an apply request: a larger one is dropped by zenoh as it arrives
# The bytes of a version's formation file: its announcement must fit the codec's MAX_PAYLOAD (every
# vessel refuses a larger one), with room for the changes that later repairs add to it.
MAX_FORMATION_BYTES = codec.MAX_PAYLOAD - 8 * 1024


def too_large(text: str) -> str | None:
    """Why a formation file is too large to be a version of a running fleet; None when it is not."""
    size = len(text.encode("utf-8"))
    if size <= MAX_FORMATION_BYTES:
        return None
    return (f"the formation file is {size} bytes, and a version announced to the fleet carries at most "
            f"{MAX_FORMATION_BYTES} (every vessel would refuse it): shorten its comments")


def apply_request(text: str, at: float | None = None) -> bytes:
    """The payload of an apply query: the formation file's text, and the run's time for lockstep."""
    return json.dumps({"toml": text, **({} if at is None else {"at": at})}).encode("utf-8")


def ask_apply(session: zenoh.Session, fleet: str, text: str, timeout_s: float,
              at: float | None = None) -> dict[str, Any] | None:
    """Ask the supervisor to apply `text`; its answer (None: no answer within `timeout_s`). The
    query waits for the supervisor's token first: its queryable travels ahead of it, so that the one
    request (it is not repeated: applying is not idempotent) is not lost on a session just opened."""
    problem = too_large(text)
    if problem:  # refused here as the supervisor would: a request over MAX_REQUEST would not even arrive
        return {"accepted": False, "findings": [problem]}
    if not wait_for_tokens(session, [keys.alive(fleet, SUPERVISOR_ID)], threading.Event(), timeout_s):
        return None
    for reply in session.get(keys.formation_apply(fleet), payload=apply_request(text, at), timeout=timeout_s):
        if reply.ok is not None:
            try:
                answer = json.loads(reply.ok.payload.to_bytes())
            except ValueError:
                continue
            if isinstance(answer, dict):
                return answer
    return None


@dataclass
class Versions:
    """The live formation the supervisor serves (see the module docstring)."""

    formation: Formation
    text: str
    wall_clock: Callable[[], float]
    live: LiveFormation = field(init=False)
    base_text: str = field(init=False)

    def __post_init__(self) -> None:
        self.live = LiveFormation(self.formation, self.formation)
        self.base_text = self.text
        self._texts: dict[int, str] = {}  # id of an announced formation -> its file's text
        self._lock = threading.Lock()
        self._heard: list[str] = []
        self._back: list[str] = []

    def message(self, switch_at: float = 0.0) -> codec.FormationMessage:
        """The version in force, as served to a late joiner (and put when it changes)."""
        return codec.FormationMessage(self.formation.fleet, self.base_text, self.live.version, switch_at,
                                      tuple(self.live.changes))

    def gone(self, node_id: str) -> None:
        self._heard.append(node_id)

    def back(self, node_id: str) -> None:
        """A lost vessel's presence is back: it joins at the free slot the join rule gives."""
        self._back.append(node_id)

    def tick(self) -> list[LogEntry]:
        """Losses heard and repairs or switches due now; what changed (the alerts to raise)."""
        with self._lock:
            t = self.wall_clock()
            heard, self._heard = self._heard, []
            for node in heard:
                if node in {v.id for v in self.live.current.vessels}:
                    self.live.lose(node, t)
            back, self._back = self._back, []
            for node in back:
                if node in self.live.lost_at:
                    self.live.restart(node, t)
            seen = len(self.live.log)
            self.live.tick(t)
            if self.live.base is not None and id(self.live.base) in self._texts:
                self.base_text = self._texts.pop(id(self.live.base))
            return self.live.log[seen:]

    def apply(self, payload: bytes,
              states: Mapping[str, HullState]) -> tuple[dict[str, Any], codec.FormationMessage | None]:
        """An apply request: the answer (JSON-able) and, when accepted, the announcement to put."""
        try:
            if len(payload) > MAX_REQUEST:
                raise ValueError(f"the request is {len(payload)} bytes, over {MAX_REQUEST}")
            request = json.loads(payload.decode("utf-8"))
            text, at = request["toml"], request.get("at")
            if not isinstance(text, str) or not (at is None or isinstance(at, (int, float))):
                raise ValueError("wants {'toml': text, 'at': seconds or absent}")
        except (ValueError, KeyError, TypeError, UnicodeDecodeError) as exc:
            return {"accepted": False, "findings": [f"the request is not an apply request: {exc}"]}, None
        if too_large(text):
            return {"accepted": False, "findings": [str(too_large(text))]}, None
        try:
            new = parse_formation(text, "the applied formation", Path.cwd())
        except SwarmError as exc:
            return {"accepted": False, "findings": [str(exc)]}, None
        with self._lock:
            t = self.wall_clock() if at is None else float(at)
            points = {vid: control_point(s, self.live.original.control_distance(vid)) for vid, s in states.items()
                      if vid in {v.id for v in self.live.original.vessels} and vid not in self.live.lost_at}
            version = self.live.version + 1
            accepted = self.live.apply(new, t, points)
            said = self.live.log[-1].text
            if not accepted:
                return {"accepted": False, "version": version, "findings": [said]}, None
            self._texts[id(new)] = text
            switch_at = t + SWITCH_DELAY_S
            return ({"accepted": True, "version": version, "switch_at": switch_at, "text": said},
                    codec.FormationMessage(new.fleet, text, version, switch_at, ()))
