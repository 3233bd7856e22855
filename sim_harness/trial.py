"""Simulated open-loop trials: a plan run against a known hull, recorded as a field trial is.

The hull is `sim_harness.plant.Plant` (actuator lag and rudder rate limit included), in calm water
(identification trials are run where disturbances are least, Sect. 3.2). The navigation is the
plant's own measurement with Table 2 noise (`SensorNoise.table_2`) and measured accelerations, as
an INS gives them. The plant is stepped `substeps` times per trial tick with the command held:
20 (2.5 ms at 20 Hz), finer than a formation run's plant step, because the plant holds the force
of its actuators' state at the end of a step over the step, which moves the velocities a step
ahead of the thrust that the actuator model rebuilds; at 10 ms that moved the parameters
identified from the velocities' derivative by 1.8 % (the navigation's accelerations, taken at the
same instant as the thrust, see none of it), at 2.5 ms by 0.5 %.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim_harness.plant import ActuatorModel, Plant, SensorNoise
from swarm.observe.trial_log import TrialLog
from vessel.analysis.trial_plan import TrialPlan, command_at
from vessel.model.dynamics import NO_FORCE, HullState
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand


def run_trial(plan: TrialPlan, plan_text: str, hull: VesselParams, out: Path, *, seed: int = 1,
              noise: bool = True, actuators: ActuatorModel = ActuatorModel(), substeps: int = 20,
              recorded_params: VesselParams | None = None, sensor: SensorNoise | None = None) -> int:
    """Run `plan` on `hull` and write the recording to `out`; returns the number of ticks.

    `recorded_params` is the parameter file the recording names as the boat's (geometry, limits and
    measurement bounds; the identification does not read its masses); default: `hull`."""
    rng = np.random.default_rng(seed)
    plant = Plant(hull, HullState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), actuators)
    sensor = sensor or SensorNoise.table_2(hull, enabled=noise)
    dt = 1.0 / plan.rate_hz
    ticks = round(plan.duration_s * plan.rate_hz)
    log = TrialLog(out, recorded_params or hull, plan_text, plan.name, motor_lag_s=actuators.motor_lag_s,
                   rudder_rate_rad_s=actuators.rudder_rate_rad_s, accelerations="measured",
                   source="simulation")
    try:
        for k in range(ticks):
            t = k * dt
            m = plant.measure(rng, sensor)
            s, a = m.state, m.accel
            log.nav(t, (s.x, s.y, s.theta, s.u, s.v, s.r, a.u_dot, a.v_dot, a.r_dot))
            n, alpha, leg = command_at(plan, t)
            log.act(t, n, alpha, leg)
            command = ActuatorCommand(n, alpha)
            for _ in range(substeps):
                plant.step(dt / substeps, command, NO_FORCE)
        log.event(ticks * dt, "info", f"trial completed: all {len(plan.legs)} legs flown")  # as on the water
    finally:
        log.close()
    return ticks
