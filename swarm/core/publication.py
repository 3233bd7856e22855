"""What a vessel node sends out each tick, in its order (`swarm.core.node` computes the tick).

Before anything goes out, the vessel's own reference, from its leaders' as they are seen
(`formation_config.references.vessel_reference`), which its state carries to its followers; the
tick's errors, the control point's distance to its desired point and to the reference's point
(`swarm.core.report.errors`); and `formation.error` for a follower off its slot for too long
(`swarm.core.report.ErrorWatch`, the file's `checks.error_alert_m`). Then:

1. The tick's record (`swarm.core.report.act_record`), to a boat that records each tick from its
   act (the simulation world's, `Hardware.note`); in lockstep it carries the very bytes of the state
   put on the node's key, which the world's truth takes on to the recorder.
2. The node's state on its key, before the actuator command when followers wait for it (in
   lockstep they do), after it otherwise: nobody waits for it then, and the act goes first.
3. The actuator command, to the boat.
4. An alert on each change of mode (and `fence.breach` on the tick of a predicted breach), and
   one each tick the sliding condition is violated.
5. Telemetry at the formation's `telemetry_hz` (every `telemetry_every` ticks) and on each change
   of mode; and one last, idle, when the node stops.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from formation_config.instant import Reference
from formation_config.model import Formation, Vessel
from formation_config.references import to_numbers, vessel_reference
from swarm.core.boat import Hardware, NavigationFix
from swarm.core.bus import Bus
from swarm.core.leaders import LeaderSlot, Seen
from swarm.core.report import ErrorWatch, act_record, errors, flags_of, shutdown_telemetry, telemetry
from swarm.wire import codec
from vessel.control.modes import Mode
from vessel.control.stack import TickReport


class Publication:
    """The outputs of vessel `vessel_id` of `formation` on `bus` and `hardware` (see the module
    docstring); `alert(level, code, text)` raises an alert, `rejected()` is the count of payloads
    the node has dropped, which its telemetry carries."""

    def __init__(self, formation: Formation, vessel_id: str, bus: Bus, hardware: Hardware,
                 alert: Callable[[str, str, str], None], rejected: Callable[[], int]) -> None:
        self.vessel_id = vessel_id
        self.bus = bus
        self.hardware = hardware
        self.alert = alert
        self.rejected = rejected
        self.epoch = codec.new_epoch()  # this process's session number, in every state it sends
        self.telemetry_every = formation.telemetry_every  # telemetry on every this many ticks (and mode changes)
        self.has_followers = bool(formation.followers_of(vessel_id))
        # A boat that records each tick from its act (the simulation world) takes the tick's record first.
        self.note: Callable[[codec.Act], None] | None = getattr(hardware, "note", None)
        # Lockstep (`swarm.core.lockstep` sets it): the act carries the tick's state too, and the world's
        # truth carries it to the recorder (wire version 7), which then takes no state of ours.
        self.states_in_acts = False
        self.last_mode: Mode | None = None
        self.error_watch = ErrorWatch(formation.checks.error_alert_m)  # `formation.error`
        self.reference: Reference | None = None  # this vessel's, on the last tick (formation_config.references)

    def publish(self, t: float, fix: NavigationFix | None, tel: TickReport, number: int, vessel: Vessel,
                leaders: tuple[LeaderSlot, ...], seen: tuple[Seen | None, ...], ages: dict[str, float],
                measured_at: float | None) -> None:
        """Tick `number` of `vessel` at time t, in the order of the module docstring: its reference
        and errors and `formation.error`, then steps 1-5. `seen` holds each of its `leaders` as its
        relation sees it and its reference (None where stale); `measured_at` is the fleet's time of
        the tick's navigation (None: now)."""
        refs = {slot.id: (x[1] if x is not None else None) for slot, x in zip(leaders, seen, strict=True)}
        got = vessel_reference(vessel, refs)
        self.reference, reference_point = (None, None) if got is None else got
        error, shape = errors(fix, tel, vessel.settings.d_m, reference_point)
        off_slot = self.error_watch.update(t, tel.mode, error)
        if off_slot is not None:
            self.alert(off_slot[0], "formation.error", off_slot[1])
        ref = None if self.reference is None else to_numbers(self.reference)
        state = None if fix is None else self.state_payload(fix, tel, number, ref, measured_at)
        if self.note is not None:  # the simulation world records the tick from its act
            self.note(act_record(self.vessel_id, number, tel, error, ref, state if self.states_in_acts else None))
        if state is not None and self.has_followers:  # followers first (in lockstep they wait for it)
            self.bus.put_state(state)
        self.hardware.command(tel.command)
        if state is not None and not self.has_followers:  # nobody waits for it: the act goes first
            self.bus.put_state(state)
        changed = tel.mode != self.last_mode
        if changed:
            self.alert("warning" if tel.mode in (Mode.FAILSAFE, Mode.DEGRADED) else "info", "mode",
                       f"mode {tel.mode.value}: {tel.reason}")
            if tel.mode is Mode.FAILSAFE and tel.reason.startswith("fence:"):
                self.alert("warning", "fence.breach", tel.reason)  # on the tick of the predicted breach
            self.last_mode = tel.mode
        if tel.sliding_violation:
            self.alert("warning", "sliding-condition", "s s' > -eta |s| for over a second")
        if changed or number % self.telemetry_every == 0:  # at the telemetry rate, and on a mode change
            self.bus.put_telemetry(codec.encode(telemetry(self.vessel_id, number, tel, ages, error, shape,
                                                          self.rejected(), measured_at, fix)))

    def state_payload(self, fix: NavigationFix, tel: TickReport, number: int, ref: tuple[float, ...] | None,
                      measured_at: float | None) -> bytes:
        """The state this node puts on its state key for tick `number`."""
        return codec.encode(codec.VesselState(
            self.vessel_id, number, time.time() if measured_at is None else measured_at, fix.state,
            fix.accel, tel.mode.value, flags_of(tel), ref, self.epoch))

    def shutdown(self, number: int) -> None:
        """What a node that stops says, its thrust already zero: an alert, and its last telemetry
        (idle, nothing commanded), numbered `number`."""
        self.alert("info", "shutdown", "node stopping: thrust zero, rudder centred")
        self.bus.put_telemetry(codec.encode(shutdown_telemetry(self.vessel_id, number, self.rejected())))
