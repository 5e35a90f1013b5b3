"""USV 3-DOF plant, eqs. (5)-(7) with Table 1's CyberShip II hydrodynamics.

State (earth frame x, y horizontal; yaw from +x towards +y; body velocities):
``UsvState(x_m, y_m, yaw_rad, surge_m_s, sway_m_s, yaw_rate_rad_s)``.
Input: ``(surge_force_n, yaw_moment_n_m)``; no sway actuator (underactuated).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple


class UsvState(NamedTuple):
    x_m: float
    y_m: float
    yaw_rad: float
    surge_m_s: float
    sway_m_s: float
    yaw_rate_rad_s: float


class UsvInput(NamedTuple):
    surge_force_n: float
    yaw_moment_n_m: float


def _no_disturbance(t_s: float) -> tuple[float, float]:
    return (0.0, 0.0)


@dataclass(frozen=True, slots=True)
class UsvParams:
    """Hydrodynamic coefficients as printed in Table 1 (f_mu, f_v, f_r)."""

    surge_mass_kg: float
    sway_mass_kg: float
    yaw_inertia_kg_m2: float
    surge_linear_damping_kg_s: float
    surge_quadratic_damping_kg_m: float
    surge_cubic_damping_kg_s_m2: float
    sway_linear_damping_kg_s: float
    sway_quadratic_damping_kg_m: float
    sway_yaw_cross_damping_kg: float
    yaw_linear_damping_kg_m2_s: float
    yaw_quadratic_damping_kg_m2: float
    yaw_sway_cross_term_kg_m: float
    sway_yaw_coupling_kg_m: float
    disturbance_m_s2: Callable[[float], tuple[float, float]] = _no_disturbance


def hydrodynamic_forces(
    surge_m_s: float, sway_m_s: float, yaw_rate_rad_s: float, p: UsvParams
) -> tuple[float, float, float]:
    """Table 1's f_mu (N), f_v (N), f_r (N m): damping plus Coriolis terms."""
    u, v, r = surge_m_s, sway_m_s, yaw_rate_rad_s
    m_u, m_v = p.surge_mass_kg, p.sway_mass_kg
    f_u = (
        -p.surge_cubic_damping_kg_s_m2 * u * u * u
        - p.surge_quadratic_damping_kg_m * abs(u) * u
        - p.surge_linear_damping_kg_s * u
        + m_v * v * r
        + p.sway_yaw_coupling_kg_m * r * r
    )
    f_v = (
        -p.sway_quadratic_damping_kg_m * abs(v) * v
        - p.sway_linear_damping_kg_s * v
        - p.sway_yaw_cross_damping_kg * v * abs(r)
        - m_u * u * r
    )
    f_r = (
        -p.yaw_quadratic_damping_kg_m2 * abs(r) * r
        - p.yaw_linear_damping_kg_m2_s * r
        + p.yaw_sway_cross_term_kg_m * abs(v) * r
        + (m_u - m_v) * u * v
        - p.sway_yaw_coupling_kg_m * u * r
    )
    return f_u, f_v, f_r


def usv_derivative(t_s: float, x: Sequence[float], u: Sequence[float], p: UsvParams) -> list[float]:
    """d/dt of :class:`UsvState` for input :class:`UsvInput`.

    The disturbance ``p.disturbance_m_s2(t)`` is an earth-frame acceleration at
    the hull centre (the project's reading of w_xy in eq. 15): it is rotated into
    surge/sway and applied as m * w on each axis, with no yaw moment.
    """
    _, _, yaw, surge, sway, r = x
    c, s = math.cos(yaw), math.sin(yaw)
    f_u, f_v, f_r = hydrodynamic_forces(surge, sway, r, p)
    wx, wy = p.disturbance_m_s2(t_s)
    w_surge = c * wx + s * wy
    w_sway = -s * wx + c * wy
    return [
        surge * c - sway * s,
        surge * s + sway * c,
        r,
        (f_u + u[0]) / p.surge_mass_kg + w_surge,
        f_v / p.sway_mass_kg + w_sway,
        (f_r + u[1]) / p.yaw_inertia_kg_m2,
    ]


def hand_point(state: UsvState, hand_point_distance_m: float) -> tuple[float, float]:
    """Eq. (8): the point L ahead of the hull centre along the heading."""
    return (
        state.x_m + hand_point_distance_m * math.cos(state.yaw_rad),
        state.y_m + hand_point_distance_m * math.sin(state.yaw_rad),
    )
