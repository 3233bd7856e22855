"""Subcommands of `swarm` that live in the swarm package."""
