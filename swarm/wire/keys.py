"""Every Zenoh key expression of the system, built in one place (DESIGN.md, "Keys").

    swarm/<fleet>/vessel/<id>/state       VesselState of every vessel and virtual leader
    swarm/<fleet>/vessel/<id>/telemetry   controller internals
    swarm/<fleet>/vessel/<id>/alert       alerts
    swarm/<fleet>/vessel/<id>/cmd         operator commands (queryable, answered with an ack)
    swarm/<fleet>/vessel/world/truth      simulation, lockstep: the world's true hulls and actuators of
                                          each tick, every vessel in one message (WorldTruth), which a
                                          recording keeps as it comes, one message a tick
    swarm/<fleet>/alive/<id>              liveliness token of every process
    swarm/<fleet>/formation               the validated formation (put and queryable)
    swarm/<fleet>/status                  the supervisor's status (queryable; an addition)
    swarm/<fleet>/traffic                 the supervisor's traffic advisories (swarm.core.traffic)
    swarm/<fleet>/contact/<id>            other craft (ContactReport): AIS, the operator, a scenario's
    swarm/<fleet>/sim/clock               lockstep ticks
    swarm/<fleet>/sim/<id>/nav            simulated navigation, world -> vessel
    swarm/<fleet>/sim/<id>/act            simulated servo card, vessel -> world
"""

from __future__ import annotations

import re

# Ids of the fleet's own processes (supervisor, recorder, view, operator, world): never a leader's
# or vessel's; `swarm formation check` refuses them.
from formation_config.structure import RESERVED_IDS as RESERVED_IDS
from vessel.errors import InputError

ROOT = "swarm"
SUPERVISOR_ID = "supervisor"  # the supervisor's id: its token, its alerts, a kill event's name for it
_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")


def check_chunk(value: str, what: str) -> str:
    """A fleet name or id must be one plain key chunk (no '/', wildcards, '$', '#', '?', '@')."""
    if not _CHUNK.fullmatch(value or ""):
        raise InputError(f"the {what} {value!r} cannot be part of a key: use letters, digits, '_', '-', '.'")
    return value


def fleet_root(fleet: str) -> str:
    """The prefix of every key of `fleet` (the name checked as one chunk)."""
    return f"{ROOT}/{check_chunk(fleet, 'fleet name')}"


def vessel_prefix(fleet: str, node_id: str) -> str:
    return f"{fleet_root(fleet)}/vessel/{check_chunk(node_id, 'id')}"


def state(fleet: str, node_id: str) -> str:
    return f"{vessel_prefix(fleet, node_id)}/state"


def telemetry(fleet: str, node_id: str) -> str:
    return f"{vessel_prefix(fleet, node_id)}/telemetry"


def alert(fleet: str, node_id: str) -> str:
    return f"{vessel_prefix(fleet, node_id)}/alert"


def cmd(fleet: str, node_id: str) -> str:
    return f"{vessel_prefix(fleet, node_id)}/cmd"


def world_truth(fleet: str) -> str:
    """Under the vessel keys, so that a recorder of the fleet's vessel keys keeps it."""
    return f"{vessel_prefix(fleet, 'world')}/truth"


def alive(fleet: str, node_id: str) -> str:
    return f"{fleet_root(fleet)}/alive/{check_chunk(node_id, 'id')}"


def formation(fleet: str) -> str:
    return f"{fleet_root(fleet)}/formation"


def formation_apply(fleet: str) -> str:
    """The supervisor's queryable for a new version of the formation (the operator's request)."""
    return f"{fleet_root(fleet)}/formation/apply"


def traffic(fleet: str) -> str:
    return f"{fleet_root(fleet)}/traffic"


def contact(fleet: str, contact_id: str) -> str:
    return f"{fleet_root(fleet)}/contact/{check_chunk(contact_id, 'contact id')}"


def all_contacts(fleet: str) -> str:
    return f"{fleet_root(fleet)}/contact/*"


def status(fleet: str) -> str:
    return f"{fleet_root(fleet)}/status"


def sim_clock(fleet: str) -> str:
    return f"{fleet_root(fleet)}/sim/clock"


def sim_nav(fleet: str, node_id: str) -> str:
    return f"{fleet_root(fleet)}/sim/{check_chunk(node_id, 'id')}/nav"


def sim_act(fleet: str, node_id: str) -> str:
    return f"{fleet_root(fleet)}/sim/{check_chunk(node_id, 'id')}/act"


# Wildcards, for watchers (the supervisor, the recorder, status).
def all_states(fleet: str) -> str:
    return f"{fleet_root(fleet)}/vessel/*/state"


def all_telemetry(fleet: str) -> str:
    return f"{fleet_root(fleet)}/vessel/*/telemetry"


def all_alerts(fleet: str) -> str:
    return f"{fleet_root(fleet)}/vessel/*/alert"


def all_cmds(fleet: str) -> str:
    return f"{fleet_root(fleet)}/vessel/*/cmd"


def all_alive(fleet: str) -> str:
    return f"{fleet_root(fleet)}/alive/*"


def all_sim_nav(fleet: str) -> str:
    return f"{fleet_root(fleet)}/sim/*/nav"


def all_sim_act(fleet: str) -> str:
    return f"{fleet_root(fleet)}/sim/*/act"


def all_vessel_keys(fleet: str) -> str:
    """Every state, telemetry, alert and command key of the fleet (the recorder's subscription)."""
    return f"{fleet_root(fleet)}/vessel/**"


def everything(fleet: str) -> str:
    """Every key of the fleet (what a router relays)."""
    return f"{fleet_root(fleet)}/**"


def id_from_key(key: str) -> str | None:
    """The id of swarm/<fleet>/vessel/<id>/... or swarm/<fleet>/alive/<id>; None otherwise."""
    parts = key.split("/")
    if len(parts) >= 4 and parts[0] == ROOT and parts[2] in ("vessel", "alive"):
        return parts[3]
    return None
