"""The vessel's mode machine (DESIGN.md): pure logic, one function from (state, inputs) to state.

    idle       nothing commanded: thrust off, rudder centred
    init       PID course keeping to the leaders' speed and heading (Sect. 6.1, as the paper starts)
    formation  sliding-mode formation control, the planner re-seeded on entry
    degraded   an l-l follower that lost one leader holds l-psi on the other
    rejoin     formation cannot hold the slot (an l-l follower near or past the line of its leaders,
               where two distances fix only a mirror pair; or no thrust: the slot is behind, and
               the boat has no reverse): a manoeuvre that keeps steerage way back to a point
               behind the slot, then formation again through the planner
    transition a new relation switched in while in formation (a new version of the formation):
               a straight path to the new slot, every boat over the same time where it can
               (`vessel.control.transition`), then formation from the slot
    failsafe   no usable leader, invalid navigation, singular geometry or a predicted breach of the
               geofence (`vessel.model.fence`): the file's failsafe action,
               hold station by default, or return home, or drift (`vessel.control.failsafe`)
    manual     the card is switched to the radio: command nothing, track, re-seed on return

A vessel the supervisor names to give way (`swarm.core.traffic`: a boat is on a course to pass
too close) leaves formation, transition or degraded for rejoin, whose way to a point astern of the
slot keeps clear of that boat as of its leaders (init where rejoin is not allowed or a leader is
stale); init hands over to rejoin rather than formation, and rejoin does not hand over to
formation, while the advisory holds.

Commands: start (leave idle or a latched abort), hold (course keeping only, no formation until the
next start), stop (back to idle), abort (failsafe, latched until start). Init hands over to
formation once speed and heading are in tune (`converged`) or after `init_timeout_s`, and only with
all leaders fresh and the geometry usable, and only on the right side of the leaders (else into
rejoin). Failsafe that was not commanded recovers through init.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import StrEnum

from vessel.values import quick_init


class Mode(StrEnum):
    IDLE = "idle"
    INIT = "init"
    FORMATION = "formation"
    DEGRADED = "degraded"
    FAILSAFE = "failsafe"
    MANUAL = "manual"
    REJOIN = "rejoin"  # after the paper's, so that the numbers of the others in recorded series stay as they were
    TRANSITION = "transition"


class Command(StrEnum):
    START = "start"
    HOLD = "hold"
    STOP = "stop"
    ABORT = "abort"
    RETURN = "return"  # the operator's: go to the file's home and keep station there, until start


@dataclass(frozen=True, slots=True)
class ModeInputs:
    """What the machine looks at on one tick.

    leaders_fresh: one flag per leader of the follow relation. geometry_ok: det(b_hat) margin and
    the distances are usable. converged: the course keeping has speed and heading in tune.
    """

    t: float
    navigation_ok: bool
    leaders_fresh: tuple[bool, ...]
    geometry_ok: bool = True
    converged: bool = False
    manual_switch: bool = False
    command: Command | None = None
    actuators_ok: bool = True  # the servo card answers (field adapters)
    rejoin: str = ""  # why formation cannot hold the slot now ("" when it can)
    rejoined: bool = False  # the rejoin manoeuvre has reached its point
    switched: str = ""  # a new relation is in force from this tick (`ControlStack.switch`): the way to its slot
    transition_done: bool = False  # the transition's path has reached the new slot
    give_way: str = ""  # the supervisor names a boat this vessel must keep clear of ("" when none)
    breach: str = ""  # the boat's predicted position breaks the geofence's margin ("" when it does not)
    far_behind: str = ""  # a boat that has flown its slot is far behind it: rejoin catches up at its top speed


@dataclass(frozen=True, slots=True)
class ModeConfig:
    init_timeout_s: float = 30.0
    formation_enabled: bool = True  # False: course keeping only (the paper's first 30 s)
    degraded_allowed: bool = True  # l-l followers may fall back to l-psi on one leader
    rejoin_allowed: bool = True  # formation that cannot hold its slot goes to rejoin (else it stays)
    transition_enabled: bool = True  # a new relation in formation flies a transition (else formation re-enters)


@dataclass(frozen=True, slots=True)
class ModeState:
    mode: Mode = Mode.IDLE
    since_s: float = 0.0
    running: bool = False  # a start is in force
    held: bool = False
    latched: bool = False  # failsafe by abort: only start leaves it
    homing: bool = False  # failsafe by the operator's return: home, and only start leaves it
    reason: str = "not started"


def _to(state: ModeState, mode: Mode, t: float, reason: str, **changes: bool) -> ModeState:
    if mode == state.mode and not changes:
        return state
    since = state.since_s if mode == state.mode else t
    return replace(state, mode=mode, since_s=since, reason=reason, **changes)


def _commanded(state: ModeState, cmd: Command | None, t: float) -> ModeState:
    """The operator's command of this tick, taken before anything else."""
    if cmd is Command.STOP:
        return _to(state, Mode.IDLE, t, "stop commanded", running=False, held=False, latched=False, homing=False)
    if cmd is Command.ABORT:
        return _to(state, Mode.FAILSAFE, t, "abort commanded", running=False, held=False, latched=True, homing=False)
    if cmd is Command.RETURN:
        return _to(state, Mode.FAILSAFE, t, "return commanded", running=False, held=False, latched=False, homing=True)
    if cmd is Command.START:
        state = replace(state, running=True, held=False, latched=False, homing=False)
        return _to(state, Mode.INIT, t, "start commanded") if state.mode in (Mode.IDLE, Mode.FAILSAFE) else state
    if cmd is Command.HOLD and state.running:
        state = replace(state, held=True)
        if state.mode in (Mode.FORMATION, Mode.DEGRADED, Mode.REJOIN, Mode.TRANSITION):
            return _to(state, Mode.INIT, t, "hold commanded")
    return state


def next_state(state: ModeState, inputs: ModeInputs, config: ModeConfig = ModeConfig()) -> ModeState:
    """The mode after this tick. Re-seeding on entry to formation or degraded is the caller's,
    who sees `mode` change."""
    t = inputs.t
    state = _commanded(state, inputs.command, t)

    if inputs.manual_switch:
        return _to(state, Mode.MANUAL, t, "card switched to manual")
    if state.mode is Mode.MANUAL:
        state = _to(state, Mode.INIT if state.running else Mode.IDLE, t, "card back to computer")
    if not state.running:
        return state if state.latched or state.homing or state.mode is Mode.IDLE else _to(state, Mode.IDLE, t, "idle")

    fresh = inputs.leaders_fresh
    if not inputs.actuators_ok:
        return _to(state, Mode.FAILSAFE, t, "servo card not answering")
    if not inputs.navigation_ok:
        return _to(state, Mode.FAILSAFE, t, "navigation invalid")
    if inputs.breach:
        return _to(state, Mode.FAILSAFE, t, inputs.breach)
    if not any(fresh):
        return _to(state, Mode.FAILSAFE, t, "no fresh leader")
    all_fresh = all(fresh)
    mode = state.mode
    if mode is Mode.FAILSAFE:
        return _to(state, Mode.INIT, t, "leaders and navigation back")
    if inputs.give_way and mode in (Mode.FORMATION, Mode.TRANSITION, Mode.DEGRADED):
        if config.rejoin_allowed and all_fresh:
            return _to(state, Mode.REJOIN, t, inputs.give_way)
        return _to(state, Mode.INIT, t, inputs.give_way)
    if inputs.far_behind and mode in (Mode.INIT, Mode.FORMATION) and config.rejoin_allowed and all_fresh \
            and config.formation_enabled and not state.held and not inputs.switched:  # (a new relation: transition)
        return _to(state, Mode.REJOIN, t, inputs.far_behind)
    if mode is Mode.INIT:
        ready = inputs.converged or t - state.since_s >= config.init_timeout_s
        if config.formation_enabled and not state.held and ready and all_fresh:
            if (inputs.rejoin or inputs.give_way) and config.rejoin_allowed:
                return _to(state, Mode.REJOIN, t, inputs.rejoin or inputs.give_way)
            if inputs.geometry_ok and not inputs.give_way:
                return _to(state, Mode.FORMATION, t,
                           "speed and heading in tune" if inputs.converged else "init timeout")
        if inputs.give_way and state.reason != inputs.give_way:
            return replace(state, reason=inputs.give_way)  # course keeping gives way meanwhile
        return state
    if mode is Mode.REJOIN:
        if not all_fresh:
            return _to(state, Mode.FAILSAFE, t, "leader lost")
        if inputs.rejoined and not inputs.rejoin and inputs.geometry_ok and not inputs.give_way:
            return _to(state, Mode.FORMATION, t, "rejoined: formation from where it is")
        return state
    if mode is Mode.FORMATION and inputs.switched and config.transition_enabled and all_fresh:
        return _to(state, Mode.TRANSITION, t, inputs.switched)
    if mode is Mode.TRANSITION and all_fresh and not inputs.rejoin and inputs.geometry_ok:
        if inputs.transition_done:
            return _to(state, Mode.FORMATION, t, "at the new slot: formation from where it is")
        return state
    if mode in (Mode.FORMATION, Mode.TRANSITION) and inputs.rejoin and config.rejoin_allowed:
        return _to(state, Mode.REJOIN, t, inputs.rejoin)
    if not inputs.geometry_ok:
        return _to(state, Mode.FAILSAFE, t, "singular geometry")
    if mode in (Mode.FORMATION, Mode.TRANSITION) and not all_fresh:
        if config.degraded_allowed and len(fresh) == 2:
            return _to(state, Mode.DEGRADED, t, "one leader lost: l-psi on the other")
        return _to(state, Mode.FAILSAFE, t, "leader lost")
    if mode is Mode.DEGRADED and all_fresh:
        return _to(state, Mode.FORMATION, t, "both leaders back")
    return state


# The fast `__init__` of vessel.values, given after the classes so that mypyc compiles them as native classes.
for _value_type in (ModeInputs, ModeState):
    quick_init(_value_type)
