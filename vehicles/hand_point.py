"""USV hand point (eq. 8) and the map from a hand-point force to surge force and yaw moment.

Eq. (13): p'' = f + Omega(psi) diag(1/m_u, L/m_r) [tau_u, tau_r] + w. The
project inverts the full matrix, which is regular for every heading when
L != 0 (the paper's form (14) keeps only its diagonal and is singular at
psi = +-90 deg).
"""

from __future__ import annotations

import math

from comms.frames import hand_point_kinematics

__all__ = ["hand_point_kinematics", "hand_point_to_actuators", "actuators_to_hand_point"]


def hand_point_to_actuators(force_x_n: float, force_y_n: float, yaw_rad: float, surge_mass_kg: float,
                            yaw_inertia_kg_m2: float, distance_m: float) -> tuple[float, float]:
    """(surge_force_n, yaw_moment_n_m) giving the hand point the acceleration force/m_u.

    Solves Omega(psi) diag(1/m_u, L/m_r) [tau_u, tau_r] = force / m_u.
    """
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    surge = c * force_x_n + s * force_y_n
    yaw_moment = (yaw_inertia_kg_m2 / (distance_m * surge_mass_kg)) * (-s * force_x_n + c * force_y_n)
    return surge, yaw_moment


def actuators_to_hand_point(surge_force_n: float, yaw_moment_n_m: float, yaw_rad: float, surge_mass_kg: float,
                            yaw_inertia_kg_m2: float, distance_m: float) -> tuple[float, float]:
    """Forward map: the hand-point acceleration (m/s^2) the actuators produce (input part of eq. 13)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    a_u = surge_force_n / surge_mass_kg
    a_r = distance_m * yaw_moment_n_m / yaw_inertia_kg_m2
    return c * a_u - s * a_r, s * a_u + c * a_r
