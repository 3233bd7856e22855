"""The `[mavlink]` table of the hardware file: where the autopilot is and which RC channels it steers by.

A boat with an ArduPilot autopilot runs `swarm vessel run --io mavlink --hw boat.toml`. The pulse maps
are the servo card's (`[card.motor]`, `[card.rudder]`: eq 1-2 and the pulse limits), sent as RC
override of the throttle and steering channels; `[nav]` keeps its origin, age limit and filter.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from vessel.userfile import NO_TABLE, TomlReader

UDP_PREFIXES = ("udpin:", "udpout:")
MAVLINK_KEYS = ("endpoint", "baud", "system_id", "component_id", "own_system_id", "own_component_id",
                "throttle_channel", "steering_channel", "heartbeat_timeout_s", "override_hz", "command_timeout_s")


@dataclass(frozen=True, slots=True)
class MavlinkConfig:
    """`endpoint`: `udpin:HOST:PORT` (listen; answer whoever sends), `udpout:HOST:PORT` (send there) or
    a serial device at `baud`. `system_id`, `component_id`: the autopilot's. `own_system_id`: ours, the
    one the autopilot takes RC override from (ArduPilot's SYSID_MYGCS, 255 by default). Channels
    count from 1 as RC_CHANNELS_OVERRIDE's chan1_raw..chan18_raw do."""

    endpoint: str = "udpin:0.0.0.0:14551"
    baud: int = 57600
    system_id: int = 1
    component_id: int = 1
    own_system_id: int = 255
    own_component_id: int = 191  # MAV_COMP_ID_ONBOARD_COMPUTER: a companion computer
    throttle_channel: int = 3
    steering_channel: int = 1
    heartbeat_timeout_s: float = 1.0
    override_hz: float = 20.0
    command_timeout_s: float = 0.5


MAVLINK = MavlinkConfig()


def parse_udp_endpoint(endpoint: str) -> tuple[str, str, int] | None:
    """(`udpin` or `udpout`, host, port) of a UDP endpoint; None for a serial device."""
    for prefix in UDP_PREFIXES:
        if endpoint.startswith(prefix):
            host, sep, port = endpoint[len(prefix):].rpartition(":")
            if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
                raise ValueError(f"is '{endpoint}' but must be {prefix}HOST:PORT (for example {prefix}0.0.0.0:14551)")
            return prefix[:-1], host.strip("[]"), int(port)
    if ":" in endpoint and "://" not in endpoint:  # a scheme of its own (udp:, tcp:) that is not ours
        raise ValueError(f"is '{endpoint}' but must be udpin:HOST:PORT, udpout:HOST:PORT or a serial device")
    return None


def mavlink_of(r: TomlReader, data: Mapping[str, Any]) -> MavlinkConfig:
    """The `[mavlink]` table; every key optional, each checked on its own, then the channels together."""
    g = r.gathered
    m = g(lambda: r.table(data, "mavlink", "", MAVLINK_KEYS), NO_TABLE)
    ids = {"at_least": 1, "at_most": 255}
    channel = {"at_least": 1, "at_most": 18}
    config = MavlinkConfig(
        endpoint=g(lambda: r.string(m, "endpoint", "mavlink.", MAVLINK.endpoint, empty=False), MAVLINK.endpoint),
        baud=g(lambda: r.integer(m, "baud", "mavlink.", MAVLINK.baud, at_least=300, at_most=4_000_000), MAVLINK.baud),
        system_id=g(lambda: r.integer(m, "system_id", "mavlink.", MAVLINK.system_id, **ids), MAVLINK.system_id),
        component_id=g(lambda: r.integer(m, "component_id", "mavlink.", MAVLINK.component_id, **ids),
                       MAVLINK.component_id),
        own_system_id=g(lambda: r.integer(m, "own_system_id", "mavlink.", MAVLINK.own_system_id, **ids),
                        MAVLINK.own_system_id),
        own_component_id=g(lambda: r.integer(m, "own_component_id", "mavlink.", MAVLINK.own_component_id, **ids),
                           MAVLINK.own_component_id),
        throttle_channel=g(lambda: r.integer(m, "throttle_channel", "mavlink.", MAVLINK.throttle_channel, **channel),
                           MAVLINK.throttle_channel),
        steering_channel=g(lambda: r.integer(m, "steering_channel", "mavlink.", MAVLINK.steering_channel, **channel),
                           MAVLINK.steering_channel),
        heartbeat_timeout_s=g(lambda: r.number(m, "heartbeat_timeout_s", "mavlink.", MAVLINK.heartbeat_timeout_s,
                                               at_least=0.2, at_most=30.0), MAVLINK.heartbeat_timeout_s),
        override_hz=g(lambda: r.number(m, "override_hz", "mavlink.", MAVLINK.override_hz, at_least=1.0,
                                       at_most=100.0), MAVLINK.override_hz),
        command_timeout_s=g(lambda: r.number(m, "command_timeout_s", "mavlink.", MAVLINK.command_timeout_s,
                                             at_least=0.05, at_most=10.0), MAVLINK.command_timeout_s))
    with r.gather():
        try:
            parse_udp_endpoint(config.endpoint)
        except ValueError as exc:
            raise r.fail("mavlink.endpoint", str(exc) + ".") from None
    with r.gather():
        if config.throttle_channel == config.steering_channel:
            raise r.fail("mavlink.steering_channel", f"is {config.steering_channel}, the same channel as the "
                         "throttle.")
    with r.gather():
        if config.own_system_id == config.system_id:
            raise r.fail("mavlink.own_system_id", f"is {config.own_system_id}, the autopilot's own system id.")
    return config
