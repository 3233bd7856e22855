"""Vessel parameters: the paper's Table 1 (nominal) and Table 2 (uncertainty), read from TOML.

The paper's boat ships as `vessel/data/paper_boat.toml`; `paper_boat()` returns it. User files follow
the same layout (see docs/model.md) and are checked completely: a missing, unknown, non-numeric,
non-finite or out-of-range value raises `ParameterFileError` naming the key and the file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from vessel.errors import ParameterFileError
from vessel.userfile import TomlReader, parse_user_toml, read_user_file


@dataclass(frozen=True, slots=True)
class ParameterUncertainty:
    """Table 2 parameter uncertainty, as fractions of the nominal value (0.049 = 4.9 %)."""

    m22: float
    m33: float
    d11: float
    d22: float
    d33: float
    thrust_coefficient: float


@dataclass(frozen=True, slots=True)
class MeasurementNoise:
    """Table 2 measurement uncertainty, one-sided bounds in SI units."""

    u_mps: float
    v_mps: float
    r_radps: float
    u_dot_mps2: float
    v_dot_mps2: float
    r_dot_radps2: float


@dataclass(frozen=True, slots=True)
class VesselParams:
    """Parameters of one hull (Table 1), with their uncertainty (Table 2).

    m11, m22 [kg], m33 [kg m^2]: surge, sway and yaw inertia including added mass.
    d11, d22 [kg/s], d33 [kg m^2/s]: linear damping.
    thrust_coefficient: K_t of eq 6 (the paper's K_T and K_t are the same number).
    lever_arm_m: L, distance from the propellers to the CG (eq 9).
    water_density_kg_m3: rho of eq 6; propeller_diameter_m: D of eq 6.
    max_rps: speed-controller saturation, rev/s (7920 rpm = 132 rev/s).
    rudder_limit_rad: servo range either side of centre.
    """

    name: str
    m11: float
    m22: float
    m33: float
    d11: float
    d22: float
    d33: float
    thrust_coefficient: float
    lever_arm_m: float
    water_density_kg_m3: float
    propeller_diameter_m: float
    max_rps: float
    rudder_limit_rad: float
    uncertainty: ParameterUncertainty
    noise: MeasurementNoise

    @property
    def thrust_gain(self) -> float:
        """2 rho D^4 K_t of eq 6 [N s^2]: thrust = thrust_gain * n|n| with n in rev/s."""
        return 2.0 * self.water_density_kg_m3 * self.propeller_diameter_m**4 * self.thrust_coefficient

    @property
    def max_thrust_n(self) -> float:
        """Thrust at the speed saturation [N] (22.1 N for the paper's boat)."""
        return self.thrust_gain * self.max_rps**2

    def scaled(self, **factors: float) -> VesselParams:
        """A copy with named parameters multiplied by factors, e.g. ``scaled(m33=1.963)``."""
        changes = {}
        for key, factor in factors.items():
            if key not in _SCALABLE:
                raise KeyError(f"{key!r} is not an uncertain parameter; use one of {_SCALABLE}")
            changes[key] = getattr(self, key) * factor
        return replace(self, **changes)


_SCALABLE = ("m11", "m22", "m33", "d11", "d22", "d33", "thrust_coefficient")

# (section, key, scale to SI units, bounds of the value as written: keywords of TomlReader.number)
_POSITIVE: Mapping[str, float] = {"greater_than": 0.0}
_NON_NEGATIVE: Mapping[str, float] = {"at_least": 0.0}
_FRACTION: Mapping[str, float] = {"at_least": 0.0, "at_most": 0.99}  # below 1: the lower corner stays positive
_SCHEMA: tuple[tuple[str, str, float, Mapping[str, float]], ...] = (
    ("mass", "m11_kg", 1.0, _POSITIVE),
    ("mass", "m22_kg", 1.0, _POSITIVE),
    ("mass", "m33_kg_m2", 1.0, _POSITIVE),
    ("damping", "d11_kg_per_s", 1.0, _POSITIVE),
    ("damping", "d22_kg_per_s", 1.0, _POSITIVE),
    ("damping", "d33_kg_m2_per_s", 1.0, _POSITIVE),
    ("propulsion", "thrust_coefficient", 1.0, _POSITIVE),
    ("propulsion", "lever_arm_m", 1.0, _POSITIVE),
    ("propulsion", "water_density_kg_m3", 1.0, _POSITIVE),
    ("propulsion", "propeller_diameter_m", 1.0, _POSITIVE),
    ("propulsion", "max_rpm", 1.0 / 60.0, _POSITIVE),
    ("propulsion", "rudder_limit_deg", math.pi / 180.0, {"greater_than": 0.0, "at_most": 90.0}),
    ("uncertainty", "m22", 1.0, _FRACTION),
    ("uncertainty", "m33", 1.0, _FRACTION),
    ("uncertainty", "d11", 1.0, _FRACTION),
    ("uncertainty", "d22", 1.0, _FRACTION),
    ("uncertainty", "d33", 1.0, _FRACTION),
    ("uncertainty", "thrust_coefficient", 1.0, _FRACTION),
    ("measurement_noise", "u_mps", 1.0, _NON_NEGATIVE),
    ("measurement_noise", "v_mps", 1.0, _NON_NEGATIVE),
    ("measurement_noise", "r_deg_per_s", math.pi / 180.0, _NON_NEGATIVE),
    ("measurement_noise", "u_dot_mps2", 1.0, _NON_NEGATIVE),
    ("measurement_noise", "v_dot_mps2", 1.0, _NON_NEGATIVE),
    ("measurement_noise", "r_dot_deg_per_s2", math.pi / 180.0, _NON_NEGATIVE),
)
_SECTIONS = tuple(dict.fromkeys(section for section, *_ in _SCHEMA))


def params_from_mapping(data: Mapping[str, Any], source: str) -> VesselParams:
    """Build `VesselParams` from a parsed TOML document; `source` names it in error messages."""
    reader = TomlReader(source, ParameterFileError)
    reader.only(data, ("name", *_SECTIONS))
    tables = {section: reader.table(data, section, "", [key for sec, key, *_ in _SCHEMA if sec == section])
              for section in _SECTIONS}
    values = {(section, key): reader.number(tables[section], key, f"{section}.", **bounds) * scale
              for section, key, scale, bounds in _SCHEMA}
    name = reader.string(data, "name", "", Path(source).stem)

    def get(section: str, key: str) -> float:
        return values[(section, key)]

    return VesselParams(
        name=name,
        m11=get("mass", "m11_kg"),
        m22=get("mass", "m22_kg"),
        m33=get("mass", "m33_kg_m2"),
        d11=get("damping", "d11_kg_per_s"),
        d22=get("damping", "d22_kg_per_s"),
        d33=get("damping", "d33_kg_m2_per_s"),
        thrust_coefficient=get("propulsion", "thrust_coefficient"),
        lever_arm_m=get("propulsion", "lever_arm_m"),
        water_density_kg_m3=get("propulsion", "water_density_kg_m3"),
        propeller_diameter_m=get("propulsion", "propeller_diameter_m"),
        max_rps=get("propulsion", "max_rpm"),
        rudder_limit_rad=get("propulsion", "rudder_limit_deg"),
        uncertainty=ParameterUncertainty(
            *(get("uncertainty", k) for k in
              ("m22", "m33", "d11", "d22", "d33", "thrust_coefficient"))
        ),
        noise=MeasurementNoise(
            *(get("measurement_noise", k) for k in
              ("u_mps", "v_mps", "r_deg_per_s", "u_dot_mps2", "v_dot_mps2", "r_dot_deg_per_s2"))
        ),
    )


def parse_params(text: str, source: str) -> VesselParams:
    """Parse TOML text; `source` names it in error messages."""
    return params_from_mapping(parse_user_toml(text, source, ParameterFileError), source)


def load_params(path: str | Path) -> VesselParams:
    """Read and check a vessel parameter file."""
    path = Path(path)
    return parse_params(read_user_file(path, ParameterFileError), str(path))


@cache
def paper_boat() -> VesselParams:
    """The paper's test boat (Table 1, Table 2), from the bundled TOML."""
    text = resources.files("vessel").joinpath("data/paper_boat.toml").read_text(encoding="utf-8")
    return parse_params(text, "vessel/data/paper_boat.toml")
