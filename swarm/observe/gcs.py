"""`swarm gcs`: the fleet on a ground station (QGroundControl, Mission Planner) over MAVLink.

The bridge subscribes to the fleet's vessel states and alerts over Zenoh, as `swarm status --watch`
does, and hands them to a `GroundLink` (`swarm.observe.gcs_link`): one MAVLink system per boat,
HEARTBEAT once a second, GLOBAL_POSITION_INT, STATUSTEXT. A ground station's hold, start or stop
(a mode change) for a boat is forwarded as the operator's command to that boat's command key, as
`swarm cmd --id` sends it; under a site the bridge runs with the operator's identity, and the
site's access rules (`swarm.site.rules`) let the command through only for that identity, so a
bridge started with any other identity's config shows the fleet and commands nothing.
"""

from __future__ import annotations

import threading
import time

import zenoh

from formation_config.model import Formation
from swarm.core.commands import OPERATOR
from swarm.observe.gcs_link import GroundLink
from swarm.runtime.reach import gather_acks
from swarm.runtime.session import Declared, direct
from swarm.wire import codec, keys

FLEET_COMMANDS = ("start", "hold", "stop", "abort", "return")


class GcsBridge:
    def __init__(self, session: zenoh.Session, formation: Formation, to: tuple[str, int],
                 first_system_id: int = 1, timeout_s: float = 2.0) -> None:
        self.session, self.fleet = session, formation.fleet
        self.timeout_s = timeout_s
        boats = [v.id for v in formation.vessels]
        failsafe = {v.id: v.settings.failsafe for v in formation.vessels}
        self.link = GroundLink(boats, to, formation.origin or (0.0, 0.0), failsafe, self.forward, first_system_id)
        self._declared = Declared()

    def start(self) -> None:
        s, f = self.session, self.fleet
        self._declared.add(s.declare_subscriber(keys.all_states(f), direct(self._on_state)))
        self._declared.add(s.declare_subscriber(keys.all_alerts(f), direct(self._on_alert)))

    def _on_state(self, sample: zenoh.Sample) -> None:
        node = keys.id_from_key(str(sample.key_expr))
        try:
            msg = codec.decode(sample.payload.to_bytes(), "S", node)
        except codec.WireError:
            return
        if isinstance(msg, codec.VesselState):
            st = msg.state
            self.link.state(msg.id, msg.t, msg.mode, st.x, st.y, st.theta, st.u, st.v)

    def _on_alert(self, sample: zenoh.Sample) -> None:
        try:
            msg = codec.decode(sample.payload.to_bytes(), "A")
        except codec.WireError:
            return
        if isinstance(msg, codec.Alert):
            self.link.alert(msg.id, msg.level, f"{msg.code}: {msg.text}")

    def forward(self, boat: str, command: str) -> tuple[bool, str]:
        """The ground station's command to `boat`, as the operator's; (taken, why)."""
        if command not in FLEET_COMMANDS:
            return False, f"the fleet has no '{command}' command"
        payload = codec.encode(codec.CommandMessage(command, boat, time.time(), OPERATOR))
        acks = gather_acks(self.session, self.fleet, boat, payload, [boat], self.timeout_s)
        ack = acks.get(boat)
        if ack is None:
            return False, f"{boat} did not answer (not running, or the site does not allow this bridge)"
        return ack.accepted, ack.text

    def run(self, stop: threading.Event) -> None:
        try:
            while not stop.is_set():
                self.link.poll(0.1)
        finally:
            self._declared.close()
            self.link.close()
