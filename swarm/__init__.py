"""The Zenoh middleware of usv-swarm and the `swarm` command."""
