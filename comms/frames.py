"""Frame and angle helpers shared by the physics, the vehicles and the ground station."""

from __future__ import annotations

import math

_TAU = 2.0 * math.pi


def wrap_angle_rad(angle_rad: float) -> float:
    """Wrap to [-pi, pi)."""
    wrapped = (angle_rad + math.pi) % _TAU
    if wrapped >= _TAU:
        wrapped = 0.0
    return wrapped - math.pi


def hand_point_kinematics(x_m: float, y_m: float, yaw_rad: float, surge_m_s: float, sway_m_s: float,
                          yaw_rate_rad_s: float, distance_m: float) -> tuple[float, float, float, float]:
    """(p_x, p_y, p_x', p_y') in the earth frame of a USV's hand point (eq. 8), ``distance_m`` ahead of the hull."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    lr = distance_m * yaw_rate_rad_s
    return (
        x_m + distance_m * c,
        y_m + distance_m * s,
        surge_m_s * c - (sway_m_s + lr) * s,
        surge_m_s * s + (sway_m_s + lr) * c,
    )
