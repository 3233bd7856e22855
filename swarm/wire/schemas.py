"""JSON schemas of the messages as recordings and `swarm view` carry them, built from the messages'
declarations so that they cannot drift from what is written: each field's type from its dataclass,
its limits (bounds, lengths, choices, counts of numbers) from its layout (`swarm.wire.messages`).

A message travels as `codec.flat(msg)` in JSON: its fields by name, the hull's nine numbers flattened
(x, y, theta, u, v, r, u_dot, v_dot, r_dot), and a number that is not finite written as null. The
schema names every field with one type, in the subset of JSON Schema that Foxglove reads to type
fields for its plot and message panels: one `type` per property (no type lists, no "null"), objects
with `properties`, arrays with typed `items`. So a number that may be null is typed "number" and the
schema's description says that nulls occur.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from typing import Any

from swarm.wire import codec
from swarm.wire.layout import Layout
from swarm.wire.messages import LAYOUTS

NAMES: dict[type, str] = {
    codec.VesselState: "swarm.VesselState", codec.Telemetry: "swarm.Telemetry", codec.Alert: "swarm.Alert",
    codec.FormationMessage: "swarm.Formation", codec.Nav: "swarm.Nav", codec.Act: "swarm.Act",
    codec.Clock: "swarm.Clock",
}

# Units and meanings, where the field's name alone does not say (DESIGN.md's frames: global NED).
DESCRIPTIONS = {
    "x": "CG north [m; global NED]", "y": "CG east [m; global NED]",
    "theta": "heading [rad; clockwise from north]", "u": "surge speed [m/s; body]",
    "v": "sway speed [m/s; body]", "r": "yaw rate [rad/s]", "u_dot": "surge acceleration [m/s^2]",
    "v_dot": "sway acceleration [m/s^2]", "r_dot": "yaw acceleration [rad/s^2]",
    "t": "the sender's clock [s]", "seq": "sequence number (the tick, in lockstep)",
    "n_rps": "propeller speed [rev/s]", "alpha_rad": "rudder angle [rad]",
    "error_m": "control point to its desired point [m]",
    "shape_error_m": "control point to its reference's [m]",
    "leader_ages_s": "age of each leader's newest state [s], by id",
    "w_hat": "disturbance estimate: surge [N], sway [N], yaw [N m]",
    "ref": "the sender's reference: three Taylor jets of order 4 (null until it has one)",
    "flags": "bits: 1 saturated, 2 sliding condition violated, 4 det(b_hat) low, 8 virtual leader, 16 an act "
             "with its record of the tick",
    "tick": "the simulation's tick", "toml": "the formation file as the supervisor validated it",
}
OWN_DESCRIPTIONS: dict[tuple[type, str], str] = {(codec.Clock, "t"): "simulated time of the tick [s]"}
NULLS = "A number that is not finite is written as null."


def _property(name: str, hint: Any, text: str = "") -> dict[str, Any]:
    """The JSON schema of one field, from its type hint; `text` describes it."""
    origin = typing.get_origin(hint)
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if origin in (typing.Union, types.UnionType):
        if len(args) != 1:
            raise TypeError(f"{name}: a union of {args} has no single JSON type")
        return _property(name, args[0], f"{text}; may be null" if text else "may be null")
    out: dict[str, Any]
    if hint is bool:
        out = {"type": "boolean"}
    elif hint is int:
        out = {"type": "integer"}
    elif hint is float:
        out = {"type": "number"}
    elif hint is str:
        out = {"type": "string"}
    elif origin is tuple:
        items = typing.get_args(hint)
        out = {"type": "array", "items": _property(name, items[0])}
        if items[-1] is not Ellipsis:
            out.update(minItems=len(items), maxItems=len(items))
    elif origin is dict:
        out = {"type": "object", "properties": {}, "additionalProperties": _property(name, typing.get_args(hint)[1])}
    else:
        raise TypeError(f"{name}: no JSON schema for {hint!r}")
    if text:
        out["description"] = text
    return out


_LAYOUTS: dict[type, Layout] = {layout.cls: layout for layout in LAYOUTS}


def _fields(cls: type, layout: Layout | None = None) -> dict[str, dict[str, Any]]:
    """The properties of a message's fields (`layout` the message's, for a hull's state or accelerations)."""
    layout = layout or _LAYOUTS.get(cls)
    hints = typing.get_type_hints(cls)
    out: dict[str, dict[str, Any]] = {}
    kept = set(codec.recorded(cls))  # what a recording keeps of the message (not an act's embedded state)
    for f in dataclasses.fields(cls):
        if f.name not in kept:
            continue
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):  # the hull's state and accelerations, flattened by codec.flat
            out.update(_fields(typing.cast(type, hint), layout))
        else:
            text = OWN_DESCRIPTIONS.get((cls, f.name), DESCRIPTIONS.get(f.name, ""))
            kind = layout.kind_of(f.name) if layout else None
            out[f.name] = {**_property(f.name, hint, text), **(kind.schema() if kind else {})}
    return out


def json_schema(cls: type) -> dict[str, Any]:
    """The JSON schema of a codec message type as `codec.flat` lays it out."""
    doc = (cls.__doc__ or "").strip()
    if doc.startswith(cls.__name__ + "("):  # a dataclass's generated signature says nothing
        doc = ""
    fields = _fields(cls)
    return {"title": NAMES.get(cls, f"swarm.{cls.__name__}"), "type": "object",
            "description": " ".join(f"{doc} {NULLS}".split()), "properties": fields, "required": list(fields)}


def _item(cls: type, fields: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    body = json_schema(cls)
    if fields is not None:
        body["properties"], body["required"] = fields, list(fields)
    return {key: body[key] for key in ("type", "description", "properties", "required")}


_ACTUATORS = {name: prop for name, prop in _fields(codec.Act).items() if name in ("id", "tick", "n_rps", "alpha_rad")}
# A lockstep world's tick as a recording keeps it (`swarm.observe.bridge.truth_payload`): one message a tick.
TRUTH_SCHEMA: dict[str, Any] = {
    "title": "swarm.WorldTruth", "type": "object",
    "description": "a lockstep world's tick: every vessel's true hull and actuators (the plant's), and the act it "
                   f"recorded of each living vessel (its command and the record of its tick). {NULLS}",
    "properties": {"tick": _property("tick", int, DESCRIPTIONS["tick"]),
                   "t": _property("t", float, "simulated time of the tick [s]"),
                   "hulls": {"type": "array", "items": _item(codec.Nav),
                             "description": "every vessel's true hull (Nav), by id"},
                   "actuators": {"type": "array", "items": _item(codec.Act, _ACTUATORS),
                                 "description": "every vessel's true propeller speed and rudder angle, by id"},
                   "records": {"type": "array", "items": _item(codec.Act),
                               "description": "the act (command and record) of each living vessel, by id"}},
    "required": ["tick", "t", "hulls", "actuators", "records"],
}


def schema_bytes(schema: dict[str, Any]) -> bytes:
    return json.dumps(schema, sort_keys=False).encode("utf-8")


# The supervisor's answer on swarm/<fleet>/status (swarm.roles.supervisor.Supervisor.status), as `swarm view`
# forwards it; a test holds it equal to the keys of a real answer.
_NODE = {
    "id": {"type": "string"}, "kind": {"type": "string", "description": "vessel or leader"},
    "alive": {"type": "boolean", "description": "its liveliness token is present"},
    "leaders": {"type": "array", "items": {"type": "string"}},
    "mode": {"type": "string", "description": "may be null before any state or telemetry"},
    "state_age_s": {"type": "number", "description": "age of its newest state [s]; may be null"},
    "error_m": {"type": "number", "description": "control point to its desired point [m]; may be null"},
    "rejected": {"type": "integer", "description": "payloads its node dropped; may be null"},
    "alerts": {"type": "array", "items": {"type": "string"}, "description": "its last alerts"},
}
STATUS_SCHEMA: dict[str, Any] = {
    "title": "swarm.Status", "type": "object",
    "description": "the fleet as its supervisor sees it",
    "properties": {"fleet": {"type": "string"},
                   "nodes": {"type": "array", "items": {"type": "object", "properties": _NODE}},
                   "rejected_by_supervisor": {"type": "integer"}},
}
