"""A follower's leaders as its node keeps them: the newest state of each, and how the relation sees it.

`seen_leader` is the one place where a leader's state and reference become what the follower's
relation measures from (`vessel.model.reference.leader_view`), carried forward over the state's age;
the node and both simulation engines call it, so that they see the same numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from formation_config.references import advanced, from_numbers
from formation_config.references import kinematics as ref_kinematics
from formation_config.steady import NodeJet
from swarm import codec
from swarm.core.sequence import SequenceGate
from vessel.model.dynamics import BodyAcceleration, HullState
from vessel.model.geometry import PointKinematics, leader_kinematics
from vessel.model.prediction import predict
from vessel.model.reference import leader_view

Seen = tuple[PointKinematics, NodeJet | None, PointKinematics]
"""A leader as the relation sees it, its reference, and its hull as measured (for giving way)."""


def seen_leader(state: HullState, accel: BodyAcceleration, ref: tuple[float, ...] | None, age_s: float,
                d_m: float, feedback: float = 1.0) -> Seen:
    """A leader as its follower's relation sees it (`vessel.model.reference.leader_view`) and its
    reference, both carried `age_s` after its state: the measurement at constant velocity
    (`vessel.model.prediction`), the reference along its Taylor series. Both engines and the node
    call this, so that they see the same numbers. The third element is the measured hull, carried
    the same way: where the boat is and how it moves, which giving way needs."""
    measured = predict(leader_kinematics(state, accel), age_s)
    node = None if ref is None else advanced(from_numbers(ref), age_s)
    return leader_view(measured, None if node is None else ref_kinematics(node), d_m, feedback), node, measured


@dataclass
class LeaderSlot:
    """The newest accepted state of one leader and when it arrived (monotonic seconds); `gate`
    decides which states are accepted (`swarm.core.sequence`)."""

    id: str
    state: codec.VesselState | None = None
    received: float = -math.inf
    alive: bool = True
    stale: bool = True
    changed_at: float = -math.inf
    by_seq: dict[int, codec.VesselState] = field(default_factory=dict)  # lockstep: the last few, by tick

    d_m: float = 0.0  # the leader's control-point distance (0 for a virtual leader)
    feedback: float = 1.0  # the follower's share of the leader's deviation it answers
    gate: SequenceGate = field(default_factory=lambda: SequenceGate(0.1))

    def _seen(self, s: codec.VesselState, age_s: float) -> Seen:
        return seen_leader(s.state, s.accel, s.ref, age_s, self.d_m, self.feedback)

    def exact_at(self, seq: int) -> Seen | None:
        """The leader and its reference exactly as its state of tick `seq` gives them (lockstep)."""
        s = self.by_seq.get(seq)
        return None if s is None else self._seen(s, 0.0)

    def kinematics(self, now: float) -> Seen | None:
        """The leader and its reference predicted to `now` from its last state (constant velocity
        for the measurement, `vessel.model.prediction`; the reference along its Taylor series)."""
        s = self.state
        return None if s is None else self._seen(s, max(0.0, now - self.received))
