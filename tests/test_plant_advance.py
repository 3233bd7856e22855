"""The plants of a world moved on over one control period in one loop a hull
(`sim_harness.plant.Plant.advance`, what both engines do) against the plant step by step under the
environment's force (`Plant.step`, `Environment.force_on`, `Environment.advance`): equal to the bit."""

from __future__ import annotations

import math

from formation_config.fileformat import formation_from_mapping
from formation_config.shapes import generate
from sim_harness.engine import RunSettings, SimWorld
from sim_harness.environment import EnvironmentSpec
from vessel.model.propulsion import ActuatorCommand


def _world() -> SimWorld:
    f = formation_from_mapping({"fleet": "w", "rate_hz": 20.0, **generate("wedge", 4, 3.0)}, "w.toml")
    env = EnvironmentSpec(disturbance_n=4.2, from_deg=200.0, current_mps=0.1, current_to_deg=30.0)
    return SimWorld(f, RunSettings(environment=env, seed=3))


def test_one_loop_a_hull_is_step_by_step():
    fused, stepped = _world(), _world()
    h = stepped.dt / stepped.substeps
    for k in range(60):  # rudder and motor still moving, the commands changing sign
        commands = {vid: ActuatorCommand(40.0 + 30.0 * math.sin(0.3 * k + i), 0.4 * math.cos(0.2 * k + i))
                    for i, vid in enumerate(fused.boats)}
        fused.integrate(commands)
        for _ in range(stepped.substeps):
            for vid, boat in stepped.boats.items():
                boat.plant.step(h, commands[vid], stepped.env.force_on(boat.plant.state, boat.plant.params))
            stepped.env.advance(h)
        for vid, boat in fused.boats.items():
            other = stepped.boats[vid].plant
            assert boat.plant.state == other.state
            assert (boat.plant.n_rps, boat.plant.alpha_rad) == (other.n_rps, other.alpha_rad)
            assert boat.plant.applied == other.applied
            assert boat.plant.acceleration() == other.acceleration()
    assert fused.env.gust == stepped.env.gust and fused.env.t == stepped.env.t
