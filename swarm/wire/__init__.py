"""The wire, the ground floor of `swarm`: key expressions, the messages, their codec and JSON schemas."""
