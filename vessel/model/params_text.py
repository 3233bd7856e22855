"""Writing a vessel parameter file: the layout `vessel.model.params` reads (docs/model.md).

`format_params(params, notes)` gives TOML text that `parse_params` reads back to the same values
(to the 9 significant digits written); `notes` become comment lines at the top.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from vessel.model.params import VesselParams


def _num(x: float) -> str:
    return f"{x:.9g}" if "e" not in f"{x:.9g}" else f"{x:.9e}"


def format_params(params: VesselParams, notes: Sequence[str] = ()) -> str:
    p, u, n = params, params.uncertainty, params.noise
    lines = [f"# {note}" if note else "#" for note in notes]
    lines += [f'name = "{p.name}"', "",
              "[mass]                       # m11 is the boat's mass, taken as exact",
              f"m11_kg = {_num(p.m11)}", f"m22_kg = {_num(p.m22)}", f"m33_kg_m2 = {_num(p.m33)}", "",
              "[damping]",
              f"d11_kg_per_s = {_num(p.d11)}", f"d22_kg_per_s = {_num(p.d22)}",
              f"d33_kg_m2_per_s = {_num(p.d33)}", "",
              "[propulsion]",
              f"thrust_coefficient = {_num(p.thrust_coefficient)}", f"lever_arm_m = {_num(p.lever_arm_m)}",
              f"water_density_kg_m3 = {_num(p.water_density_kg_m3)}",
              f"propeller_diameter_m = {_num(p.propeller_diameter_m)}",
              f"max_rpm = {_num(p.max_rps * 60.0)}", f"rudder_limit_deg = {_num(math.degrees(p.rudder_limit_rad))}",
              "",
              "[uncertainty]                # fraction of the nominal value; the sliding-mode gains use it",
              f"m22 = {_num(u.m22)}", f"m33 = {_num(u.m33)}", f"d11 = {_num(u.d11)}", f"d22 = {_num(u.d22)}",
              f"d33 = {_num(u.d33)}", f"thrust_coefficient = {_num(u.thrust_coefficient)}", "",
              "[measurement_noise]          # bound, one side",
              f"u_mps = {_num(n.u_mps)}", f"v_mps = {_num(n.v_mps)}",
              f"r_deg_per_s = {_num(math.degrees(n.r_radps))}", f"u_dot_mps2 = {_num(n.u_dot_mps2)}",
              f"v_dot_mps2 = {_num(n.v_dot_mps2)}", f"r_dot_deg_per_s2 = {_num(math.degrees(n.r_dot_radps2))}", ""]
    return "\n".join(lines)
