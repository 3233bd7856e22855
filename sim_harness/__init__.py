"""Simulation: plant and environment, world process, card emulator, scenarios, launcher, reports."""

from vessel.native import install as _install_native

_install_native()  # the compiled hot path, when its build matches the sources (vessel/native.py)
