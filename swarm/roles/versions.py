"""The supervisor's versions on Zenoh: an operator's apply request (`swarm formation apply FILE --fleet
NAME`, `ask_apply`), and the supervisor's side of it, which answers off zenoh's thread (`ApplyChecker`).

What a version is, how a repair comes about and how a request is checked is the core's
(`swarm.core.versions`): this module only carries the request and its answers.
"""

from __future__ import annotations

import contextlib
import json
import threading
from collections.abc import Callable
from typing import Any

import zenoh

from swarm.core.versions import APPLY_BUDGET_S, apply_request, too_large
from swarm.core.worker import Worker
from swarm.runtime.session import wait_for_tokens
from swarm.wire import keys
from swarm.wire.keys import SUPERVISOR_ID


def ask_apply(session: zenoh.Session, fleet: str, text: str, timeout_s: float,
              at: float | None = None) -> dict[str, Any] | None:
    """Ask the supervisor to apply `text`; its answer (None: no supervisor within `timeout_s`; once
    it has said it is checking, its verdict is waited for up to its budget). The
    query waits for the supervisor's token first: its queryable travels ahead of it, so that the one
    request (it is not repeated: applying is not idempotent) is not lost on a session just opened."""
    problem = too_large(text)
    if problem:  # refused here as the supervisor would: a request over its MAX_REQUEST would not even arrive
        return {"accepted": False, "findings": [problem]}
    if not wait_for_tokens(session, [keys.alive(fleet, SUPERVISOR_ID)], threading.Event(), timeout_s):
        return None
    # The supervisor answers at once that it is checking, then with the verdict, within its budget:
    # every reply is read (zenoh's consolidation would keep one), the verdict waited for that long.
    checking = False
    for reply in session.get(keys.formation_apply(fleet), payload=apply_request(text, at),
                             timeout=timeout_s + APPLY_BUDGET_S + 5.0, consolidation=zenoh.ConsolidationMode.NONE):
        if reply.ok is not None:
            try:
                answer = json.loads(reply.ok.payload.to_bytes())
            except ValueError:
                continue
            if isinstance(answer, dict) and answer.get("checking"):
                checking = True
            elif isinstance(answer, dict):
                return answer
    if checking:
        return {"accepted": False, "findings": [f"the supervisor was still checking after {APPLY_BUDGET_S + 5:g} s, "
                                                "over its budget: see 'swarm status' for the version in force"]}
    return None


APPLIES_QUEUED = 4  # apply requests waiting for the checker at most; one more is refused at once
CHECKING = json.dumps({"checking": True}).encode("utf-8")  # the first answer to an apply request


class ApplyChecker:
    """Apply requests answered off zenoh's callback thread: the query is told "checking" at once and
    queued (`swarm.core.worker.Worker`, at most APPLIES_QUEUED: one more is refused at once); the
    worker takes each in turn to `answer` (payload -> the verdict's bytes), replies with it and ends
    the query. The client waits for the verdict up to `APPLY_BUDGET_S`."""

    def __init__(self, key: str, answer: Callable[[bytes], bytes]) -> None:
        self.key = key
        self.answer = answer
        self._worker: Worker[tuple[zenoh.Query, bytes]] = Worker("apply-checker", self._check, APPLIES_QUEUED,
                                                                 drop="newest")

    def close(self) -> None:
        self._worker.close()

    def on_query(self, query: zenoh.Query) -> None:
        query.reply(self.key, CHECKING)
        if self._worker.offer((query, query.payload.to_bytes() if query.payload is not None else b"")) is not None:
            query.reply(self.key, json.dumps({"accepted": False, "findings": [
                f"{APPLIES_QUEUED} requests wait already: ask again later"]}).encode("utf-8"))
            query.drop()

    def _check(self, item: tuple[zenoh.Query, bytes]) -> None:
        query, payload = item
        try:
            verdict = self.answer(payload)
            with contextlib.suppress(zenoh.ZError):
                query.reply(self.key, verdict)
        finally:
            query.drop()
