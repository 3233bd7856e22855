"""The ground-station link: a pymavlink ground station on loopback UDP sees each boat as a MAVLink
system with its mode, and its mode changes come back as the operator's commands."""

from __future__ import annotations

import select
import socket
import time

from pymavlink.dialects.v20 import ardupilotmega as m

from swarm.observe.gcs_link import GroundLink, boat_mode


class GroundStation:
    """A ground station listening on a loopback port of its own; every wait bounded."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.mav = m.MAVLink(None, srcSystem=255, srcComponent=190)
        self.parser = m.MAVLink(None)
        self.peer: tuple[str, int] | None = None
        self.seen: list[object] = []

    def read_until(self, done, timeout_s: float = 5.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while not done() and time.monotonic() < deadline:
            ready, _, _ = select.select([self.sock], [], [], 0.1)
            if ready:
                data, self.peer = self.sock.recvfrom(65535)
                self.seen += self.parser.parse_buffer(data) or []
        return done()

    def of(self, kind: str, system: int | None = None) -> list[object]:
        return [x for x in self.seen if x.get_type() == kind and (system is None or x.get_srcSystem() == system)]

    def send(self, msg: object) -> None:
        assert self.peer is not None
        self.sock.sendto(msg.pack(self.mav), self.peer)  # type: ignore[attr-defined]


def test_a_ground_station_sees_one_heartbeat_per_boat_per_second_with_its_mode():
    gcs = GroundStation()
    clock = [0.0]
    asked: list[tuple[str, str]] = []

    def forward(boat: str, command: str) -> tuple[bool, str]:
        asked.append((boat, command))
        return command == "hold", "" if command == "hold" else "F3 refuses 'return': it is not running"

    link = GroundLink(["F1", "F2", "F3"], gcs.sock.getsockname(), (47.2853, 8.5652), {"F2": "return"}, forward,
                      clock=lambda: clock[0])
    try:
        link.state("F1", 1.0, "formation", 10.0, 5.0, 0.3, 0.5, 0.0)
        link.state("F2", 1.0, "failsafe", -3.0, 2.0, 0.0, 0.0, 0.0)
        link.state("F3", 1.0, "manual", 0.0, 0.0, 0.0, 0.0, 0.0)
        for k in range(16):  # 4 s of the bridge's clock, polled every 0.25 s
            clock[0] = 0.25 * k
            link.poll(0.0)
        assert gcs.read_until(lambda: len(gcs.of("HEARTBEAT")) >= 12)
        for system, custom in ((1, 6), (2, 11), (3, 0)):  # FOLLOW, RTL (F2's action is return), MANUAL
            beats = gcs.of("HEARTBEAT", system)
            assert len(beats) == 4  # one a second
            assert {(b.type, b.autopilot, b.custom_mode) for b in beats} == {(11, 3, custom)}
        assert gcs.of("HEARTBEAT", 2)[0].system_status == m.MAV_STATE_CRITICAL
        assert gcs.of("HEARTBEAT", 3)[0].base_mode & m.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        position = gcs.of("GLOBAL_POSITION_INT", 1)[0]
        assert abs(position.lat - 472853899) <= 1 and position.vx == 48  # 10 m North; 0.5 m/s at 0.3 rad
        # The ground station sets F2 to LOITER (hold) and asks F3 to return: both go to the boats as
        # the operator's commands; F3 refuses, which comes back as a COMMAND_ACK and a STATUSTEXT saying why.
        gcs.send(m.MAVLink_command_long_message(2, 1, m.MAV_CMD_DO_SET_MODE, 0, 1, 5, 0, 0, 0, 0, 0))
        gcs.send(m.MAVLink_command_long_message(3, 1, m.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0))
        for _ in range(20):
            link.poll(0.05)
            if len(asked) == 2:
                break
        assert gcs.read_until(lambda: len(gcs.of("COMMAND_ACK")) >= 2 and gcs.of("STATUSTEXT", 3))
        assert sorted(asked) == [("F2", "hold"), ("F3", "return")]
        results = {a.get_srcSystem(): a.result for a in gcs.of("COMMAND_ACK")}
        assert results == {2: m.MAV_RESULT_ACCEPTED, 3: m.MAV_RESULT_DENIED}
        assert "return" in gcs.of("STATUSTEXT", 3)[0].text
    finally:
        link.close()
        gcs.sock.close()


def test_the_mode_table():
    assert boat_mode("idle").custom_mode == 4 and not boat_mode("idle").base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED
    assert boat_mode("failsafe", "hold").custom_mode == 5 and boat_mode("failsafe", "drift").custom_mode == 4
    assert boat_mode("init").custom_mode == 3 and boat_mode("rejoin").custom_mode == 15
