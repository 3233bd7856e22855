"""Records you can trust (issue 13): what a lockstep run's MCAP says against the run itself, and what
the recorder's picture of the fleet costs.

For each case (paper-straight 120 s as `make demo` runs it, the 7-vessel wedge 40 s), one
`swarm sim run --engine processes --clock lockstep` and one `swarm report` of its recording:
- `max_length_diff_m`: the largest difference between the world's metrics (true states) and the
  report's (from nothing but the MCAP) over the length metrics of every follower; the acceptance is
  0.002 m. `max_other_diff`: the same over times, fractions and counts.
- `log_span_s` against `duration_s`: the recording's log times run on simulated time (virtual
  leaders publish up to 20 ticks, 1 s, ahead of the clock).
- `schemas_without_fields`: channels whose schema names no field (0 expected).

Then the recorder's write path, replayed in this process from the paper-straight recording's
states, telemetry and alerts in their order of arrival: each message encoded as on the wire and
given to `swarm.observe.bridge.Bridge` (decode, JSON, the picture), once with the Foxglove picture (scenes,
frame transforms, fixes about an origin) and once without, the baseline of the same run. The ratio
is what the picture adds to the recorder's work per message. The world's truth, which the picture
does not read, is left out of the replay: the ratio is an upper bound for the whole write path.

    .venv/bin/python bench/bench_records.py [--quick]

Prints one JSON object. `--quick`: paper-straight 40 s only.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from swarm.observe.bridge import Bridge  # noqa: E402
from swarm.wire import codec  # noqa: E402
from vessel.model.dynamics import BodyAcceleration, HullState  # noqa: E402

LENGTHS = ("rms_error_m", "max_error_m", "error_end_m", "lateral_drift_m", "min_separation_m",
           "shape_error_rms_m", "shape_error_max_m")
SWARM = [sys.executable, "-m", "swarm"]


def _run(args: list[str]) -> tuple[dict[str, Any], float]:
    started = time.perf_counter()
    proc = subprocess.run([*SWARM, *args, "--json"], cwd=ROOT, capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - started
    if proc.returncode != 0:
        raise SystemExit(f"swarm {' '.join(args)} failed: {proc.stderr.strip()[-400:]}")
    return json.loads(proc.stdout), wall


def _compare(world: dict[str, Any], report: dict[str, Any]) -> tuple[float, float]:
    lengths, others = 0.0, 0.0
    for vid, expected in world.items():
        for key, got in report[vid].items():
            value = expected.get(key)
            if value is None or got is None or isinstance(value, str):
                if (value is None) != (got is None):
                    return float("inf"), float("inf")
                continue
            diff = abs(float(got) - float(value))
            if key in LENGTHS:
                lengths = max(lengths, diff)
            else:
                others = max(others, diff)
    return lengths, others


def case(name: str, scenario: str, duration: float, folder: Path) -> dict[str, Any]:
    out = folder / name
    sim, sim_wall = _run(["sim", "run", scenario, "--engine", "processes", "--clock", "lockstep",
                          "--duration", f"{duration:g}", "--out", str(out)])
    report, report_wall = _run(["report", str(out / "run.mcap"), "-o", str(out / "report")])
    lengths, others = _compare(sim["followers"], report["followers"])
    with (out / "run.mcap").open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics is not None
    stats = summary.statistics
    empty = 0
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        if schema.encoding == "jsonschema" and not json.loads(schema.data).get("properties"):
            empty += 1
    return {"case": name, "duration_s": duration, "followers": len(sim["followers"]),
            "sim_wall_s": round(sim_wall, 2), "real_time_factor": round(duration / sim_wall, 2),
            "report_wall_s": round(report_wall, 2), "max_length_diff_m": lengths, "max_other_diff": others,
            "log_span_s": round((stats.message_end_time - stats.message_start_time) / 1e9, 3),
            "messages": stats.message_count, "channels": len(summary.channels),
            "schemas_without_fields": empty, "mcap_mb": round((out / "run.mcap").stat().st_size / 1e6, 2),
            "report_notes": report.get("notes", [])}


def _message(kind: str, d: dict[str, Any]) -> codec.Message | None:
    """A recorded JSON message back as the codec's message (state, telemetry, alert)."""
    def num(v: Any) -> float:
        return float("nan") if v is None else float(v)

    if kind == "state":
        hull = HullState(*(num(d[k]) for k in ("x", "y", "theta", "u", "v", "r")))
        accel = BodyAcceleration(*(num(d[k]) for k in ("u_dot", "v_dot", "r_dot")))
        ref = None if d["ref"] is None else tuple(num(v) for v in d["ref"])
        return codec.VesselState(d["id"], d["seq"], d["t"], hull, accel, d["mode"], d["flags"], ref, d["epoch"])
    if kind == "telemetry":
        pairs = {k: tuple(num(v) for v in d[k]) for k in ("outputs", "desired", "s", "k", "w_hat")}
        return codec.Telemetry(d["id"], d["seq"], d["t"], d["mode"], d["reason"], num(d["n_rps"]),
                               num(d["alpha_rad"]), pairs["outputs"], pairs["desired"], pairs["s"], pairs["k"],
                               num(d["error_m"]), d["flags"], d["rejected"],
                               {k: num(v) for k, v in d["leader_ages_s"].items()}, pairs["w_hat"],
                               num(d["shape_error_m"]))
    if kind == "alert":
        return codec.Alert(d["id"], d["t"], d["level"], d["code"], d["text"])
    return None


def bridge_cost(recording: Path, rounds: int = 3) -> dict[str, Any]:
    """Microseconds a message through the recorder's bridge, with the picture and without."""
    formation_text = None
    payloads: list[tuple[str, bytes]] = []
    with recording.open("rb") as fh:
        for _schema, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            kind = channel.metadata.get("kind", "")
            if channel.message_encoding != "json":
                continue  # the recorder's own picture: made again below
            data = json.loads(message.data)
            if kind == "formation" and formation_text is None:
                formation_text = data["toml"]
            msg = _message(kind, data)
            if msg is not None:
                payloads.append((channel.topic, codec.encode(msg)))
    assert formation_text is not None
    from formation_config.fileformat import parse_formation

    formation = parse_formation(formation_text, "recording")
    results: dict[str, list[float]] = {"without": [], "with": []}
    scenes = 0
    for _round in range(rounds):
        for label, picture in (("without", False), ("with", True)):
            bridge = Bridge(formation.fleet, True, formation, (47.3769, 8.5417), 5.0, scenes=picture)
            clock = time.perf_counter
            started = clock()
            written = 0
            for key, payload in payloads:
                outs = bridge.accept(key, codec.decode(payload))
                written += sum(len(o.data) for o in outs)
                if picture:
                    scenes += sum(1 for o in outs if o.channel.topic.endswith("/scene"))
            results[label].append((clock() - started) / len(payloads) * 1e6)
    best = {k: min(v) for k, v in results.items()}
    return {"messages": len(payloads), "us_per_message_without_picture": round(best["without"], 2),
            "us_per_message_with_picture": round(best["with"], 2),
            "ratio": round(best["with"] / best["without"], 3), "scenes_per_round": scenes // rounds,
            "rounds": rounds, "best_of": "min over rounds"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="paper-straight 40 s only")
    args = parser.parse_args()
    load = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench-records-") as tmp:
        folder = Path(tmp)
        wedge = folder / "w7.toml"
        subprocess.run([*SWARM, "formation", "new", str(wedge), "--fleet", "w7", "--shape", "wedge", "--count", "7"],
                       cwd=ROOT, check=True, capture_output=True)
        cases = [("paper-straight", "paper-straight", 40.0 if args.quick else 120.0)]
        if not args.quick:
            cases.append(("wedge-7", str(wedge), 40.0))
        runs = [case(name, scenario, duration, folder) for name, scenario, duration in cases]
        cost = bridge_cost(folder / "paper-straight" / "run.mcap")
    print(json.dumps({"bench": "records", "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
                      "load_before": [round(x, 2) for x in load], "load_after": [round(x, 2) for x in os.getloadavg()],
                      "runs": runs, "recorder_bridge": cost}, indent=2))


if __name__ == "__main__":
    main()
