"""Simulation: plant and environment, world process, card emulator, scenarios, launcher, reports."""
