"""The supervisor's versions of the formation: repairs it announces, and new versions an operator
applies (`swarm formation apply FILE --fleet NAME`, `swarm.roles.versions.ask_apply`).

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
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from formation_config.fileformat import parse_formation
from formation_config.live import SWITCH_DELAY_S, LiveFormation, LogEntry
from formation_config.model import Formation
from swarm.wire import codec
from vessel.errors import SwarmError
from vessel.model.dynamics import HullState
from vessel.model.geometry import control_point

APPLY_BUDGET_S = 20.0  # the longest the supervisor checks a version; the client waits this long for the answer
# The bytes of an apply request read at most: as many as a Zenoh session reassembles
# (`swarm.runtime.session.MAX_MESSAGE_BYTES`, which tests/test_safety.py holds equal to it), so that
# a larger one is dropped as it arrives.
MAX_REQUEST = 2 * codec.MAX_PAYLOAD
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

    def apply(self, payload: bytes, states: Mapping[str, HullState], clock: Callable[[], float] = time.monotonic,
              budget_s: float = APPLY_BUDGET_S) -> tuple[dict[str, Any], codec.FormationMessage | None]:
        """An apply request: the answer (JSON-able) and, when accepted, the announcement to put. A
        request whose checks took longer than `budget_s` (on `clock`, from now) is refused whatever
        they found: the operator's client waits for the answer that long, and no longer."""
        started = clock()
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
            version = self.live.next_version()
            problems = self.live.problems_of(new, t, points)
            took = clock() - started
            if took > budget_s:
                problems = [f"its checks took {took:.1f} s, over the supervisor's budget of {budget_s:g} s"]
            accepted = self.live.apply(new, t, points, problems)
            said = self.live.log[-1].text
            if not accepted:
                return {"accepted": False, "version": version, "findings": [said]}, None
            self._texts[id(new)] = text
            switch_at = t + SWITCH_DELAY_S
            return ({"accepted": True, "version": version, "switch_at": switch_at, "text": said},
                    codec.FormationMessage(new.fleet, text, version, switch_at, ()))
