"""Minimal formation documents for the tests, as plain data in the file layout."""

from __future__ import annotations

import copy
import math
from typing import Any

from formation_config.fileformat import formation_from_mapping
from formation_config.model import Formation


def line_leader(node_id: str, y: float, speed: float = 0.5, x: float = 3.5) -> dict[str, Any]:
    return {"id": node_id, "trajectory": "line", "start": {"x_m": x, "y_m": y, "heading_deg": 0.0},
            "speed_mps": speed}


def base(speed: float = 0.5) -> dict[str, Any]:
    """The paper's straight-line set-up: F1 l-l 1.5 m behind the middle of L1 and L2."""
    return {
        "fleet": "test", "rate_hz": 20.0,
        "leaders": [line_leader("L1", -0.75, speed), line_leader("L2", 0.75, speed)],
        "vessels": [{"id": "F1", "follow": {"scheme": "l-l", "leaders": ["L1", "L2"],
                                            "l_m": [1.677, 1.677], "side": "right"}}],
    }


def with_changes(doc: dict[str, Any], **top: Any) -> dict[str, Any]:
    out = copy.deepcopy(doc)
    out.update(top)
    return out


def ll_behind(offset_m: float) -> dict[str, Any]:
    """F1's l-l relation with its control point `offset_m` behind the middle of L1, L2."""
    dist = math.hypot(offset_m, 0.75)
    return {"scheme": "l-l", "leaders": ["L1", "L2"], "l_m": [dist, dist], "side": "right"}


def formation(doc: dict[str, Any], source: str = "test.toml") -> Formation:
    return formation_from_mapping(doc, source)


def rename(doc: dict[str, Any], mapping: dict[str, str]) -> dict[str, Any]:
    """The same document with every id replaced through `mapping`."""
    out = copy.deepcopy(doc)
    for entry in out.get("leaders", []) + out.get("vessels", []):
        entry["id"] = mapping.get(entry["id"], entry["id"])
    for vessel in out.get("vessels", []):
        follow = vessel["follow"]
        if "leader" in follow:
            follow["leader"] = mapping.get(follow["leader"], follow["leader"])
        if "leaders" in follow:
            follow["leaders"] = [mapping.get(x, x) for x in follow["leaders"]]
    return out
