"""What the Foxglove tests share: the rules Foxglove applies when it reads a JSON schema, a check of a
message against its schema, protobuf decoding from a schema's descriptors, and geodesy to compare with."""

from __future__ import annotations

import math
from typing import Any

from google.protobuf.descriptor_pb2 import FileDescriptorSet
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory

# Foxglove turns a JSON schema into typed fields only when every property has one of these as its
# one `type`, objects carry `properties` and arrays typed `items` (its parser throws otherwise).
FOXGLOVE_TYPES = {"boolean", "string", "number", "integer", "object", "array"}


def foxglove_readable(schema: dict[str, Any], where: str = "") -> list[str]:
    """The problems Foxglove's JSON-schema reader would have with `schema` (an object schema)."""
    problems = []
    if schema.get("type") != "object" or not isinstance(schema.get("properties"), dict):
        return [f"{where or 'schema'}: not an object with properties"]
    for name, prop in schema["properties"].items():
        path = f"{where}.{name}" if where else name
        kind = prop.get("type")
        if not isinstance(kind, str) or kind not in FOXGLOVE_TYPES:
            problems.append(f"{path}: type {kind!r}")
        elif kind == "object":
            problems += foxglove_readable(prop, path)
        elif kind == "array":
            item = prop.get("items", {})
            if item.get("type") not in FOXGLOVE_TYPES:
                problems.append(f"{path}[]: item type {item.get('type')!r}")
            elif item["type"] == "object":
                problems += foxglove_readable(item, path + "[]")
    return problems


def matches(value: Any, prop: dict[str, Any]) -> bool:
    """Whether a decoded JSON value has the schema's type (a number may be null: not finite)."""
    kind = prop["type"]
    if value is None:
        return kind in ("number", "array", "string", "integer")  # NaN numbers; ref until a node has one
    if kind == "number":
        return isinstance(value, int | float) and not isinstance(value, bool)
    if kind == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if kind == "boolean":
        return isinstance(value, bool)
    if kind == "string":
        return isinstance(value, str)
    if kind == "array":
        return isinstance(value, list) and all(matches(v, prop["items"]) for v in value)
    if kind == "object":
        extra = prop.get("additionalProperties")
        return isinstance(value, dict) and all(
            matches(v, prop["properties"].get(k) or extra or {"type": "?"}) for k, v in value.items())
    return False


def message_fields(schema_data: bytes, name: str) -> list[str]:
    """The field names of message `name` (e.g. "foxglove.SceneUpdate") in a FileDescriptorSet."""
    package, _, short = name.rpartition(".")
    for file in FileDescriptorSet.FromString(schema_data).file:
        if file.package == package:
            for message in file.message_type:
                if message.name == short:
                    return [f.name for f in message.field]
    return []


class Protobuf:
    """Decodes protobuf messages by their schema (name and descriptors), one decoder per schema."""

    def __init__(self) -> None:
        self.factory = DecoderFactory()
        self.ids: dict[tuple[str, bytes], int] = {}
        self.decoders: dict[int, Any] = {}

    def decode(self, name: str, data: bytes, message: bytes) -> Any:
        key = (name, data)
        schema_id = self.ids.setdefault(key, len(self.ids) + 1)
        if schema_id not in self.decoders:
            schema = Schema(id=schema_id, data=data, encoding="protobuf", name=name)
            self.decoders[schema_id] = self.factory.decoder_for("protobuf", schema)
        return self.decoders[schema_id](message)


def flat_earth(x_m: float, y_m: float, lat0: float, lon0: float) -> tuple[float, float]:
    """Latitude and longitude [deg] of a point x north, y east of an origin, from the WGS84 radii of
    curvature at the origin: within a millimetre of the ellipsoid for tens of metres."""
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)
    s = math.sin(math.radians(lat0))
    meridian = a * (1 - e2) / (1 - e2 * s * s) ** 1.5
    normal = a / math.sqrt(1 - e2 * s * s)
    return (lat0 + math.degrees(x_m / meridian), lon0 + math.degrees(y_m / (normal * math.cos(math.radians(lat0)))))
