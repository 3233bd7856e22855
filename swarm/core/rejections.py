"""Payloads refused: counted always, told to the crew at most once a while per key.

A vessel node drops a payload it cannot decode (a state, an advisory, an announcement: malformed,
of another wire version, too large), or a state stamped further ahead of its clock than the clock
bound, and counts it in its telemetry. A count alone is seen by
nobody, so the node also raises an `input.rejected` alert naming the key, how many payloads it
dropped there since the last alert for that key, and why the last one was dropped; at most one per
key every `every_s`, however many arrive, so that a flood of garbage cannot become a flood of alerts.

`note` is called from the transport's thread (states, advisories) and the tick (announcements), `due` on
the tick: a lock keeps them apart.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

REJECTED_EVERY_S = 10.0  # at most one `input.rejected` alert per key this often [s]


@dataclass
class _Key:
    count: int = 0  # dropped since the last alert
    reason: str = ""  # why the last one was dropped
    told_at: float | None = None  # when the last alert was raised (the node's monotonic clock)


class Rejections:
    """The undecodable payloads of each key, and when to say so (see the module docstring)."""

    def __init__(self, every_s: float = REJECTED_EVERY_S) -> None:
        self.every_s = every_s
        self._keys: dict[str, _Key] = {}
        self._lock = threading.Lock()

    def note(self, key: str, reason: str) -> None:
        """A payload on `key` dropped, for `reason` (from any thread)."""
        with self._lock:
            entry = self._keys.setdefault(key, _Key())
            entry.count += 1
            entry.reason = reason

    def due(self, now: float) -> list[str]:
        """The alerts to raise at `now`: one sentence per key with drops not yet told, where the
        last alert for it is at least `every_s` old."""
        out = []
        with self._lock:
            for key, entry in self._keys.items():
                if entry.count and (entry.told_at is None or now - entry.told_at >= self.every_s):
                    since = "" if entry.told_at is None else f" in the last {now - entry.told_at:.0f} s"
                    out.append(f"{entry.count} payload(s) on {key} were dropped{since} (the last: {entry.reason})")
                    entry.count, entry.told_at = 0, now
        return out
