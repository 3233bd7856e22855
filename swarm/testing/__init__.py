"""A test kit for a user's own formations and code, and a pytest plugin that serves it as fixtures.

- `ZenohHub`: in-process Zenoh sessions on a private loopback endpoint (a free port, multicast
  scouting off): one listens, every other connects to it.
- `CoreHarness`: one vessel's node core on the loopback bus, with no Zenoh at all: the test owns
  the clock, delivers the leaders' states (from the plan, or its own), ticks, and reads what the
  node published (states, telemetry, alerts).
- `lockstep_fleet`: a formation or scenario file flown as the real processes in lockstep (`swarm sim
  run ... --engine processes --clock lockstep`), its truth and metrics read back (`FleetRun`).
- Assertions on what came out: `assert_formation_held`, `assert_separation`, `assert_no_alert`.

With the project installed, pytest finds the plugin by itself (entry point `pytest11`,
`swarm.testing.plugin`): the fixtures `zenoh_hub`, `core_harness` and `lockstep_fleet`.
"""

from swarm.testing.checks import assert_formation_held, assert_no_alert, assert_separation
from swarm.testing.kit import CoreHarness, FleetRun, ZenohHub, lockstep_fleet, wait_until

__all__ = ["CoreHarness", "FleetRun", "ZenohHub", "assert_formation_held", "assert_no_alert", "assert_separation",
           "lockstep_fleet", "wait_until"]
