"""The boat as a physical system: parameters, dynamics, propulsion, pulses, geometry, output models.

- `vessel.model.params`     Table 1-2 of the paper, loaded from TOML
- `vessel.model.dynamics`   3-DOF hull model (eq 3-5, corrected) and its RK4 step
- `vessel.model.propulsion` thrust (eq 6-9), its inverse (eq 10-11) and the actuator limits
- `vessel.model.pulse`      servo-card pulse widths (eq 1-2) and their inverses
- `vessel.model.geometry`   the control point and leader kinematics
- `vessel.model.io_models`  l-l (eq 24-25, corrected) and l-psi input-output models
- `vessel.model.prediction` a leader's state carried forward over its age
"""
