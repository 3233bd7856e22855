"""Analyses of one boat that no control loop runs: zero dynamics and disturbances.

- `vessel.analysis.zero_dynamics` internal dynamics of the control-point scheme (eq 19-23, corrected)
- `vessel.analysis.disturbance`   disturbance estimate (eq 50) and the singular control-point distance (eq 48)
"""
