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

# The file's sections: each key as written, the field it sets and the bounds of the value as written
# (keywords of TomlReader.number). Keys in degrees and rpm are converted to radians and rev/s.
_POSITIVE: Mapping[str, float] = {"greater_than": 0.0}
_NON_NEGATIVE: Mapping[str, float] = {"at_least": 0.0}
_FRACTION: Mapping[str, float] = {"at_least": 0.0, "at_most": 0.99}  # below 1: the lower corner stays positive
_SECTIONS: Mapping[str, tuple[Mapping[str, str], Mapping[str, float]]] = {
    "mass": ({"m11_kg": "m11", "m22_kg": "m22", "m33_kg_m2": "m33"}, _POSITIVE),
    "damping": ({"d11_kg_per_s": "d11", "d22_kg_per_s": "d22", "d33_kg_m2_per_s": "d33"}, _POSITIVE),
    "propulsion": ({"thrust_coefficient": "thrust_coefficient", "lever_arm_m": "lever_arm_m",
                    "water_density_kg_m3": "water_density_kg_m3", "propeller_diameter_m": "propeller_diameter_m",
                    "max_rpm": "max_rps", "rudder_limit_deg": "rudder_limit_rad"}, _POSITIVE),
    "uncertainty": ({k: k for k in ("m22", "m33", "d11", "d22", "d33", "thrust_coefficient")}, _FRACTION),
    "measurement_noise": ({"u_mps": "u_mps", "v_mps": "v_mps", "r_deg_per_s": "r_radps", "u_dot_mps2": "u_dot_mps2",
                           "v_dot_mps2": "v_dot_mps2", "r_dot_deg_per_s2": "r_dot_radps2"}, _NON_NEGATIVE),
}
_TO_SI = {"max_rpm": 1.0 / 60.0, "rudder_limit_deg": math.pi / 180.0, "r_deg_per_s": math.pi / 180.0,
          "r_dot_deg_per_s2": math.pi / 180.0}
_OWN_BOUNDS: Mapping[str, Mapping[str, float]] = {"rudder_limit_deg": {"greater_than": 0.0, "at_most": 90.0}}


def params_from_mapping(data: Mapping[str, Any], source: str) -> VesselParams:
    """Build `VesselParams` from a parsed TOML document; `source` names it in error messages."""
    reader = TomlReader(source, ParameterFileError)
    with reader.gather():  # every problem of the file at once: each key is read on its own
        reader.only(data, ("name", *_SECTIONS))
    values: dict[str, dict[str, float]] = {}
    for section, (fields, bounds) in _SECTIONS.items():
        table: Mapping[str, Any] = {}
        with reader.gather():
            table = reader.table(data, section, "", list(fields))
        values[section] = {}
        for key, field in fields.items():
            with reader.gather():
                values[section][field] = reader.number(table, key, f"{section}.", **_OWN_BOUNDS.get(key, bounds)) \
                    * _TO_SI.get(key, 1.0)
    name = reader.gathered(lambda: reader.string(data, "name", "", Path(source).stem), "")
    reader.finish()
    return VesselParams(name=name, **values["mass"], **values["damping"], **values["propulsion"],
                        uncertainty=ParameterUncertainty(**values["uncertainty"]),
                        noise=MeasurementNoise(**values["measurement_noise"]))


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
