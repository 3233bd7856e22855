"""Which controller runs in which mode and scheme: one table, one line per controller.

The stack (`vessel.control.stack`) asks the table for the controller of the mode it is in and the
relation's scheme; a mode with no entry runs `Neutral` (thrust off, rudder centred). A mode whose
entry is missing is also never entered where the mode machine has a choice: without a formation
entry the follower keeps course in init (the paper's first 30 s, `--controller pid`).

Adding a controller is one module with a factory taking a `ControlContext` and one line here (or a
`with_entry` on a table of one's own, as the tests do).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from vessel.control.base import ControllerFactory, Neutral
from vessel.control.failsafe import Failsafe
from vessel.control.followers import CourseKeeper, OneLeaderFallback, SlidingModeFollower
from vessel.control.modes import Mode
from vessel.control.rejoin import Rejoin
from vessel.control.transition import Transition
from vessel.model.relation import Scheme

Key = tuple[Mode, Scheme]


@dataclass(frozen=True, slots=True)
class ControlTable:
    """An immutable map from (mode, scheme) to a controller factory."""

    entries: Mapping[Key, ControllerFactory]

    def factory(self, mode: Mode, scheme: Scheme) -> ControllerFactory:
        """The factory for this mode and scheme; `Neutral` where the table has none."""
        return self.entries.get((mode, scheme), Neutral)

    def has(self, mode: Mode, scheme: Scheme) -> bool:
        return (mode, scheme) in self.entries

    def with_entry(self, mode: Mode, scheme: Scheme, factory: ControllerFactory) -> ControlTable:
        """A new table with `factory` for (mode, scheme)."""
        return ControlTable(MappingProxyType({**self.entries, (mode, scheme): factory}))

    def without(self, mode: Mode) -> ControlTable:
        """A new table with no controller for `mode` in any scheme."""
        return ControlTable(MappingProxyType({k: f for k, f in self.entries.items() if k[0] is not mode}))


PAPER = ControlTable(MappingProxyType({
    (Mode.INIT, "l-l"): CourseKeeper,
    (Mode.INIT, "l-psi"): CourseKeeper,
    (Mode.FORMATION, "l-l"): SlidingModeFollower,
    (Mode.FORMATION, "l-psi"): SlidingModeFollower,
    (Mode.DEGRADED, "l-l"): OneLeaderFallback,
    (Mode.REJOIN, "l-l"): Rejoin,
    (Mode.REJOIN, "l-psi"): Rejoin,
    (Mode.TRANSITION, "l-l"): Transition,
    (Mode.TRANSITION, "l-psi"): Transition,
    (Mode.FAILSAFE, "l-l"): Failsafe,
    (Mode.FAILSAFE, "l-psi"): Failsafe,
}))
"""The paper's stack: course keeping at start-up, then the sliding-mode law on the relation, the
rejoin manoeuvre where that law cannot hold the slot, the transition to a new slot when the
relation changes in formation, and the formation file's failsafe action (hold, return or drift)."""

COURSE_KEEPING_ONLY = (PAPER.without(Mode.FORMATION).without(Mode.DEGRADED).without(Mode.REJOIN)
                       .without(Mode.TRANSITION))
"""Course keeping throughout (the paper's first phase on its own, for comparison)."""

TABLES: Mapping[str, ControlTable] = MappingProxyType({"smc": PAPER, "pid": COURSE_KEEPING_ONLY})
"""The tables a user can name (`swarm sim run --controller`)."""
