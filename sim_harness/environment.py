"""The shared environment: one steady disturbance with gusts and waves, and a steady current.

The paper reports its disturbances as a total side force "out of West" (eq 50-53): 4.2 N, 9.0 N and
0.8 N. Here that force has a steady part, gusts (a first-order Gauss-Markov process, standard
deviation `gust_fraction` of the steady force, correlation time `gust_time_s`) and waves (a sum of
sinusoids, `wave_fraction` of the steady force in amplitude); all act in the same global direction,
at the CG (no moment). A current adds the damping force of the water moving past the hull:
w = diag(d11, d22) R_z v_current. Every boat feels the same gust and wave at the same time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formation_config.model import Formation
from sim_harness.plant import NormalStream
from vessel.model.dynamics import BodyForces, HullState
from vessel.model.params import VesselParams

_BATCH = 256  # gust noise drawn this many at a time (256 plant steps: 2.56 s at 100 Hz)


@dataclass(frozen=True, slots=True)
class Event:
    """A timed change of a run: at `at_s` [s], a vessel's computer dies (`kill`) or comes back
    (`restart`), the environment changes (`environment`: EnvironmentSpec keys and their new
    values), the operator applies a new version of the formation (`apply`), or a node's link is
    cut or healed (`cut`, `heal`: a partition of that node from the rest of the fleet)."""

    at_s: float
    kill: str | None = None
    environment: tuple[tuple[str, float], ...] = ()
    restart: str | None = None
    apply: Formation | None = None
    cut: str | None = None  # the node's link is cut: its followers hear nothing from it
    heal: str | None = None  # ... and healed


@dataclass(frozen=True, slots=True)
class EnvironmentSpec:
    """Disturbance force [N] coming from `from_deg` (clockwise from North; 270 = from the West),
    its gusts and waves, and a current [m/s] flowing towards `current_to_deg`."""

    disturbance_n: float = 0.0
    from_deg: float = 270.0
    gust_fraction: float = 0.15
    gust_time_s: float = 3.0
    wave_fraction: float = 0.1
    wave_periods_s: tuple[float, ...] = (2.1, 3.3, 4.7)
    current_mps: float = 0.0
    current_to_deg: float = 90.0


class Environment:
    def __init__(self, spec: EnvironmentSpec, rng: np.random.Generator) -> None:
        self.rng = rng
        self.t = 0.0
        self.gust = 0.0
        self._normals = NormalStream(rng, _BATCH)  # the gust's noise, drawn ahead (the same stream)
        self._gust_key: tuple[float, ...] = ()
        self._gust_terms = (0.0, 0.0)
        count = max(1, len(spec.wave_periods_s))
        self.wave_phase = tuple(float(x) for x in rng.uniform(0.0, 2.0 * math.pi, size=count))  # floats: cheaper
        self.set_spec(spec)

    def set_spec(self, spec: EnvironmentSpec) -> None:
        """Change the environment (a scenario event); the gust process and wave phases go on."""
        self.spec = spec
        to = math.radians(spec.from_deg + 180.0)
        self.direction = (math.cos(to), math.sin(to))
        count = max(1, len(spec.wave_periods_s))
        self.wave_amplitude = spec.wave_fraction * spec.disturbance_n / math.sqrt(count)
        cur = math.radians(spec.current_to_deg)
        self.current = (spec.current_mps * math.cos(cur), spec.current_mps * math.sin(cur))
        self._magnitude = self._compute_magnitude()

    def advance(self, dt: float) -> None:
        """Move the gust process and the clock on by dt (exact discretisation of the process)."""
        s = self.spec
        if s.gust_fraction > 0.0 and s.disturbance_n > 0.0:
            key = (dt, s.gust_time_s, s.gust_fraction, s.disturbance_n)
            if key != self._gust_key:  # the process's two coefficients for this step, once
                a = math.exp(-dt / s.gust_time_s)
                sigma = s.gust_fraction * s.disturbance_n
                self._gust_key, self._gust_terms = key, (a, sigma * math.sqrt(1.0 - a * a))
            a, scale = self._gust_terms
            self.gust = a * self.gust + scale * self._normals.next()
        self.t += dt
        self._magnitude = self._compute_magnitude()

    def magnitude_n(self) -> float:
        """The disturbance force now [N] (the same for every boat)."""
        return self._magnitude

    def _compute_magnitude(self) -> float:
        s = self.spec
        angle = 2.0 * math.pi * self.t
        amplitude = self.wave_amplitude
        waves = sum([amplitude * math.sin(angle / period + phase)
                     for period, phase in zip(s.wave_periods_s, self.wave_phase, strict=False)])
        return s.disturbance_n + self.gust + waves

    def force_on(self, state: HullState, params: VesselParams) -> BodyForces:
        """Body-frame disturbance on a hull (eq 3's w_l)."""
        f = self.magnitude_n()
        gx, gy = f * self.direction[0], f * self.direction[1]
        c, s = math.cos(state.theta), math.sin(state.theta)
        cx, cy = self.current
        return BodyForces(
            gx * c + gy * s + params.d11 * (cx * c + cy * s),
            -gx * s + gy * c + params.d22 * (-cx * s + cy * c),
            0.0,
        )
