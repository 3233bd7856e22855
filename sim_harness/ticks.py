"""A recording as time series per vessel: every message of a tick paired by its tick.

Three cases, told apart from the recording itself:

- **lockstep, with the world's truth** (a lockstep simulation): each vessel's row of tick k is built
  from the world's true hull and actuators of tick k (the truth's `hulls`, `actuators`), the act the
  world recorded of its tick k (its `records`: command, mode, outputs, s, k, flags, its reference;
  its telemetry of tick k where a recording has no records), the true hulls of its vessel leaders of
  tick k with the references in their acts of tick k (else in their states), and its virtual
  leaders' states of tick k (else their trajectories). These are the quantities the world records in
  `series.npz`, so the report equals the world's own metrics; telemetry, which goes out at the
  formation's lower `telemetry_hz`, and the states, which observers may sample (a lockstep recorder
  keeps those of every n-th tick: `Recording.state_every`), are not needed. A virtual leader's state
  between the kept ticks is its trajectory's, as its process computes it; one missing on a kept tick
  is said in the notes.
- **lockstep, without truth** (a lockstep recording without the world's truth keys): the same
  pairing by tick over the published states, which are the measured ones.
- **real time** (the field, or `--clock realtime`): ticks are not shared, so each follower's state is
  paired with its telemetry by sequence number (one node, one tick; telemetry goes out on every n-th
  tick, `Formation.telemetry_every`, so a state between takes its mode and flags from itself and its
  command and controller outputs from the newest telemetry of the n ticks before), and with each leader's newest
  state measured at or before it (by the sender times in the messages, on the synchronised clock),
  carried forward to the follower's time as the node does (`swarm.core.leaders.seen_leader`). The
  samples are put on the formation-rate grid, counted from each vessel's first state.

Lockstep is recognised by the world's truth, or by telemetry that gives every leader's age as 0 (a
lockstep node takes its leaders' states of the very tick). Log times are never used.

A tick is complete when every vessel has its row. The series run over the complete ticks up to the
last one; what lies beyond (a cut or interrupted recording, unequal sample counts at the end of a
real-time run) or between is left out and said in `Reading.notes`. A vessel whose messages stop for
good more than a second before the others (a killed process) is gone from then on: its rows keep
going as the world records a dead vessel (mode idle, no command), from the truth where there is one.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from formation_config.instant import body_state
from formation_config.model import Formation
from formation_config.references import formation_references
from formation_config.references import kinematics as ref_kinematics
from formation_config.steady import steady_tracks
from sim_harness.engine import CHANNELS, RunResult, RunSettings
from sim_harness.recording import Decoded, Progress, Recording, read_recording
from sim_harness.rows import NAN2, STALE_S, by_tick, hull_of, row, spans, virtual_view
from swarm.core.leaders import seen_leader
from vessel.errors import InputError
from vessel.model.geometry import PointKinematics, leader_kinematics
from vessel.model.reference import leader_view


@dataclass(frozen=True, slots=True)
class Reading:
    """A run read back: its series, what they are computed from, and what was left out."""

    result: RunResult
    source: str
    clock: str  # "lockstep" or "realtime"
    notes: list[str] = field(default_factory=list)


class _Lockstep:
    """Rows by tick from the tick numbers in the messages (lockstep recordings)."""

    def __init__(self, rec: Recording, truth: bool) -> None:
        self.f: Formation = rec.formation
        self.truth = truth
        self.virtual = {x.id for x in self.f.leaders}
        self.states = {i: by_tick(m) for i, m in rec.states.items()}
        self.tels = {i: by_tick(m) for i, m in rec.telemetry.items()}
        self.records = {i: by_tick(m, "tick") for i, m in rec.records.items()}
        if truth and self.records:  # the world's records of each tick stand for the telemetry
            self.tels = self.records
        self.hulls = {i: by_tick(m, "tick") for i, m in rec.hulls.items()}
        self.acts = {i: by_tick(m, "tick") for i, m in rec.actuators.items()}
        self.period = 1.0 / self.f.rate_hz
        self.gone: dict[str, int] = {}  # vessel -> the first tick it is gone
        self.trajectories = {x.id: x.trajectory for x in self.f.leaders}
        self.from_trajectory: dict[str, set[int]] = {}  # virtual leader -> ticks whose state was lost
        self.state_every = rec.state_every  # the recorder kept the states of every n-th tick (lockstep)

    def _own(self, vid: str) -> dict[int, Decoded]:
        return self.hulls.get(vid, {}) if self.truth else self.states.get(vid, {})

    def _leader(self, x: str, k: int, t: float, d_m: float, feedback: float) -> PointKinematics | None:
        published = self.states.get(x, {}).get(k)
        if x in self.virtual:
            if published is None:  # not recorded (sampled out, or published before the recorder listened):
                if k % self.state_every == 0:  # from its trajectory, as its process computes it
                    self.from_trajectory.setdefault(x, set()).add(k)
                return leader_kinematics(*body_state(self.trajectories[x], t))
            return virtual_view(published)
        if not self.truth:
            return None if published is None else seen_leader(*hull_of(published), published.get("ref"), 0.0,
                                                               d_m, feedback)[0]
        hull = self.hulls.get(x, {}).get(k)
        if hull is None:
            return None
        own = self.records.get(x, {}).get(k) or published  # the reference it published at tick k
        if own is not None and own.get("ref") is not None:
            return seen_leader(*hull_of(hull), own["ref"], 0.0, d_m, feedback)[0]
        # No reference of its own this tick (its process gone): its place in the formation, as the world has it.
        ref = formation_references(self.f, t)[0].get(x)
        return leader_view(leader_kinematics(*hull_of(hull)), None if ref is None else ref_kinematics(ref),
                           d_m, feedback)

    def rows(self, vid: str, k: int, gone: bool) -> list[float] | None:
        vessel = self.f.vessel(vid)
        own = self._own(vid).get(k)
        tel = None if gone else self.tels.get(vid, {}).get(k)
        if (not gone and tel is None) or (own is None and (self.truth or not gone)):
            return None
        t = own["t"] if self.truth and own is not None else k * self.period
        hull = None if own is None else hull_of(own)[0]
        act = self.acts.get(vid, {}).get(k) if self.truth else None
        if self.truth and act is None:
            return None
        leads = []
        for x in vessel.follow.leaders:
            view = self._leader(x, k, t, self.f.control_distance(x), vessel.settings.leader_feedback)
            if view is None and not (gone or (x in self.gone and k >= self.gone[x])):
                return None
            leads.append(view)
        actual = (act["n_rps"], act["alpha_rad"]) if act is not None else NAN2
        return row(t, vessel.settings.d_m, vessel.follow_spec(), hull, actual, tuple(leads), tel)

    def last_ticks(self) -> dict[str, int]:
        """Each vessel's last tick with its telemetry (or record) and its own state (or truth)."""
        out = {}
        for v in self.f.vessels:
            own, tels = self._own(v.id), self.tels.get(v.id, {})
            both = [k for k in own if k in tels]
            out[v.id] = max(both) if both else -1
        return out

    def build(self) -> tuple[dict[str, list[list[float]]], list[str]]:
        ids = [v.id for v in self.f.vessels]
        last = self.last_ticks()
        end = max(last.values(), default=-1)
        grace = round(self.f.rate_hz)  # a second of ticks
        self.gone = {v: last[v] + 1 for v in ids if last[v] + grace < end}
        notes = [f"{v} sends nothing from tick {k} (t = {k * self.period:.2f} s) on, while the others go on: "
                 "taken as gone (its process ended), its rows as the world records a vessel without computer"
                 for v, k in sorted(self.gone.items())]
        top = max((max(self._own(v), default=-1) for v in ids), default=-1)
        rows: dict[str, list[list[float]]] = {v: [] for v in ids}
        complete: list[int] = []
        missing: dict[int, list[str]] = {}
        for k in range(top + 1):
            got = {v: self.rows(v, k, v in self.gone and k >= self.gone[v]) for v in ids}
            lacking = [v for v, r in got.items() if r is None]
            if lacking:
                missing[k] = lacking
                continue
            complete.append(k)
            for v, r in got.items():
                rows[v].append(r)  # type: ignore[arg-type]
        notes += [f"{x}'s states of ticks {spans(sorted(ks))} are not in the recording: taken from its "
                  "trajectory in the formation (a virtual leader's state in lockstep depends on time alone)"
                  for x, ks in sorted(self.from_trajectory.items())]
        if not complete:
            return rows, notes
        last_complete = complete[-1]
        inside = [k for k in missing if k < last_complete]
        after = sorted(k for k in missing if k > last_complete)
        if inside:
            notes.append(f"{len(inside)} incomplete ticks left out: {spans(inside)}")
        if after:
            who = ", ".join(missing[after[0]])
            notes.append(f"cut: reported up to tick {last_complete} (t = {last_complete * self.period:.2f} s), the "
                         f"last complete one; ticks {spans(after)} are incomplete (at tick {after[0]} nothing "
                         f"whole from {who}) and were left out")
        return rows, notes


class _Realtime:
    """Rows on the formation-rate grid from sender times (real-time recordings)."""

    def __init__(self, rec: Recording) -> None:
        self.f = rec.formation
        self.virtual = {x.id for x in self.f.leaders}
        self.period = 1.0 / self.f.rate_hz
        self.timeline = {i: sorted((m["t"], j, m) for j, m in enumerate(ms)) for i, ms in rec.states.items()}
        self.times = {i: [x[0] for x in tl] for i, tl in self.timeline.items()}
        self.samples: dict[str, list[tuple[float, Decoded, Decoded]]] = {}
        self.without_state: dict[str, tuple[int, int]] = {}  # telemetry before the first state, after the last
        every = self.f.telemetry_every
        for v in self.f.vessels:
            states, tels = by_tick(rec.states.get(v.id, [])), by_tick(rec.telemetry.get(v.id, []))
            paired = ((s, _held(tels, k, every, s)) for k, s in states.items())
            self.samples[v.id] = sorted(((s["t"], s, tel) for s, tel in paired if tel is not None), key=lambda x: x[0])
            if states:
                lone = [k for k in tels if k not in states]
                self.without_state[v.id] = (sum(k < min(states) for k in lone), sum(k > max(states) for k in lone))

    def _leader(self, x: str, t: float, d_m: float, feedback: float) -> PointKinematics | None:
        times = self.times.get(x, [])
        i = bisect.bisect_right(times, t) - 1
        if i < 0 or t - times[i] > STALE_S:
            return None
        m = self.timeline[x][i][2]
        age = t - times[i]
        if x in self.virtual:
            return virtual_view(m, age)
        return seen_leader(*hull_of(m), m.get("ref"), age, d_m, feedback)[0]

    def build(self) -> tuple[dict[str, list[list[float]]], list[str]]:
        ids = [v for v in self.samples if self.samples[v]]
        notes = [f"{v} has no state with telemetry: left out" for v in self.samples if not self.samples[v]]
        if not ids:
            return {}, notes
        t0 = min(self.samples[v][0][0] for v in ids)
        grid: dict[str, dict[int, tuple[float, Decoded, Decoded]]] = {}
        for v in ids:
            first = self.samples[v][0][0]
            offset = round((first - t0) / self.period)
            cells: dict[int, tuple[float, Decoded, Decoded]] = {}
            for sample in self.samples[v]:
                cells.setdefault(offset + round((sample[0] - first) / self.period), sample)
            grid[v] = cells
        ends = {v: max(grid[v]) for v in ids}
        end = max(ends.values())
        gone = {v: ends[v] + 1 for v in ids if ends[v] + round(self.f.rate_hz) < end}
        notes += [f"{v} sends nothing from t = {k * self.period:.2f} s on, while the others go on: taken as "
                  "gone (its process ended)" for v, k in sorted(gone.items())]
        alive_end = min(ends[v] for v in ids if v not in gone)
        start = max(min(grid[v]) for v in ids)
        rows: dict[str, list[list[float]]] = {v: [] for v in ids}
        skipped = []
        for k in range(start, alive_end + 1):
            if not all(k in grid[v] or (v in gone and k >= gone[v]) for v in ids):
                skipped.append(k)
                continue
            for v in ids:
                vessel = self.f.vessel(v)
                if v in gone and k >= gone[v]:
                    rows[v].append(row(k * self.period, vessel.settings.d_m, vessel.follow_spec(), None, NAN2,
                                       (None,) * len(vessel.follow.leaders), None))
                    continue
                t_s, state, tel = grid[v][k]
                leads = tuple(self._leader(x, t_s, self.f.control_distance(x), vessel.settings.leader_feedback)
                              for x in vessel.follow.leaders)
                rows[v].append(row(k * self.period, vessel.settings.d_m, vessel.follow_spec(), hull_of(state)[0],
                                   NAN2, leads, tel))
        cut = {v: sum(1 for k in grid[v] if k > alive_end or k < start) for v in ids}
        if any(cut.values()):
            notes.append(f"cut: reported on t = {start * self.period:.2f}-{alive_end * self.period:.2f} s, where "
                         "every vessel has its samples; left out at the ends: "
                         + ", ".join(f"{v} {n}" for v, n in cut.items() if n))
        if skipped:
            notes.append(f"{len(skipped)} ticks without a sample of every vessel left out")
        held = sum(1 for v in ids for cell in grid[v].values() if cell[2].get("held"))
        if held:
            notes.append(f"telemetry at {self.f.telemetry_hz:g} Hz: {held} rows between its samples take mode and "
                         "flags from their state, command and controller outputs from the newest telemetry before")
        lone = {v: n for v, n in self.without_state.items() if any(n)}
        if lone:
            notes.append("cut: telemetry without a state (a node running without navigation: before the world's "
                         "first tick, after its last) left out: "
                         + ", ".join(f"{v} {a} before, {b} after" for v, (a, b) in lone.items()))
        return rows, notes


def _held(tels: dict[int, Decoded], k: int, every: int, state: Decoded) -> Decoded | None:
    """The telemetry of tick k, or the newest of the `every` - 1 ticks before it with the state's own
    mode and flags (telemetry goes out on every `every`-th tick and at a change of mode)."""
    if k in tels:
        return tels[k]
    for j in range(k - 1, k - every, -1):
        if j in tels:
            tel = tels[j]
            return {**tel, "mode": state.get("mode", tel["mode"]), "flags": state.get("flags", tel["flags"]),
                    "held": True}
    return None


def _world_notes(rec: Recording, end_s: float | None) -> list[str]:
    """What the world's own alerts say of the run: planned against recorded, or not ended."""
    alerts = rec.alerts.get("world", [])
    start = next((a for a in alerts if a.get("code") == "sim.start"), None)
    if start is None or any(a.get("code") == "sim.end" for a in alerts):
        return []
    reached = "no complete tick" if end_s is None else f"reported up to t = {end_s:.2f} s"
    return [f"cut: the run did not end (its world set out on a {start.get('text', 'run')} and never said it "
            f"was done: stopped or interrupted); {reached}"]


def _lockstep(rec: Recording) -> bool:
    ages = [a for tels in rec.telemetry.values() for m in tels for a in (m.get("leader_ages_s") or {}).values()]
    return bool(ages) and all(a == 0.0 for a in ages)


def reading(rec: Recording) -> Reading:
    """The recording's series per vessel (see the module docstring)."""
    f = rec.formation
    truth = any(rec.hulls.get(v.id) for v in f.vessels)
    if truth or _lockstep(rec):
        rows, notes = _Lockstep(rec, truth).build()
        clock = "lockstep"
        source = ("the world's true states and actuators (lockstep), paired with telemetry and leaders by tick"
                  if truth else "the published (measured) states (lockstep), paired by tick; actual actuators "
                  "not recorded")
    else:
        rows, notes = _Realtime(rec).build()
        clock = "realtime"
        source = ("the published (measured) states (real time), paired with each leader's state by sender time; "
                  "actual actuators not recorded")
    series: dict[str, dict[str, Any]] = {}
    for vid, r in rows.items():
        if not r:
            continue
        arr = np.array(r, dtype=float)
        s = {c: arr[:, i] for i, c in enumerate(CHANNELS)}
        track = steady_tracks(f, s["t"]).get(vid)
        if track is not None:
            s["shape"] = np.where(track.realisable, np.hypot(s["px"] - track.point_x, s["py"] - track.point_y),
                                  np.nan)
        series[vid] = s
    end_s = max((float(s["t"][-1]) for s in series.values() if s["t"].size), default=None)
    return Reading(RunResult(f, RunSettings(), series, {}), source, clock,
                   rec.notes() + notes + _world_notes(rec, end_s))


def world_series(npz: Path, formation: Formation) -> RunResult:
    """The series a world process wrote (`series.npz`: every vessel's channels, true states)."""
    data = np.load(npz)
    series: dict[str, dict[str, Any]] = {}
    for key in data.files:
        vid, channel = key.split("/", 1)
        series.setdefault(vid, {})[channel] = data[key]
    return RunResult(formation, RunSettings(), series, {})


def load_run(path: Path, progress: Progress | None = None) -> Reading:
    """A run folder (`swarm sim run --out`: the world's `series.npz`, with the formation of its
    recording) or an `.mcap` recording (`reading`)."""
    if path.is_dir():
        npz = path / "series.npz"
        if not npz.is_file():
            return reading(read_recording(path / "run.mcap", progress))
        rec = read_recording(path / "run.mcap", progress)
        return Reading(world_series(npz, rec.formation), "the world's series (series.npz: true states)",
                       "lockstep" if rec.hulls or _lockstep(rec) else "realtime", rec.notes())
    if path.suffix == ".mcap":
        return reading(read_recording(path, progress))
    raise InputError(f"'{path}' is neither a run folder nor an .mcap recording")
