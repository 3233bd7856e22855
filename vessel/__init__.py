"""One vessel's science: parameters, dynamics, propulsion, input-output models, analysis.

Nothing in this package (outside `vessel.hw`) does I/O beyond reading a parameter file, and importing
it pulls in none of zenoh, msgpack, pyserial or matplotlib. Submodules are imported explicitly:

- `vessel.model.params`        Table 1-2 of the paper, loaded from TOML
- `vessel.model.dynamics`      3-DOF hull model (eq 3-5, corrected) and its RK4 step
- `vessel.model.propulsion`    thrust (eq 6-9), its inverse (eq 10-11) and actuator limits
- `vessel.model.pulse`         servo-card pulse widths (eq 1-2) and their inverses
- `vessel.model.geometry`      control point and leader kinematics
- `vessel.model.io_models`     l-l (eq 24-25, corrected) and l-psi input-output models
- `vessel.analysis.zero_dynamics` internal dynamics of the control-point scheme (eq 19-23, corrected)
- `vessel.analysis.disturbance`   disturbance estimate (eq 50) and the singular control-point distance (eq 48)
"""
