"""A vessel node's lockstep tick source: tick k once the world's navigation for k, every leader's
state for k and, on the tick after a sampling tick, the world's traffic advisories of it are in
(DESIGN.md, lockstep). Gives up after `timeout_s` without progress; then shuts the node down."""

from __future__ import annotations

import threading
from typing import Any

from swarm.core.bus import LockstepSource


def run_lockstep(node: Any, stop: threading.Event, source: LockstepSource, timeout_s: float = 30.0) -> None:
    """Tick `node` (a `swarm.core.node.NodeCore`, which calls this) in lockstep with the world (see the
    module docstring)."""
    source.notify(node.arrived)  # one event for navigation and leader states
    node.traffic.lockstep = True
    node.publication.states_in_acts = True  # the world's truth carries our states to the recorder
    node.bus.wait_for(node.relation.live.current.followers_of(node.vessel_id), stop)  # our first state is not lost
    k = 0
    try:
        while not stop.is_set():
            deadline = node.clock() + timeout_s
            while not stop.is_set():
                nav = source.latest
                k = max(k, nav.tick if nav is not None else k)  # a boat that rejoins starts at the world's tick
                node.arrived.awaiting = (lambda k=k: node.ready_for(source.latest, k))  # wake once tick k can go
                if node.ready_for(nav, k) and nav is not None and not node.follow_live(nav.tick * node.period):
                    break  # (a switch at this tick waits again, for the new leaders' states of it)
                if node.clock() > deadline:
                    missing = [s.id for s in node.active if k not in s.by_seq]
                    wanted = [*(["navigation"] if nav is None or nav.tick < k else []),
                              *([f"states of {', '.join(missing)}"] if missing else []),
                              *([f"traffic advisories of tick {k - 1}"] if not node.traffic.ready(k) else [])]
                    node._alert("error", "lockstep.timeout", f"tick {k}: no {' or '.join(wanted)}")
                    return
                node.arrived.wait(0.05)  # (taking the wake-up clears it)
            if stop.is_set():
                break
            nav = source.latest
            assert nav is not None
            k = nav.tick
            leaders = tuple(s.exact_at(k) if s.alive or k in s.by_seq else None for s in node.active)
            ages = {s.id: 0.0 for s in node.active}
            node.step(k * node.period, source.take(nav), leaders, ages, seq=k)
            if node.traffic.lockstep_from is None:
                node.traffic.lockstep_from = k  # from here on each sampling tick's advisories are awaited
            k += 1
    finally:
        node.shutdown()
