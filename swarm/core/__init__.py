"""The vessel node and the supervisor without a transport: the seams, the tick pipeline, the rules.

- `swarm.core.boat`    the hardware seam (navigation in, actuator out) and a local hull
- `swarm.core.bus`     the bus seam (payloads out, leader states and commands in) and its loopback double
- `swarm.core.control` the control stack of a vessel, built from its formation entry
- `swarm.core.book`    `LeaderBook`: the leaders a node listens to, the states it takes, their staleness
- `swarm.core.node`    `NodeCore`: the tick pipeline (prediction, modes, control, publication, alerts)
                       over the book, and its real-time and lockstep tick sources
- `swarm.core.supervision` `SupervisorCore`: the supervisor's rules over its `FleetView`, on a
                       `SupervisorBus` (`swarm.core.supervisor_bus`), with its versions (`swarm.core.versions`)

Nothing here imports zenoh; `swarm.roles.node` connects a node core to a Zenoh session, and
`swarm.roles.supervisor` the supervisor's.
"""
