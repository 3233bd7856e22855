"""The in-process engine: every hull and controller of a formation stepped in one loop.

Each control tick (the formation rate) every vessel measures its state; every follower then sees
its leaders' states of the same tick (virtual leaders exactly, vessels as measured and published,
accelerations included) and computes its command; then every plant is integrated to the next tick
on a finer step in one shared environment. The order makes the run deterministic and equal to the
lockstep many-process run. Random streams are keyed by the seed and the vessel id, never by order.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from formation_config.instant import Reference, Sample, body_state_of, sample_at
from formation_config.live import LiveFormation, LogEntry
from formation_config.model import Formation, Vessel
from formation_config.references import kinematics as ref_kinematics
from formation_config.steady import evaluation_order, start_pose, start_poses
from sim_harness.engine_exchange import advise, published_states, seen_leader
from sim_harness.engine_live import formation_ids, live_changes
from sim_harness.environment import Environment, EnvironmentSpec, Event
from sim_harness.plant import ActuatorModel, Measurement, NormalStream, Perturbation, Plant, SensorNoise, plant_params
from swarm.core.contact_tracks import ScriptedContact
from swarm.core.contacts import Contact
from swarm.core.control import ControlOptions, control_stack
from swarm.core.fleet_pilot import body_of
from swarm.core.fleet_watch import FleetWatch, contact_keeps
from swarm.core.leaders import Seen
from swarm.core.lost import LostHulls
from swarm.core.traffic import TrafficBook, TrafficRule
from swarm.wire.keys import SUPERVISOR_ID as SUPERVISOR
from vessel.control.modes import Command, Mode
from vessel.control.stack import ControlStack, TickReport
from vessel.control.table import TABLES, ControlTable
from vessel.model.geometry import PointKinematics, control_point, leader_kinematics
from vessel.model.params import VesselParams
from vessel.model.propulsion import ActuatorCommand
from vessel.model.reference import leader_view
from vessel.model.relation import desired_or_nearest

FloatArray = NDArray[np.float64]
MODES = list(Mode)
_MODE_NUMBERS = {mode: float(i) for i, mode in enumerate(MODES)}  # the mode channel's values
CHANNELS = ("t", "x", "y", "theta", "u", "v", "r", "px", "py", "pdx", "pdy", "error", "lateral",
            "n_cmd", "alpha_cmd", "n", "alpha", "mode", "y1", "y2", "yd1", "yd2", "s1", "s2", "k1", "k2",
            "saturated", "violation", "det_low", "shape")


@dataclass(frozen=True, slots=True)
class RunSettings:
    duration_s: float = 120.0
    seed: int = 1
    controller: str | ControlTable = "smc"  # a name in vessel.control.table.TABLES, or a table
    perturbation: Perturbation = "worst"
    noise: bool = True
    plant_step_s: float = 0.01
    environment: EnvironmentSpec = EnvironmentSpec()
    initial_offset_m: tuple[float, float] = (-1.0, 0.5)  # behind, to starboard of the steady place
    initial_speed_mps: float = 0.3
    start_offsets_m: tuple[tuple[str, float, float], ...] = ()  # (id, ahead, right): a vessel's own offset
    init_timeout_s: float = 30.0
    planner_rate_mps: float = 0.2
    layer_sampling: float = 1.0  # 0 keeps the file's phi even where it chatters at this rate
    observer: bool = True  # False: w_hat = 0, the paper's law exactly
    references: bool = True  # False: followers see vessel leaders as measured (no references published)
    give_way: bool = True  # False: course keeping and rejoin do not keep clear of leaders
    smoothing: bool = True  # False: controllers read the measured rates unfiltered (vessel.control.smoothing)
    traffic: bool = True  # False: no supervisor's traffic advisories (swarm.core.traffic)
    repair: bool = True  # a lost vessel's followers repair the graph (False: they fly on without it; in-process only)
    hull: VesselParams | None = None  # the true hull of every vessel (a calibrated boat); None: perturbation
    events: tuple[Event, ...] = ()
    actuators: ActuatorModel = ActuatorModel()
    contacts: tuple[ScriptedContact, ...] = ()  # other craft on scripted tracks (`swarm.core.contact_tracks`)
    colregs: bool = True  # False: the fleet takes no notice of contacts (the encounter suite's comparison)


Truth = dict[str, tuple[PointKinematics, PointKinematics | None, float]]
"""Every node's true kinematics, its reference (None where it has none) and its d."""


def stream(seed: int, name: str, purpose: int) -> np.random.Generator:
    """A random stream that depends only on the seed, the id and its purpose."""
    return np.random.default_rng([seed, zlib.crc32(name.encode("utf-8")), purpose])


@dataclass
class Boat:
    """One simulated hull: the true plant, its navigation noise and its recorded time series."""

    vessel: Vessel
    plant: Plant
    sensor_rng: NormalStream  # the navigation noise's stream
    noise: SensorNoise
    rows: list[tuple[float, ...]] = field(default_factory=list)  # one a tick, values in `CHANNELS` order


@dataclass(frozen=True, slots=True)
class RunResult:
    """Time series per vessel (arrays keyed by `CHANNELS`) and the run's settings."""

    formation: Formation
    settings: RunSettings
    series: dict[str, dict[str, FloatArray]]
    plant_params: dict[str, object]
    log: list[LogEntry] = field(default_factory=list)  # changes of the formation, as the supervisor says them
    contacts: dict[str, dict[str, FloatArray]] = field(default_factory=dict)  # each contact's t, x, y
    encounters: list[dict[str, object]] = field(default_factory=list)  # the fleet's (`fleet_pilot.Encounter.row`)


def control_options(settings: RunSettings) -> ControlOptions:
    """The run's use of the controllers (the many-process run gives its nodes the same)."""
    table = TABLES[settings.controller] if isinstance(settings.controller, str) else settings.controller
    return ControlOptions(table, settings.planner_rate_mps, settings.layer_sampling,
                          settings.observer, settings.init_timeout_s, settings.give_way, settings.smoothing)


def controllers(formation: Formation, settings: RunSettings) -> dict[str, ControlStack]:
    """Every follower's control stack, as its node builds it (`swarm.core.control.control_stack`)."""
    options = control_options(settings)
    return {v.id: control_stack(v, formation.rate_hz, options, min_separation_m=formation.checks.min_separation_m)
            for v in formation.vessels}


def leader_samples(formation: Formation, t: float) -> dict[str, Sample]:
    """Every virtual leader's trajectory sample at t: one evaluation a tick serves its state and its
    reference."""
    return {leader.id: sample_at(leader.trajectory, t) for leader in formation.leaders}


def virtual_kinematics(formation: Formation, t: float, samples: Mapping[str, Sample] | None = None,
                       shifted: Mapping[str, Reference] | None = None) -> dict[str, PointKinematics]:
    """Virtual leaders at t, through the same numbers a leader process publishes (`body_state`);
    `shifted`: their references where the fleet's shift has moved them (`swarm.core.fleet_pilot`)."""
    samples = leader_samples(formation, t) if samples is None else samples
    return {leader.id: leader_kinematics(*(body_state_of(samples[leader.id]) if shifted is None
                                           else body_of(ref_kinematics(shifted[leader.id]))))
            for leader in formation.leaders}


def planned(watch: FleetWatch, formation: Formation, t: float, samples: Mapping[str, Sample] | None = None,
            order: Sequence[Vessel] | None = None) -> Planned:
    """The plan of a tick under the fleet's shift (`swarm.core.fleet_watch.FleetWatch.plan`) with the
    virtual leaders' kinematics: both engines' worlds and the in-process loop take it here."""
    samples = leader_samples(formation, t) if samples is None else samples
    refs, slots, shifted, contacts = watch.plan(formation, t, samples, None, order)
    return refs, slots, virtual_kinematics(formation, t, samples, refs if shifted else None), shifted, contacts


Planned = tuple[dict[str, Reference], dict[str, tuple[float, float]], dict[str, PointKinematics], bool,
                tuple[Contact, ...]]


def point_error(px: float, py: float,
                target: tuple[tuple[float, float], tuple[float, float]] | None) -> tuple[float, float, float, float]:
    """(desired x, desired y, error, lateral offset) of a control point at (px, py) against the
    relation's desired point and velocity; NaN where there is none. Lateral is positive to starboard
    of the desired path."""
    if target is None:
        return math.nan, math.nan, math.nan, math.nan
    (pdx, pdy), (vx, vy) = target
    speed = math.hypot(vx, vy)
    lateral = ((py - pdy) * vx - (px - pdx) * vy) / speed if speed > 1e-9 else math.nan
    return pdx, pdy, math.hypot(px - pdx, py - pdy), lateral


class SimWorld:
    """Every hull of a formation in one shared environment: measure, integrate, record the truth.

    The in-process engine and the world process both drive this, so that they compute the same."""

    def __init__(self, formation: Formation, settings: RunSettings) -> None:
        self.formation = formation
        self.settings = settings
        starts = start_poses(formation, settings.initial_offset_m, settings.initial_speed_mps)
        for vid, ahead, right in settings.start_offsets_m:
            starts[vid] = start_pose(formation, vid, (ahead, right), settings.initial_speed_mps)
        self.boats: dict[str, Boat] = {}
        for vessel in formation.vessels:
            s = vessel.settings
            true = settings.hull or plant_params(s.params, settings.perturbation, stream(settings.seed, vessel.id, 1),
                                                 s.d_m)
            self.boats[vessel.id] = Boat(vessel, Plant(true, starts[vessel.id], settings.actuators),
                                         NormalStream(stream(settings.seed, vessel.id, 2)),
                                         SensorNoise.table_2(s.params, settings.noise))
        self.env = Environment(settings.environment, stream(settings.seed, "environment", 0))
        self.dt = 1.0 / formation.rate_hz
        self.substeps = max(1, round(self.dt / settings.plant_step_s))
        self.ticks = round(settings.duration_s * formation.rate_hz)
        self.dead: set[str] = set()
        self.cut: set[str] = set()  # nodes whose link is cut: their followers hear nothing from them
        self._pending_events = list(settings.events)
        self._views_of: Truth | None = None  # the truth the leader views in `_views` are of
        self._views: dict[tuple[str, float], PointKinematics] = {}

    def apply_events(self, t: float) -> list[Event]:
        """Carry out the events due by t (kills, restarts, the environment); returns them all, for
        the caller to carry out what concerns the formation (`formation_config.live`)."""
        due = []
        while self._pending_events and self._pending_events[0].at_s <= t + 1e-9:
            event = self._pending_events.pop(0)
            if event.kill is not None:
                self.dead.add(event.kill)
            if event.restart is not None:
                self.dead.discard(event.restart)
            if event.cut is not None:
                self.cut.add(event.cut)
            if event.heal is not None:
                self.cut.discard(event.heal)
            if event.environment:
                self.env.set_spec(replace(self.env.spec, **dict(event.environment)))  # type: ignore[arg-type]
            due.append(event)
        return due

    def measure(self) -> dict[str, Measurement]:
        return {vid: b.plant.measure(b.sensor_rng, b.noise) for vid, b in self.boats.items()}

    def truth(self, virtual: dict[str, PointKinematics], refs: Mapping[str, Reference]) -> Truth:
        """Every node's true kinematics, with its reference and d: what a follower's relation sees of
        it (`vessel.model.reference.leader_view`, with the follower's own feedback) follows."""
        out: Truth = {x: (k, k, 0.0) for x, k in virtual.items()}
        for vid, b in self.boats.items():
            ref = refs.get(vid)
            out[vid] = (leader_kinematics(b.plant.state, b.plant.acceleration()),
                        None if ref is None else ref_kinematics(ref), b.vessel.settings.d_m)
        return out

    def snapshot(self, vid: str, truth: Truth) -> tuple[float, ...]:
        """The state-dependent part of a record for `vid` now: the CG state, the control point, its
        desired point and error, and the actuators. Taken before the hulls move, so that the world
        process can finish the record later, off its critical path."""
        boat, st = self.boats[vid], self.boats[vid].plant.state
        vessel, feedback = boat.vessel, boat.vessel.settings.leader_feedback
        px, py = control_point(st, vessel.settings.d_m)
        if self._views_of is not truth:  # each leader's view, once a tick for every feedback
            self._views_of, self._views = truth, {}
        views, seen = self._views, []
        for x in vessel.follow.leaders:
            if (x, feedback) not in views:
                views[x, feedback] = leader_view(*truth[x], feedback)
            seen.append(views[x, feedback])
        # l-l with no point: against where the slot would be born, as the stack steers
        pdx, pdy, err, lat = point_error(px, py, desired_or_nearest(vessel.follow_spec(), tuple(seen)))
        return (st.x, st.y, st.theta, st.u, st.v, st.r, px, py, pdx, pdy, err, lat,
                boat.plant.n_rps, boat.plant.alpha_rad)

    def record(self, vid: str, t: float, mode: Mode, n_cmd: float, alpha_cmd: float, saturated: bool,
               y: tuple[float, float], yd: tuple[float, float], s: tuple[float, float],
               k: tuple[float, float], violation: bool, det_low: bool,
               truth: Truth, snap: tuple[float, ...] | None = None,
               slots: dict[str, tuple[float, float]] | None = None) -> None:
        """Append one row for `vid` at t; `snap` is a `snapshot` taken at t (now if not given);
        `slots`, every vessel's reference control point at t (its slot in the steady formation of
        the virtual leaders), gives the shape error."""
        g = self.snapshot(vid, truth) if snap is None else snap
        slot = slots.get(vid) if slots is not None else None
        shape = math.hypot(g[6] - slot[0], g[7] - slot[1]) if slot is not None else math.nan
        values = (t, *g[:12], n_cmd, alpha_cmd, *g[12:], _MODE_NUMBERS[mode],
                  y[0], y[1], yd[0], yd[1], s[0], s[1], k[0], k[1],
                  float(saturated and mode in (Mode.FORMATION, Mode.DEGRADED)), float(violation),
                  float(det_low), shape)
        self.boats[vid].rows.append(values)

    def record_telemetry(self, vid: str, t: float, tel: TickReport, truth: Truth,
                         slots: dict[str, tuple[float, float]] | None = None) -> None:
        tr = tel.tracking
        nan2 = (math.nan, math.nan)
        y, yd, s, k = (tr.y, tr.y_d, tr.s, tr.k) if tr is not None else (nan2, nan2, nan2, nan2)
        self.record(vid, t, tel.mode, tel.command.n_rps, tel.command.alpha_rad, tel.command.saturated,
                    y, yd, s, k, tel.sliding_violation, tel.det_margin_low, truth, None, slots)

    def record_dead(self, vid: str, t: float, truth: Truth,
                    snap: tuple[float, ...] | None = None, slots: dict[str, tuple[float, float]] | None = None) -> None:
        nan2 = (math.nan, math.nan)
        self.record(vid, t, Mode.IDLE, 0.0, 0.0, False, nan2, nan2, nan2, nan2, False, False, truth, snap, slots)

    def integrate(self, commands: dict[str, ActuatorCommand]) -> None:
        """Advance every hull over one control period under `commands`, on the plant step."""
        h = self.dt / self.substeps
        forcing = []  # the environment moves on by itself: its magnitude at each step, then every hull
        for _ in range(self.substeps):
            forcing.append(self.env.magnitude_n())
            self.env.advance(h)
        for vid, boat in self.boats.items():
            boat.plant.advance(h, commands[vid], forcing, self.env.direction, self.env.current)

    def result(self) -> RunResult:
        series = {}
        for vid, b in self.boats.items():
            table = np.asarray(b.rows, dtype=float).reshape(len(b.rows), len(CHANNELS))
            series[vid] = {c: table[:, i].copy() for i, c in enumerate(CHANNELS)}
        return RunResult(self.formation, self.settings, series,
                         {vid: b.plant.params for vid, b in self.boats.items()})


def run(formation: Formation, settings: RunSettings,
        progress: Callable[[float], None] | None = None) -> RunResult:
    """Simulate `formation` for `settings.duration_s` in this process and return the time series;
    `progress` is told the simulated time after every tick."""
    world = SimWorld(formation, settings)
    ctls = controllers(formation, settings)
    dt = world.dt
    evaluated = evaluation_order(formation)
    order = [v.id for v in evaluated]
    boats = {v.id for v in formation.vessels}
    live = LiveFormation(formation, formation)
    rule, books = TrafficRule(formation), {vid: TrafficBook() for vid in ctls}  # the supervisor's traffic rule
    lost = LostHulls(formation)  # the hulls of dead vessels, which the rule keeps every boat clear of
    watch = FleetWatch(formation, settings.contacts, settings.colregs)  # other craft, and the fleet giving way
    for k in range(world.ticks + 1):
        t = k * dt
        starting = set(ctls) if k == 0 else set()
        if live_changes(world, live, ctls, world.apply_events(t), t, control_options(settings), settings.repair,
                        starting):
            formation = live.current
            evaluated = evaluation_order(formation)
            order = [v.id for v in evaluated]
            rule.set_formation(formation)
        samples = leader_samples(formation, t)
        measured = world.measure()
        refs, slots, virtual, shifted, craft = planned(watch, formation, t, samples, evaluated)
        truth = world.truth(virtual, refs)
        published = published_states(world, formation, samples, measured, refs, order, settings.references,
                                     shifted)
        commands = {}
        in_force = formation_ids(live)
        views: dict[tuple[str, float], Seen] = {}  # a leader as seen with a follower's feedback, this tick
        # Leaders before their followers, as in lockstep, where a follower takes its leader's state of
        # the tick, sent after the leader's own tick: a vessel leader in failsafe is followed by none
        # (`swarm.core.leaders.LeaderSlot`), so each follower sees its leaders' modes of this tick.
        holding: set[str] = set()
        ordered = set(order)
        for vid in [*(v for v in order if v in ctls), *(v for v in ctls if v not in ordered)]:
            ctl = ctls[vid]
            if vid in world.dead:
                commands[vid] = ActuatorCommand(0.0, 0.0)
                world.record_dead(vid, t, truth, None, slots)
                continue
            m = measured[vid]
            vessel = world.boats[vid].vessel
            heard = vid not in world.cut
            seen = [seen_leader(views, published, formation, x, vessel.settings.leader_feedback)
                    if heard and x in published and x not in world.cut and x not in holding else None
                    for x in vessel.follow.leaders]
            command = Command.START if vid in starting else None
            if command is None and vid not in in_force:
                command = Command.HOLD  # no slot in the version in force
            tel = ctl.tick(t, dt, m.state, m.accel, tuple([None if x is None else x[0] for x in seen]), command,
                           hulls=tuple([x[2] for x, leader in zip(seen, vessel.follow.leaders, strict=True)
                                        if x is not None and leader in boats]),
                           traffic=books.setdefault(vid, TrafficBook()).current(t) if not craft else (
                               *books.setdefault(vid, TrafficBook()).current(t),
                               *contact_keeps(craft, m.state, formation.checks.min_separation_m)))
            commands[vid] = tel.command
            if tel.mode is Mode.FAILSAFE:
                holding.add(vid)
            world.record_telemetry(vid, t, tel, truth, slots)
        if settings.traffic and k % formation.telemetry_every == 0 and SUPERVISOR not in world.dead:  # its sampling
            advise(rule, books, lost, world, ctls, published, t)
        if progress is not None:
            progress(t)
        if k == world.ticks:
            break
        world.integrate(commands)
    result = replace(world.result(), formation=live.current, contacts=watch.series())  # the version in force at the end
    result.log.extend(live.log)
    result.encounters.extend(watch.encounters())
    return result
