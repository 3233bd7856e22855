"""What a boat does in failsafe: hold where it entered it, go home and hold there, or drift.

A boat in failsafe has lost what formation needs (its leaders, a usable geometry) but, as a rule,
not its own navigation or actuators: thrust off would leave it to the wind, onto the shore, a pier
or another boat (paper-straight under 4.2 N drifts about 10 m a minute). So the failsafe action of
the formation file (`failsafe` in `[defaults]` or a vessel's table) chooses:

    hold    keep station at the control point's position where failsafe began (the default)
    return  go to the file's `home` point, at most `return_speed_mps`, and keep station there
    drift   thrust off, rudder centred

The operator's `return` (`swarm cmd return`, or a ground station's RTL) sends a boat home whatever
the action, at most `return_speed_mps`, where the file has a `home`; without one it holds where it is.

Station keeping is `vessel.control.station`'s: course keeping with the bow on the station and a
speed that falls with the distance. Whatever the action, a boat drifts where thrust cannot be
trusted: navigation invalid, the servo card not answering, or an operator's abort
(`ControlInputs.thrust_allowed`). A station is taken only from a usable state: a failsafe that
began without navigation holds where the boat is once navigation is back. The settings are
`vessel.control.base.FailsafeSettings`.
"""

from __future__ import annotations

from vessel.control.base import NEUTRAL, ControlContext, ControlInputs, ControlOutput
from vessel.control.station import StationKeeper, StationSettings


class Failsafe:
    """The controller of the failsafe mode (`vessel.control.table`)."""

    def __init__(self, context: ControlContext) -> None:
        self.settings = s = context.failsafe
        top = min(s.hold_speed_mps, s.return_speed_mps) if s.action == "return" else s.hold_speed_mps
        self.keeper = StationKeeper(context, StationSettings(s.dead_band_m, s.speed_per_m, top))
        homeward = StationSettings(s.dead_band_m, s.speed_per_m, min(s.hold_speed_mps, s.return_speed_mps))
        self.homeward = StationKeeper(context, homeward)  # the operator's return
        self._home = False

    @property
    def station(self) -> tuple[float, float] | None:
        """Where the boat keeps station (None: not yet taken, or drifting)."""
        return (self.homeward if self._home else self.keeper).station

    def enter(self, inputs: ControlInputs) -> None:
        self.keeper.station = None
        self._home = inputs.go_home
        if self._home:
            self.homeward.enter(inputs)
            if self.settings.home is not None:
                self.homeward.station = self.settings.home
            return
        if self.settings.action == "drift" or not inputs.thrust_allowed:
            return  # taken at the first tick that may use thrust
        self.keeper.enter(inputs)
        if self.settings.action == "return":
            self.keeper.station = self.settings.home

    def step(self, inputs: ControlInputs) -> ControlOutput:
        if inputs.go_home != self._home:
            self.enter(inputs)
        if self._home:
            return self.homeward.step(inputs) if inputs.thrust_allowed else ControlOutput(NEUTRAL)
        if self.settings.action == "drift" or not inputs.thrust_allowed:
            return ControlOutput(NEUTRAL)
        if self.keeper.station is None:
            self.enter(inputs)
        return self.keeper.step(inputs)
