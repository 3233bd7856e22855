"""The typed process plan (`swarm.runtime.plan`): what `swarm fleet up` and a simulated run start,
each command line accepted by the program it names and carrying what was planned, and the session
options a command line carries read back as they were given."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import pytest

from sim_harness.run_plan import Launch, parse_links
from swarm.cli import build_parser
from swarm.runtime.fleet import Fleet
from swarm.runtime.session import SessionOptions, add_zenoh_arguments, options_from_args, zenoh_arguments
from tests.zenoh_helpers import ROOT

WEDGE = ROOT / "formation_config" / "examples" / "wedge-7.toml"
SWARM = [sys.executable, "-m", "swarm"]


def test_zenoh_arguments_read_back_as_the_options_they_carry():
    parser = argparse.ArgumentParser()
    add_zenoh_arguments(parser)
    for options in (SessionOptions(config_file="site/configs/F1.json5"),
                    SessionOptions(listen=("tcp/127.0.0.1:7447", "udp/127.0.0.1:7448")),
                    SessionOptions(connect=("tcp/127.0.0.1:7447",), mode="client"),
                    SessionOptions(config_file="F1.json5", connect=("tls/127.0.0.1:9000",), mode="client",
                                   multicast_scouting=True)):
        back = options_from_args(parser.parse_args(zenoh_arguments(options)))
        for f in dataclasses.fields(SessionOptions):  # what is set comes back; the rest takes defaults
            if getattr(options, f.name) not in (None, {}):
                assert getattr(back, f.name) == getattr(options, f.name), (options, f.name)
    with pytest.raises(ValueError, match="timestamps"):
        zenoh_arguments(SessionOptions(timestamps=True))  # no option carries it: refused, not dropped


def test_fleet_up_plans_the_router_supervisor_leaders_and_vessels_on_its_router():
    fleet = Fleet(str(WEDGE), 7500, 2.5)
    planned_after = time.time()
    fleet.plan()
    vessels = [f"F{k}" for k in range(1, 8)]
    assert [(s.role, s.name) for s in fleet.specs] == [("router", "router"), ("supervisor", "supervisor"),
                                                       ("leader", "L1"), ("leader", "L2"),
                                                       *(("vessel", v) for v in vessels)]
    assert [c.name for c in fleet.children] == [s.name for s in fleet.specs]
    argv = {c.name: c.argv for c in fleet.children}
    assert argv["router"] == [*SWARM, "router", "--listen", "tcp/127.0.0.1:7500"]
    assert argv["F3"] == [*SWARM, "vessel", "run", "--formation", str(WEDGE), "--id", "F3", "--auto-start",
                          "--side-force-n", "2.5", "--connect", "tcp/127.0.0.1:7500"]
    parser = build_parser()
    leader = parser.parse_args(argv["L1"][3:])
    assert leader.clock == "realtime"
    assert planned_after + 3.0 <= leader.epoch <= time.time() + 3.0  # t = 0 three seconds on: the vessels are up
    for vessel in vessels:
        args = parser.parse_args(argv[vessel][3:])
        assert (args.id, args.side_force_n, args.io, args.connect) == (vessel, 2.5, None, ["tcp/127.0.0.1:7500"])
    assert fleet.watcher() == SessionOptions(connect=("tcp/127.0.0.1:7500",))


def test_a_simulated_run_is_the_fleets_plan_with_its_own_processes_around_it(tmp_path):
    """Links on the leaders (UDP) and on F2 (TCP), F3 in the loop: the emulators come right after the
    router (the last planned first), the recorder before the supervisor, F3's card bridge before F3,
    the world last; each command line is one its program takes, saying what was planned."""
    vessels = [f"F{k}" for k in range(1, 8)]
    links = parse_links(["delay=30ms,loss=3%", "F2:delay=20ms,over=tcp"], vessels, ["L1", "L2"])
    launch = Launch(str(WEDGE), tmp_path, "realtime", ["--seed", "4"], hil=("F3",), links=links)
    launch.plan(WEDGE, 7000)
    names = [s.name for s in launch.specs]
    assert names[:6] == ["router", "F2-link", "L2-link", "L1-link", "recorder", "supervisor"]
    assert names[-1] == "world" and names.index("F3-card") + 1 == names.index("F3")
    assert {s.role for s in launch.specs} == {"router", "link", "recorder", "supervisor", "leader", "vessel", "card",
                                              "world"}
    parser = build_parser()
    f2 = parser.parse_args(launch.specs[names.index("F2")].argv()[3:])
    assert (f2.io, f2.clock, f2.zenoh_mode) == ("world", "realtime", "client")
    assert f2.connect[0].startswith("tcp/127.0.0.1:") and f2.connect[0] != "tcp/127.0.0.1:7000"  # its emulator
    assert f2.link_latency == pytest.approx(0.03 + 0.02)  # L1's link, then its own
    f3 = parser.parse_args(launch.specs[names.index("F3")].argv()[3:])
    assert (f3.io, f3.clock, f3.connect) == ("field", "realtime", ["tcp/127.0.0.1:7000"])  # a boat keeps wall time
    world = parser.parse_args(launch.specs[-1].argv()[3:])
    assert (world.seed, world.wait_for, world.clock) == (4, "recorder,supervisor,F3-card", "realtime")
    for spec in launch.specs:
        if spec.role != "link":
            assert parser.parse_args(spec.argv()[3:]).handler is not None, spec.name
