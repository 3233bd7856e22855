"""`swarm hw trial`: open-loop trials on the water, on the boat's own adapters.

The runner drives any `swarm.core.boat.Hardware` (on the boat, `swarm.roles.field.FieldHardware`: the servo
switch card and the navigation input) through a trial plan (`vessel.analysis.trial_plan`), one tick
at the plan's rate: it reads the navigation, checks the hardware, sends the plan's (n, alpha) and
records both in the trial layout `swarm identify` reads (`swarm.observe.trial_log`).

It holds neutral between legs (the plan says so) and on any fault, and a fault ends the trial:

- the card does not answer, or its manual switch hands the boat to the radio;
- the navigation gives no usable fix for longer than `nav_timeout_s`.

A fault, a stop (Ctrl-C, SIGTERM) and the end of the plan all send neutral, write an event saying
why, and close the recording so that it can be read as it stands; so does an error of an adapter
or of the recording while the runner ticks (the trial ends as a fault naming it). Accelerations are recorded as
"derived" (the navigation input's filtered difference, which identification does not use: it takes
its own smoothing derivative of the velocities) unless the source measures them (an INS).
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from swarm.core.boat import Hardware
from swarm.observe.trial_log import TrialLog
from vessel.analysis.trial_plan import TrialPlan, command_at
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand, limit_inputs

NEUTRAL = ActuatorCommand(0.0, 0.0)


@dataclass(frozen=True, slots=True)
class TrialOutcome:
    """How a trial ended: "completed", "stopped" or "fault", with the reason, and its ticks."""

    ended: str
    reason: str
    ticks: int


class TrialRunner:
    """One trial of `plan` on `hardware`, recorded to `out` (see the module docstring)."""

    def __init__(self, plan: TrialPlan, plan_text: str, hardware: Hardware, params: VesselParams, out: Path, *,
                 accelerations: str = "derived", nav_timeout_s: float = 1.0, motor_lag_s: float = 0.0,
                 rudder_rate_rad_s: float = math.inf) -> None:
        self.plan = plan
        self.hardware = hardware
        self.params = params
        self.nav_timeout_s = nav_timeout_s
        self.dt = 1.0 / plan.rate_hz
        self.ticks = round(plan.duration_s * plan.rate_hz)
        self.log = TrialLog(out, params, plan_text, plan.name, motor_lag_s=motor_lag_s,
                            rudder_rate_rad_s=rudder_rate_rad_s if math.isfinite(rudder_rate_rad_s) else 1e3,
                            accelerations=accelerations, source="field")
        self.k = 0
        self._last_fix_t: float | None = None
        self.outcome: TrialOutcome | None = None

    def _end(self, t: float, ended: str, reason: str) -> TrialOutcome:
        self.hardware.command(NEUTRAL)
        self.log.act(t, 0.0, 0.0, -1)
        self.log.event(t, "error" if ended == "fault" else "info", f"trial {ended}: {reason}")
        self.log.close()
        self.outcome = TrialOutcome(ended, reason, self.k)
        return self.outcome

    def tick(self) -> TrialOutcome | None:
        """One tick at t = k / rate; the outcome once the trial is over (then nothing more is sent)."""
        if self.outcome is not None:
            return self.outcome
        t = self.k * self.dt
        if self.k >= self.ticks:
            return self._end(t, "completed", f"all {len(self.plan.legs)} legs flown")
        fix = self.hardware.read()
        if fix is not None:  # recorded first, so that a trial's last act (neutral) has its navigation
            self._last_fix_t = t
            s, a = fix.state, fix.accel
            self.log.nav(t, (s.x, s.y, s.theta, s.u, s.v, s.r, a.u_dot, a.v_dot, a.r_dot))
        health = self.hardware.health()
        if not health.actuators_ok:
            return self._end(t, "fault", health.problem or "the actuators do not answer")
        if health.manual:
            return self._end(t, "fault", "the manual switch has handed the boat to the radio")
        if fix is None:
            since = self._last_fix_t if self._last_fix_t is not None else 0.0
            if t - since > self.nav_timeout_s:
                return self._end(t, "fault", f"no navigation fix for {t - since:.1f} s ({health.problem or 'no fix'})")
        n, alpha, leg = command_at(self.plan, t)
        command = limit_inputs(n, alpha, self.params)
        self.hardware.command(command if fix is not None else NEUTRAL)
        self.log.act(t, command.n_rps if fix is not None else 0.0, command.alpha_rad if fix is not None else 0.0,
                     leg if fix is not None else -1)
        self.k += 1
        return None

    def _failed(self, exc: Exception) -> TrialOutcome:
        """An adapter or the recording failed: neutral where the actuators still take it, the
        recording closed where it can still be written, and the first fault is the one reported
        (a second one, of a broken card or file, is added to its reason, never raised)."""
        reason = f"{type(exc).__name__}: {exc}"
        self.outcome = TrialOutcome("fault", reason, self.k)
        try:
            self.hardware.command(NEUTRAL)
        except Exception as second:  # the failing adapter may be the actuators' own
            reason += f"; neutral could not be sent ({type(second).__name__}: {second})"
            self.outcome = TrialOutcome("fault", reason, self.k)
        with contextlib.suppress(Exception):
            self.log.event(self.k * self.dt, "error", f"trial fault: {reason}")
        with contextlib.suppress(Exception):
            self.log.close()
        return self.outcome

    def stop(self, reason: str = "stopped by the operator") -> TrialOutcome:
        return self.outcome or self._end(self.k * self.dt, "stopped", reason)

    def run(self, stop: threading.Event, clock: Callable[[], float] = time.monotonic) -> TrialOutcome:
        """Tick on `clock` at the plan's rate until the plan is flown, a fault, or `stop`."""
        start = clock()
        while True:
            try:
                outcome = self.tick()
            except Exception as exc:  # an adapter or the recording itself failed: neutral, and say why
                return self._failed(exc)
            if outcome is not None:
                return outcome
            wait = start + self.k * self.dt - clock()
            if stop.wait(max(0.0, wait)):
                return self.stop()
