"""A vessel's control stack built from its formation entry: the one place the file's settings meet
the controllers (the node and both simulation engines build their stacks here)."""

from __future__ import annotations

from dataclasses import dataclass

from formation_config.model import Vessel
from vessel.control.base import ControlContext, FailsafeSettings
from vessel.control.modes import ModeConfig
from vessel.control.smc import SlidingModeSettings
from vessel.control.smoothing import TIME_CONSTANT_S
from vessel.control.stack import ControlStack
from vessel.control.table import PAPER, ControlTable


@dataclass(frozen=True, slots=True)
class ControlOptions:
    """How a run uses the controllers beyond the file: the controller table, the planner's rate
    xi [m/s], the boundary-layer widening for the sampling rate (0: phi as given), the observer
    (off: w_hat = 0, the paper's law), init's time-out [s], giving way to leaders (off: course
    keeping and rejoin steer as if alone, `vessel.control.giveway`) and the filter of the boat's own
    rates (off: the measured rates as they are, `vessel.control.smoothing`)."""

    table: ControlTable = PAPER
    planner_rate_mps: float = 0.2
    layer_sampling: float = 1.0
    observer: bool = True
    init_timeout_s: float = 30.0
    give_way: bool = True
    smoothing: bool = True


def control_stack(vessel: Vessel, rate_hz: float, options: ControlOptions = ControlOptions(), *,
                  min_separation_m: float) -> ControlStack:
    """The control stack of `vessel` at the formation rate `rate_hz`; `min_separation_m` is the
    formation's (`checks.min_separation_m`), which course keeping and rejoin keep from every leader."""
    s = vessel.settings
    smc = SlidingModeSettings(s.lambda_per_s, s.phi_mps, s.eta_mps2, s.max_disturbance_n,
                              options.planner_rate_mps, sample_time_s=options.layer_sampling / rate_hz)
    context = ControlContext(s.params, vessel.follow_spec(), s.d_m, smc,
                             min_separation_m=min_separation_m if options.give_way else None,
                             failsafe=FailsafeSettings(s.failsafe, s.home), fence=s.fence,
                             hazards=s.hazards)
    return ControlStack(context, options.table, ModeConfig(options.init_timeout_s),
                        observer_time_constant_s=2.0 if options.observer else None,
                        smoothing_time_constant_s=TIME_CONSTANT_S if options.smoothing else None)
