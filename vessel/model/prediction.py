"""A leader's state carried forward over its age.

A state that arrives `age` seconds after it was measured is predicted to now at constant velocity
and yaw rate: position += velocity * age, heading += yaw rate * age; the velocities, accelerations
and yaw rate are kept. Over the few periods a state may age before it counts as stale this is
second-order accurate in the leader's acceleration (error about a age^2 / 2).
"""

from __future__ import annotations

from vessel.model.geometry import PointKinematics


def predict(k: PointKinematics, age_s: float) -> PointKinematics:
    """`k` carried forward by `age_s` seconds (0 or less: `k` itself)."""
    if age_s <= 0.0:
        return k
    return PointKinematics(k.x + k.x_dot * age_s, k.y + k.y_dot * age_s, k.x_dot, k.y_dot, k.x_ddot,
                           k.y_ddot, k.theta + k.theta_dot * age_s, k.theta_dot, k.theta_ddot)
