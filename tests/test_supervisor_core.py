"""The supervisor core without a transport: driven through its loopback bus, zenoh never imported.

The walk: a chain L1 -> F1 -> F2 whose two vessels come 1 m apart, closing; the states and
telemetry in give the separation, flag and traffic alerts and an advisory out; F1's presence goes,
and after the file's repair delay the repaired version is announced; the status, a `clear` and an
apply request are answered. The clocks are the test's own, so the walk is exact.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHAIN = {
    "fleet": "chain", "rate_hz": 20.0,
    "leaders": [{"id": "L1", "trajectory": "line", "speed_mps": 0.5, "start": {"x_m": 0.0, "y_m": 0.0}}],
    "vessels": [{"id": "F1", "follow": {"scheme": "l-psi", "leader": "L1", "l_m": 3.0, "psi_deg": 180.0}},
                {"id": "F2", "follow": {"scheme": "l-psi", "leader": "F1", "l_m": 3.0, "psi_deg": 180.0}}]}


def walk() -> dict[str, object]:
    """Run the walk; return what the test checks (alerts, advisories, versions, answers, modules)."""
    sys.path.insert(0, str(ROOT))
    from formation_config.fileformat import formation_from_mapping
    from swarm.core.supervision import SupervisorCore
    from swarm.core.supervisor_bus import LoopbackSupervisorBus
    from swarm.core.versions import apply_request
    from swarm.wire import codec
    from vessel.model.dynamics import BodyAcceleration, HullState

    f = formation_from_mapping(CHAIN, "chain.toml")
    now = [1000.0]
    bus = LoopbackSupervisorBus(f.fleet)
    sup = SupervisorCore(f, "", bus, clock=lambda: now[0], wall_clock=lambda: now[0])
    sup.start()
    for node in ("L1", "F1", "F2"):
        bus.set_alive(node, True)

    def states(seq: int) -> None:
        """F1 heading North, F2 1 m to its East heading North-West: closing."""
        for vid, hull in (("F1", HullState(0.0, 0.0, 0.0, 0.5, 0.0, 0.0)),
                          ("F2", HullState(0.0, 1.0, -math.pi / 4, 0.5, 0.0, 0.0))):
            bus.deliver_state(vid, codec.encode(codec.VesselState(vid, seq, now[0], hull,
                                                                  BodyAcceleration(0.0, 0.0, 0.0), "formation")))

    nan2 = (math.nan, math.nan)
    for k in range(1, 5):
        now[0] += 0.05
        states(k)
        bus.deliver_telemetry("F1", codec.encode(codec.Telemetry(
            "F1", k, now[0], "formation", "", 90.0, 0.0, nan2, nan2, nan2, nan2, 0.05, codec.FLAG_SATURATED, 0, {},
            (0.0, 0.0, 0.0))))
        sup.tick()
    bus.set_alive("F1", False)  # F1's computer is gone: F2 follows L1 once the repair is due
    for _ in range(round(f.repair_delay_s / sup.period) + 2):
        now[0] += 0.05
        sup.tick()
    clear = bus.command(codec.encode(codec.CommandMessage("clear", "*", now[0], "operator", "F1")))
    hold = bus.command(codec.encode(codec.CommandMessage("hold", "*", now[0], "operator")))
    refused = json.loads(bus.apply(apply_request('fleet = "chain"\n')))
    sup.close()
    alerts = [a for a in (codec.decode(p, "A") for p in bus.alerts) if isinstance(a, codec.Alert)]
    traffic = [t for t in (codec.decode(p) for p in bus.traffic) if isinstance(t, codec.Traffic)]
    versions = [m for m in (codec.decode(p, "F") for p in bus.formations) if isinstance(m, codec.FormationMessage)]
    ack = codec.decode(clear, "K") if clear is not None else None
    status = json.loads(bus.query_status())
    return {
        "alerts": [(a.code, a.text) for a in alerts], "kept": len(sup.published_alerts),
        "advisories": [(a.give_way, a.stand_on) for t in traffic for a in t.advisories],
        "versions": [m.version for m in versions], "served": codec.decode(bus.query_formation(), "F").version,
        "status_version": status["version"],
        "f2_leaders": next(n["leaders"] for n in status["nodes"] if n["id"] == "F2"),
        "clear": ack.text if isinstance(ack, codec.Ack) else None, "hold": hold,
        "refused": refused, "closed": bus.closed, "zenoh_loaded": "zenoh" in sys.modules,
    }


def test_the_supervisor_core_turns_states_and_telemetry_into_alerts_advisories_and_versions_without_zenoh():
    code = f"import json, sys; sys.path.insert(0, {str(ROOT)!r}); from tests.test_supervisor_core import walk; " \
           "print(json.dumps(walk()))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True,
                         cwd=ROOT).stdout
    r = json.loads(out.strip().splitlines()[-1])
    assert r["zenoh_loaded"] is False and r["closed"] is True
    codes = [code for code, _ in r["alerts"]]
    assert codes[:3] == ["saturation", "separation", "traffic"]  # each once, on its rising edge
    assert codes.count("saturation") == 1 and codes.count("separation") == 1
    assert r["alerts"][1][1] == "F1 and F2 are 1.00 m apart (minimum 1.6 m)"
    assert r["alerts"][2][1].startswith("F2 gives way to F1: closest approach")
    assert r["advisories"] and set(map(tuple, r["advisories"])) == {("F2", "F1")}  # the deeper one gives way
    assert "liveliness.lost" in codes and codes.index("liveliness.lost") < codes.index("formation.version")
    repaired = next(text for code, text in r["alerts"] if code == "formation.version")
    assert repaired.startswith("version 1 in force") and "F2: now l-psi on L1" in repaired
    assert r["versions"] == [0, 1] and r["served"] == 1  # put at the start, then the repair; served to a late joiner
    assert r["status_version"] == 1 and r["f2_leaders"] == ["L1"]
    assert r["clear"] == "F1's hull cleared: no obstacle until it is heard again"
    assert r["hold"] is None  # a mode's command is the nodes': the supervisor gives no answer
    assert r["refused"]["accepted"] is False and codes[-1] == "formation.refused"
    assert r["kept"] == len(r["alerts"])  # every alert kept was put on the bus
