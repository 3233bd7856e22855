"""Access-control rules of a site, derived from the formation graph; deny by default.

Every identity of the site (a certificate common name) gets grants, seen from its own side:

| kind       | puts                                  | subscribes to                 | answers          |
|------------|---------------------------------------|-------------------------------|------------------|
| vessel     | its state, telemetry, alert           | leaders' states, formation, traffic, telemetry, craft | its cmd |
| leader     | its state, telemetry, alert           | the formation, craft          | its cmd          |
| supervisor | the formation, its own alert, traffic | all states, telemetry, alerts | formation, apply, status, cmd |
| recorder, view | nothing                           | every vessel key, formation, traffic, craft | nothing |
| operator   | craft (queries cmd and apply)         | every vessel key, formation, traffic, craft | nothing |
| world      | nav, clock, truth, alerts, traffic, craft (simulation; queries apply) | acts, telemetry | nothing |

(craft: the contact keys, swarm/<fleet>/contact/*, other craft from AIS, the operator or a scenario.)
| router     | relays every key of the fleet                                                           |

A vessel may take the states of every node a repair can make it follow (`possible_leaders`: its
leaders and the chain of first leaders above each), so that it can close ranks when a boat is lost;
plus its own liveliness token, watching every token of the fleet, and queries on the formation (and
the status, for observers; the cmd keys for the operator only). In simulation sites vessels also
put their act and take their nav and the clock, leaders take the clock, and the supervisor takes the
world's truth (a lockstep supervisor's vessel states). The traffic key
carries the supervisor's advisories (`swarm.core.traffic`): the one message from the supervisor,
besides the formation, that a vessel acts on. A vessel takes every vessel's telemetry, whose hull
(at the telemetry rate) lets it run the same rule itself (`swarm.core.neighbours`).

The same block goes into every node's config, and zenoh applies it on each link by the common name
of the certificate at the other end: ingress rules say what that end may send here (puts, replies,
queries, declarations), egress rules what may be sent to it (the data of its subscriptions, the
replies to its queries, the queries it answers). So a peer-to-peer link is held to the same rules as
a link through a router, and a router holds every node that reaches it to them as well.

Zenoh allows a message when an allow rule's key expression includes the message's key. Declarations
sent out (subscribers, queryables, tokens, liveliness interest) are allowed towards every identity on
the fleet's keys: they only tell the other end who wants or offers what, and aggregated wildcard
declarations from a router would otherwise be cut. What they ask for is still held at the ingress.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from formation_config.model import Formation
from formation_config.repair import possible_leaders
from swarm.wire import keys

VESSEL, LEADER, SUPERVISOR, RECORDER, VIEW, OPERATOR, ROUTER, WORLD = (
    "vessel", "leader", "supervisor", "recorder", "view", "operator", "router", "world")
# Identities every site has, besides the formation's vessels and leaders (and `world` in simulation).
SERVICE_IDS = {ROUTER: ROUTER, SUPERVISOR: SUPERVISOR, RECORDER: RECORDER, VIEW: VIEW, OPERATOR: OPERATOR}
ALL_MESSAGES = ("put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                "liveliness_token", "liveliness_query", "declare_liveliness_subscriber")
_DECLARATIONS = ("declare_subscriber", "declare_queryable", "liveliness_token",
                 "declare_liveliness_subscriber", "liveliness_query")


@dataclass(frozen=True, slots=True)
class Grants:
    """What one identity may do on the fleet's keys, from its own point of view."""

    put: tuple[str, ...] = ()  # keys it publishes
    subscribe: tuple[str, ...] = ()  # keys it subscribes to and receives
    query: tuple[str, ...] = ()  # keys it queries (and receives replies on)
    answer: tuple[str, ...] = ()  # keys of its queryables (it is queried and replies on them)
    token: tuple[str, ...] = ()  # its liveliness tokens
    watch: tuple[str, ...] = ()  # liveliness it watches
    relay: bool = False  # a router: every key of the fleet, every message, both ways


def grants(formation: Formation, node_id: str, kind: str, simulation: bool = False) -> Grants:
    """The grants of `node_id` (of `kind`) in `formation`."""
    f = formation.fleet
    token, watch = (keys.alive(f, node_id),), (keys.all_alive(f),)
    observer = (keys.all_vessel_keys(f), keys.formation(f), keys.traffic(f), keys.all_contacts(f))
    if kind == VESSEL:
        leaders = possible_leaders(formation, node_id)
        own = (keys.state(f, node_id), keys.telemetry(f, node_id), keys.alert(f, node_id))
        sim_in = (keys.sim_nav(f, node_id), keys.sim_clock(f)) if simulation else ()
        sim_out = (keys.sim_act(f, node_id),) if simulation else ()
        return Grants(put=own + sim_out,
                      subscribe=(*(keys.state(f, leader) for leader in leaders), keys.formation(f),
                                 keys.traffic(f), keys.all_telemetry(f), keys.all_contacts(f), *sim_in),
                      query=(keys.formation(f),), answer=(keys.cmd(f, node_id),), token=token, watch=watch)
    if kind == LEADER:
        own = (keys.state(f, node_id), keys.telemetry(f, node_id), keys.alert(f, node_id))
        return Grants(put=own, subscribe=(keys.formation(f), keys.all_contacts(f),
                                          *((keys.sim_clock(f),) if simulation else ())),
                      query=(keys.formation(f),), answer=(keys.cmd(f, node_id),), token=token, watch=watch)
    if kind == SUPERVISOR:
        truth = (keys.world_truth(f),) if simulation else ()  # a lockstep supervisor's vessel states
        return Grants(put=(keys.formation(f), keys.alert(f, node_id), keys.traffic(f)),
                      subscribe=(keys.all_states(f), keys.all_telemetry(f), keys.all_alerts(f), *truth),
                      answer=(keys.formation(f), keys.formation_apply(f), keys.status(f), keys.cmd(f, node_id)),
                      token=token, watch=watch)
    if kind in (RECORDER, VIEW):
        clock = (keys.sim_clock(f),) if simulation else ()  # the run's clock, for a recording's log times
        return Grants(subscribe=(*observer, *clock), query=(keys.formation(f), keys.status(f)), token=token,
                      watch=watch)
    if kind == OPERATOR:
        return Grants(put=(keys.all_contacts(f),), subscribe=observer,
                      query=(keys.all_cmds(f), keys.formation(f), keys.formation_apply(f), keys.status(f)),
                      token=token, watch=watch)
    if kind == WORLD:
        return Grants(put=(*(keys.sim_nav(f, v.id) for v in formation.vessels), keys.sim_clock(f), keys.world_truth(f),
                           keys.alert(f, node_id), keys.traffic(f),  # a lockstep world gives the advisories
                           keys.all_contacts(f)),  # ... and a scenario's craft
                      subscribe=(keys.all_sim_act(f), keys.all_telemetry(f)), query=(keys.formation_apply(f),),
                      token=token, watch=watch)
    if kind == ROUTER:
        return Grants(relay=True)
    raise ValueError(f"unknown kind of identity {kind!r}")


def _queried_on(answer: tuple[str, ...], fleet: str) -> tuple[str, ...]:
    """The keys a node answering `answer` may be asked on: the keys themselves, and the operator's
    wildcard over every cmd key (a query is checked by inclusion, so `vessel/*/cmd` needs its rule)."""
    wildcard = (keys.all_cmds(fleet),) if any(k.endswith("/cmd") for k in answer) else ()
    return (*answer, *wildcard)


def _rules_of(node_id: str, g: Grants, fleet: str) -> list[dict[str, Any]]:
    if g.relay:
        return [{"id": f"{node_id}/relay", "permission": "allow", "flows": ["ingress", "egress"],
                 "messages": list(ALL_MESSAGES), "key_exprs": [keys.everything(fleet)]}]
    wanted: list[tuple[str, str, tuple[str, ...], tuple[str, ...]]] = [
        # (name, flow, messages, keys)
        ("puts", "ingress", ("put",), g.put),
        ("subscribes", "ingress", ("declare_subscriber",), g.subscribe),
        ("receives", "egress", ("put",), g.subscribe),
        ("queries", "ingress", ("query",), g.query),
        ("replies-to-it", "egress", ("reply",), g.query),
        ("answers", "ingress", ("declare_queryable", "reply"), g.answer),
        ("is-queried", "egress", ("query",), _queried_on(g.answer, fleet) if g.answer else ()),
        ("token", "ingress", ("liveliness_token",), g.token),
        ("watches", "ingress", ("declare_liveliness_subscriber", "liveliness_query"), g.watch),
        ("declarations-to-it", "egress", _DECLARATIONS, (keys.everything(fleet),)),
    ]
    return [{"id": f"{node_id}/{name}", "permission": "allow", "flows": [flow], "messages": list(messages),
             "key_exprs": list(dict.fromkeys(key_exprs))}
            for name, flow, messages, key_exprs in wanted if key_exprs]


def access_control(formation: Formation, identities: dict[str, str], simulation: bool = False) -> dict[str, Any]:
    """zenoh's `access_control` block for a site whose `identities` map id -> kind."""
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for node_id, kind in identities.items():
        own = _rules_of(node_id, grants(formation, node_id, kind, simulation), formation.fleet)
        rules += own
        subjects.append({"id": f"{node_id}/cert", "cert_common_names": [node_id]})
        policies.append({"id": f"{node_id}/policy", "rules": [r["id"] for r in own], "subjects": [f"{node_id}/cert"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}
