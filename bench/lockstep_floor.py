"""The floor under a lockstep run: the same processes, keys, waits and payload sizes as a lockstep
run of a formation, on bare zenoh-python, with callbacks that only read a tick number.

Every process of `swarm sim --clock lockstep` is here, opened with the project's session settings
(peer, one-thread runtime, the router as hub, the supervisor's downsampling), and does what its
counterpart does on the wire and nothing else:
- the world puts each vessel's navigation, the clock every 10th tick and the truth of the tick
  before, waits for every act of the tick, and at each telemetry tick puts the traffic advisories;
- a vessel waits for its navigation and each leader's state of the tick, then puts its state and
  its act (the act carries the state, as in lockstep), and its telemetry at the telemetry ticks;
- a virtual leader puts its states 20 ticks ahead of the world's clock;
- the recorder and the supervisor take what they subscribe to in lockstep.
Payloads are the sizes of the project's encoded messages for the formation, with the tick number
in their first 4 bytes. No message is decoded, no control law runs, nothing is written: the gap
between this and the real run is what the project's own work costs a tick, and this run's rate is
the most any implementation of this process layout could reach on the machine at that moment.
Run on its own: python bench/lockstep_floor.py SCENARIO [--duration S]; bench_processes.py runs it
beside each of its lockstep runs, as the baseline of the same run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from fleet_cpu import CpuSampler, swarm_role  # noqa: E402

from sim_harness.scenarios import load_scenario  # noqa: E402
from swarm.core.bus import Wake  # noqa: E402
from swarm.roles.leader import CLOCK_EVERY_TICKS, LOCKSTEP_LEAD_TICKS  # noqa: E402
from swarm.roles.supervisor import sampling  # noqa: E402
from swarm.runtime.processes import free_port  # noqa: E402
from swarm.runtime.session import SessionOptions, direct, state_publisher, wait_for_tokens  # noqa: E402
from swarm.wire import codec, keys  # noqa: E402
from vessel.errors import SwarmError  # noqa: E402
from vessel.model.dynamics import BodyAcceleration, HullState  # noqa: E402

WAIT_S = 30.0  # the longest any process waits for anything before it gives up
HERE = Path(__file__).resolve()


def payload_sizes(vessels: int, leaders: int) -> dict[str, int]:
    """Bytes of each message as the project encodes it (typical numbers; msgpack floats are 9 bytes
    whatever their value)."""
    hull = HullState(12.3456789, -3.4567891, 0.7853981, 0.5012345, 0.0123456, 0.0012345)
    accel = BodyAcceleration(0.0123456, 0.0012345, 0.0001234)
    ref = tuple(0.123456789 + i for i in range(codec.REF_NUMBERS))
    state = codec.encode(codec.VesselState("F1", 1234, 1.77e9, hull, accel, "formation", 0, ref, 3))
    act = codec.Act("F1", 1234, 14.2, 0.123, "formation", 1, (0.1, 0.2), (0.3, 0.4), (0.01, 0.02), (1.1, 1.2),
                    0.05, ref, state)
    nav = codec.Nav("F1", 1234, 61.7, hull, accel)
    ages = {f"L{i + 1}": 0.05 for i in range(min(2, leaders))}
    telemetry = codec.Telemetry("F1", 1234, 61.7, "formation", "tracking", 14.2, 0.123, (0.1, 0.2), (0.3, 0.4),
                                (0.01, 0.02), (1.1, 1.2), 0.05, 0, 0, ages, (0.01, 0.02, 0.03), 0.04)
    truth = codec.WorldTruth(1234, 61.7, (nav,) * vessels, (codec.Act("F1", 1234, 14.2, 0.123),) * vessels,
                             (act,) * vessels)
    return {"state": len(state), "act": len(codec.encode(act)), "nav": len(codec.encode(nav)),
            "leader_state": len(codec.encode(codec.VesselState("L1", 1234, 61.7, hull, accel, "formation"))),
            "telemetry": len(codec.encode(telemetry)), "truth": len(codec.encode(truth)),
            "clock": len(codec.encode(codec.Clock(1234, 61.7))),
            "traffic": len(codec.encode(codec.Traffic(1234, 61.7, ())))}


class Payloads:
    """A message of each kind for a tick: the tick in 4 bytes, then padding to the kind's size."""

    def __init__(self, sizes: dict[str, int]) -> None:
        self.pad = {kind: bytes(max(0, n - 4)) for kind, n in sizes.items()}

    def __call__(self, kind: str, tick: int) -> bytes:
        return tick.to_bytes(4, "little") + self.pad[kind]


def tick_of(sample: Any) -> int:
    return int.from_bytes(sample.payload.to_bytes()[:4], "little")


class Waiter:
    """The node's wake-up (`swarm.core.bus.Wake`): every arrival pokes it, and the waiting thread
    wakes only once `ready()` holds; a wait is bounded by WAIT_S and by `stop`."""

    def __init__(self) -> None:
        self.wake = Wake()
        self.poke = self.wake.set

    def wait(self, ready: Any, stop: threading.Event, what: str) -> None:
        self.wake.awaiting = ready
        deadline = time.monotonic() + WAIT_S
        while not ready():
            if stop.is_set():
                raise SystemExit(0)
            if time.monotonic() > deadline:
                raise SystemExit(f"lockstep floor: {what} did not come within {WAIT_S:g} s")
            self.wake.wait(0.05)


def role_main(args: argparse.Namespace) -> None:
    f = load_scenario(args.scenario).formation
    fleet, me, every = f.fleet, args.id, f.telemetry_every
    payload = Payloads(json.loads(args.sizes))
    extra = sampling(f, lockstep=True) if args.role == "supervisor" else {}
    options = SessionOptions(connect=(f"tcp/127.0.0.1:{args.port}",), extra=extra)
    stop, waiter = threading.Event(), Waiter()
    with options.open() as s:
        held = [s.declare_subscriber(f"floor/{fleet}/done", direct(lambda _: stop.set()))]  # waits see it in 50 ms
        if args.role == "sim":
            world(s, f, args.ticks, payload, stop, waiter, held)
        elif args.role == "vessel":
            vessel(s, f, me, args.ticks, every, payload, stop, waiter, held)
        elif args.role == "leader":
            leader(s, f, me, args.ticks, payload, stop, waiter, held)
        else:  # an observer: the recorder or the supervisor takes its samples and does nothing more
            count = [0]

            def take(sample: Any) -> None:
                count[0] += 1

            subscribed = [keys.world_truth(fleet), keys.all_telemetry(fleet)]
            if args.role == "record":
                subscribed += [keys.sim_clock(fleet), keys.formation(fleet), keys.all_alerts(fleet),
                               *(keys.state(fleet, x.id) for x in f.leaders)]
            held += [s.declare_subscriber(k, direct(take)) for k in subscribed]
            held.append(s.liveliness().declare_token(keys.alive(fleet, me)))
            stop.wait(args.ticks + WAIT_S)  # the world says when it is done
        for item in reversed(held):
            item.undeclare()


def world(s: Any, f: Any, ticks: int, payload: Payloads, stop: threading.Event, waiter: Waiter,
          held: list[Any]) -> None:
    fleet, vessels = f.fleet, [v.id for v in f.vessels]
    block = {"congestion_control": zenoh.CongestionControl.BLOCK}
    nav = {v: s.declare_publisher(keys.sim_nav(fleet, v), **block) for v in vessels}
    clock = s.declare_publisher(keys.sim_clock(fleet), **block)
    truth = s.declare_publisher(keys.world_truth(fleet), **block)
    traffic = s.declare_publisher(keys.traffic(fleet), **block)
    acts: dict[int, int] = {}
    need = [-1]

    def on_act(sample: Any) -> None:
        k = tick_of(sample)
        acts[k] = acts.get(k, 0) + 1
        if k == need[0]:
            waiter.poke()

    held.append(s.declare_subscriber(keys.all_sim_act(fleet), direct(on_act)))
    others = [*f.node_ids(), "record", "supervisor"]
    if not wait_for_tokens(s, [keys.alive(fleet, x) for x in others], stop, WAIT_S):
        raise SystemExit("lockstep floor: not every process came up")
    began = time.monotonic()
    for k in range(ticks + 1):
        for v in vessels:
            nav[v].put(payload("nav", k))
        if k % CLOCK_EVERY_TICKS == 0:
            clock.put(payload("clock", k))
        if k > 0:
            truth.put(payload("truth", k - 1))
        need[0] = k
        waiter.wait(lambda k=k: acts.get(k, 0) >= len(vessels), stop, f"every act of tick {k}")
        del acts[k]
        if k % f.telemetry_every == 0:
            traffic.put(payload("traffic", k))
    loop_wall_s = time.monotonic() - began
    truth.put(payload("truth", ticks))
    s.put(f"floor/{fleet}/done", b"")
    print(json.dumps({"ticks": ticks + 1, "loop_wall_s": loop_wall_s}), flush=True)


def vessel(s: Any, f: Any, me: str, ticks: int, every: int, payload: Payloads, stop: threading.Event,
           waiter: Waiter, held: list[Any]) -> None:
    fleet, leaders = f.fleet, f.vessel(me).follow.leaders
    followers = f.followers_of(me)
    latest = {x: -1 for x in leaders}
    nav = [-1]

    def on_nav(sample: Any) -> None:
        nav[0] = tick_of(sample)
        waiter.poke()

    def on_state_of(leader: str) -> Any:
        def on_state(sample: Any) -> None:
            latest[leader] = tick_of(sample)
            waiter.poke()
        return on_state

    held.append(s.declare_subscriber(keys.sim_nav(fleet, me), direct(on_nav)))
    held += [s.declare_subscriber(keys.state(fleet, x), direct(on_state_of(x))) for x in leaders]
    held.append(s.declare_subscriber(keys.traffic(fleet), direct(lambda _: None)))
    act = s.declare_publisher(keys.sim_act(fleet, me), congestion_control=zenoh.CongestionControl.BLOCK)
    state = state_publisher(s, keys.state(fleet, me), lockstep=True)
    telemetry = s.declare_publisher(keys.telemetry(fleet, me))
    held.append(s.liveliness().declare_token(keys.alive(fleet, me)))
    wait_for_tokens(s, [keys.alive(fleet, x) for x in followers], stop, WAIT_S)
    for k in range(ticks + 1):
        waiter.wait(lambda k=k: nav[0] >= k and all(t >= k for t in latest.values()), stop,
                    f"{me}'s navigation and leaders' states of tick {k}")
        if followers:  # as a node does: followers first, as they wait for it
            state.put(payload("state", k))
            act.put(payload("act", k))
        else:
            act.put(payload("act", k))
            state.put(payload("state", k))
        if k % every == 0:
            telemetry.put(payload("telemetry", k))
    stop.wait(WAIT_S)


def leader(s: Any, f: Any, me: str, ticks: int, payload: Payloads, stop: threading.Event, waiter: Waiter,
           held: list[Any]) -> None:
    fleet = f.fleet
    clock = [-1]

    def on_clock(sample: Any) -> None:
        clock[0] = tick_of(sample)
        waiter.poke()

    held.append(s.declare_subscriber(keys.sim_clock(fleet), direct(on_clock)))
    pub = state_publisher(s, keys.state(fleet, me), lockstep=True)
    held.append(s.liveliness().declare_token(keys.alive(fleet, me)))
    wait_for_tokens(s, [keys.alive(fleet, x) for x in [*f.followers_of(me), "record"]], stop, WAIT_S)
    done = -1
    while done < ticks and not stop.is_set():
        waiter.wait(lambda done=done: clock[0] + LOCKSTEP_LEAD_TICKS > done, stop, f"{me}'s clock")
        while done < min(ticks, clock[0] + LOCKSTEP_LEAD_TICKS):
            done += 1
            pub.put(payload("leader_state", done))
    stop.wait(WAIT_S)


def floor_role(args: str) -> str | None:
    """The role of a child of this bench, named as the real run's are ("sim", "vessel:F1", ...)."""
    words = args.split()
    if HERE.name in args and "--role" in words:
        role = words[words.index("--role") + 1]
        return role + (f":{words[words.index('--id') + 1]}" if role in ("vessel", "leader") else "")
    return swarm_role(args)


def floor(scenario: str, duration_s: float) -> dict[str, Any]:
    """Run the floor of `scenario` for `duration_s` of simulated time: its real-time factor over the
    world's loop, the CPU a tick of each process, and the most cores the run used at once."""
    f = load_scenario(scenario).formation
    ticks = round(duration_s * f.rate_hz)
    port = free_port()
    sizes = json.dumps(payload_sizes(len(f.vessels), len(f.leaders)))
    common = ["--port", str(port), "--ticks", str(ticks), "--sizes", sizes, scenario]
    roles = [("record", "record"), ("supervisor", "supervisor"), *(("leader", x.id) for x in f.leaders),
             *(("vessel", v.id) for v in f.vessels)]
    procs: list[subprocess.Popen[str]] = []
    with CpuSampler(role=floor_role) as cpu:
        try:
            procs.append(subprocess.Popen([sys.executable, "-m", "swarm", "router", "--listen",
                                           f"tcp/127.0.0.1:{port}"], cwd=ROOT, stdout=subprocess.DEVNULL))
            procs += [subprocess.Popen([sys.executable, str(HERE), "--role", role, "--id", node, *common],
                                       cwd=ROOT, stdout=subprocess.DEVNULL) for role, node in roles]
            main = subprocess.Popen([sys.executable, str(HERE), "--role", "sim", "--id", "world", *common],
                                    cwd=ROOT, stdout=subprocess.PIPE, text=True)
            procs.append(main)
            out, _ = main.communicate(timeout=ticks + 3 * WAIT_S)
            if main.returncode != 0:
                raise RuntimeError(f"the lockstep floor's world exited with code {main.returncode}")
            for p in procs[1:]:
                p.wait(timeout=WAIT_S)
            failed = [name for (_, name), p in zip(roles, procs[1:], strict=False) if p.returncode != 0]
            if failed:
                raise RuntimeError(f"the lockstep floor's {', '.join(failed)} exited with an error")
        finally:
            for p in reversed(procs):
                if p.poll() is None:
                    p.terminate()
                    try:
                        p.wait(timeout=10)
                    except subprocess.TimeoutExpired:
                        p.kill()
                        p.wait()
    world = json.loads(out)
    return {"duration_s": duration_s, "loop_wall_s": world["loop_wall_s"],
            "ticks": world["ticks"], "processes": sorted(cpu.names.values()),
            "rtf_loop": duration_s / world["loop_wall_s"], "fleet_cpu_cores_busiest": cpu.busiest_cores(),
            "cpu_ms_per_tick": cpu.per_tick_ms(int(world["ticks"]), float(world["loop_wall_s"]))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="a built-in scenario, a scenario file or a formation file")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds (default 60)")
    parser.add_argument("--role", help=argparse.SUPPRESS)
    parser.add_argument("--id", help=argparse.SUPPRESS)
    parser.add_argument("--port", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--ticks", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--sizes", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role:
        role_main(args)
        return
    try:
        f = load_scenario(args.scenario).formation
    except SwarmError as exc:
        parser.exit(2, f"lockstep_floor.py: {exc}\n")
    print(json.dumps({"benchmark": "lockstep-floor", "scenario": args.scenario,
                      "sizes": payload_sizes(len(f.vessels), len(f.leaders)),
                      **floor(args.scenario, args.duration)}, indent=2))


if __name__ == "__main__":
    main()
