"""The node roles: a vessel node, a virtual leader, the supervisor and its versions, the world link,
the field hardware and the trial runner."""
