"""How processes run: Zenoh sessions, child processes, reaching a fleet, and `fleet up`."""
