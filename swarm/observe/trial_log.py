"""Trial recordings: the MCAP layout that `swarm hw trial` and `swarm sim trial` both write and
`swarm identify` reads.

Channels (JSON messages, one JSON schema each, log time = trial time in ns):

    trial/boat    once, first: the vessel parameter file in use (geometry, limits, measurement
                  bounds), the actuator model (motor_lag_s, rudder_rate_deg_s), where the
                  accelerations come from ("measured": the navigation measures them; "derived":
                  a filtered difference of velocities, not fit for identification), and the source
                  ("field" or "simulation")
    trial/plan    once: the plan's TOML text and name
    trial/nav     per tick: t, x, y, theta, u, v, r, u_dot, v_dot, r_dot (null where unknown)
    trial/act     per tick: t, n_rps, alpha_rad (the command sent at t), leg (-1 neutral)
    trial/event   faults and notes: t, level, text

A tick without navigation (a lost fix) writes no nav message; its act is still written.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from vessel.analysis.trial_signals import TrialRecord
from vessel.errors import InputError
from vessel.model.params import VesselParams, parse_params
from vessel.model.params_text import format_params

TOPICS = ("trial/boat", "trial/plan", "trial/nav", "trial/act", "trial/event")
NAV_FIELDS = ("x", "y", "theta", "u", "v", "r", "u_dot", "v_dot", "r_dot")


def _finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


class TrialLog:
    """Writes one trial recording; `close()` finishes the index (a crash loses only the last chunk)."""

    def __init__(self, path: Path, params: VesselParams, plan_text: str, plan_name: str, *,
                 motor_lag_s: float, rudder_rate_rad_s: float, accelerations: str, source: str) -> None:
        self._file: IO[bytes] = Path(path).open("wb")  # noqa: SIM115 (closed by close())
        self._writer = Writer(self._file, chunk_size=64 * 1024, compression=CompressionType.NONE)
        self._writer.start(profile="", library="usv-swarm")
        self._channels: dict[str, int] = {}
        for topic in TOPICS:
            schema = self._writer.register_schema(name=f"swarm.{topic.replace('/', '.')}", encoding="jsonschema",
                                                  data=json.dumps({"type": "object", "title": topic}).encode())
            self._channels[topic] = self._writer.register_channel(topic=topic, message_encoding="json",
                                                                  schema_id=schema)
        self._count = 0
        self._put("trial/boat", 0.0, {"params_toml": format_params(params), "motor_lag_s": motor_lag_s,
                                      "rudder_rate_deg_s": math.degrees(rudder_rate_rad_s),
                                      "accelerations": accelerations, "source": source})
        self._put("trial/plan", 0.0, {"name": plan_name, "toml": plan_text})

    def _put(self, topic: str, t: float, data: dict[str, Any]) -> None:
        ns = max(0, round(t * 1e9))
        self._writer.add_message(channel_id=self._channels[topic], log_time=ns, publish_time=ns,
                                 data=json.dumps(data).encode(), sequence=self._count)
        self._count += 1

    def nav(self, t: float, values: tuple[float | None, ...]) -> None:
        self._put("trial/nav", t, {"t": t, **{k: _finite_or_none(v) for k, v in zip(NAV_FIELDS, values, strict=True)}})

    def act(self, t: float, n_rps: float, alpha_rad: float, leg: int) -> None:
        self._put("trial/act", t, {"t": t, "n_rps": n_rps, "alpha_rad": alpha_rad, "leg": leg})

    def event(self, t: float, level: str, text: str) -> None:
        self._put("trial/event", t, {"t": t, "level": level, "text": text})

    def close(self) -> None:
        if not self._file.closed:
            self._writer.finish()
            self._file.close()


@dataclass(frozen=True, slots=True)
class TrialRecording:
    path: Path
    params: VesselParams
    plan_name: str
    plan_toml: str
    accelerations: str
    source: str
    record: TrialRecord
    events: tuple[str, ...]


def read_trial(path: Path) -> TrialRecording:
    """A trial recording as arrays; every way it cannot be used is one sentence naming the file."""
    if not path.is_file():
        raise InputError(f"recording '{path}' does not exist")
    found: dict[str, list[dict[str, Any]]] = {topic: [] for topic in TOPICS}
    try:
        with path.open("rb") as fh:
            for _schema, channel, message in make_reader(fh).iter_messages(log_time_order=True):
                if channel.topic in found:
                    found[channel.topic].append(json.loads(message.data))
    except Exception as exc:
        raise InputError(f"recording '{path}' cannot be read as MCAP ({type(exc).__name__}: {exc})") from exc
    missing = [t for t in ("trial/boat", "trial/nav", "trial/act") if not found[t]]
    if missing:
        raise InputError(f"recording '{path}' is not a trial recording: it has no {', '.join(missing)} channel "
                         f"(record trials with 'swarm hw trial' or 'swarm sim trial')")
    boat = found["trial/boat"][0]
    params = parse_params(boat["params_toml"], f"{path}:trial/boat")
    acts = {round(a["t"], 6): a for a in found["trial/act"]}
    rows = [(n, acts[round(n["t"], 6)]) for n in found["trial/nav"] if round(n["t"], 6) in acts]
    if len(rows) < 2:
        raise InputError(f"recording '{path}' has fewer than two ticks with both navigation and commands")

    def col(key: str) -> np.ndarray:
        return np.array([math.nan if n[key] is None else n[key] for n, _ in rows], dtype=float)

    missing_nav = [k for k in ("x", "y", "theta", "u", "v", "r") if not np.all(np.isfinite(col(k)))]
    if missing_nav:
        raise InputError(f"recording '{path}' lacks navigation channel(s) {', '.join(missing_nav)} on some ticks")
    acc = tuple(col(k) for k in ("u_dot", "v_dot", "r_dot"))
    accelerations = boat["accelerations"] if all(np.all(np.isfinite(a)) for a in acc) else "none"
    record = TrialRecord(col("t"), col("x"), col("y"), col("theta"), col("u"), col("v"), col("r"),
                         (acc[0], acc[1], acc[2]) if accelerations == "measured" else None,
                         np.array([a["n_rps"] for _, a in rows], dtype=float),
                         np.array([a["alpha_rad"] for _, a in rows], dtype=float),
                         np.array([a["leg"] for _, a in rows], dtype=np.int64),
                         float(boat["motor_lag_s"]), math.radians(float(boat["rudder_rate_deg_s"])))
    plan = found["trial/plan"][0] if found["trial/plan"] else {"name": path.stem, "toml": ""}
    return TrialRecording(path, params, plan["name"], plan["toml"], accelerations, boat["source"], record,
                          tuple(e["text"] for e in found["trial/event"]))
