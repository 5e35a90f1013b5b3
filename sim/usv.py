"""USV 3-DOF plant, eqs. (5)-(7) with Table 1's CyberShip II hydrodynamics.

State (scenario frame, ENU: x east, y north; yaw from +x towards +y; body
velocities forward/left), in this order: see :class:`UsvState`.
Input ``u`` = (surge_force_n, yaw_moment_n_m): no sway actuator
(underactuated). Disturbance ``w`` = the earth-frame acceleration (x, y) at the
hull centre, m/s^2.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from sim.integrators import rk4_step, rk4_step_rows


class UsvState(NamedTuple):
    """The slots of a USV state vector, in order."""

    x_m: float
    y_m: float
    yaw_rad: float
    surge_m_s: float
    sway_m_s: float
    yaw_rate_rad_s: float


class UsvInput(NamedTuple):
    """The slots of a USV actuator vector, in order."""

    surge_force_n: float
    yaw_moment_n_m: float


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

    def packed(self) -> np.ndarray:
        """The coefficients as one array, in declaration order (what the kernels unpack)."""
        return np.array(dataclasses.astuple(self), dtype=np.float64)


@njit(cache=True)
def hydrodynamic_forces(surge_m_s: float, sway_m_s: float, yaw_rate_rad_s: float,
                        p: np.ndarray) -> tuple[float, float, float]:
    """Table 1's f_mu (N), f_v (N), f_r (N m): damping plus Coriolis terms."""
    (m_u, m_v, _m_r, d_u1, d_u2, d_u3, d_v1, d_v2, d_vr, d_r1, d_r2, c_vr, m_23) = p
    u, v, r = surge_m_s, sway_m_s, yaw_rate_rad_s
    f_u = -d_u3 * u * u * u - d_u2 * abs(u) * u - d_u1 * u + m_v * v * r + m_23 * r * r
    f_v = -d_v2 * abs(v) * v - d_v1 * v - d_vr * v * abs(r) - m_u * u * r
    f_r = -d_r2 * abs(r) * r - d_r1 * r + c_vr * abs(v) * r + (m_u - m_v) * u * v - m_23 * u * r
    return f_u, f_v, f_r


@njit(cache=True)
def usv_derivative(t_s: float, x: np.ndarray, u: np.ndarray, w: np.ndarray, p: np.ndarray) -> np.ndarray:
    """d/dt of the state (:class:`UsvState` slots) for actuators ``u`` (:class:`UsvInput`) and disturbance ``w``.

    The disturbance is an earth-frame acceleration at the hull centre (the
    project's reading of w_xy in eq. 15): rotated into surge/sway and applied as
    m * w on each axis, with no yaw moment.
    """
    yaw, surge, sway, r = x[2], x[3], x[4], x[5]
    tau_u, tau_r, wx, wy = u[0], u[1], w[0], w[1]
    c, s = math.cos(yaw), math.sin(yaw)
    f_u, f_v, f_r = hydrodynamic_forces(surge, sway, r, p)
    out = np.empty(6)
    out[0] = surge * c - sway * s
    out[1] = surge * s + sway * c
    out[2] = r
    out[3] = (f_u + tau_u) / p[0] + c * wx + s * wy
    out[4] = f_v / p[1] - s * wx + c * wy
    out[5] = (f_r + tau_r) / p[2]
    return out


@njit(cache=True)
def usv_rk4_step(t_s: float, x: np.ndarray, u: np.ndarray, w_start: np.ndarray, w_mid: np.ndarray,
                 w_end: np.ndarray, p: np.ndarray, dt_s: float) -> np.ndarray:
    """One RK4 step of the USV model."""
    return rk4_step(usv_derivative, t_s, x, u, w_start, w_mid, w_end, p, dt_s)


@njit(cache=True)
def usv_rk4_steps(t_s: float, states: np.ndarray, commands: np.ndarray, w_start: np.ndarray, w_mid: np.ndarray,
                  w_end: np.ndarray, p: np.ndarray, dt_s: float) -> None:
    """One RK4 step of every USV in ``states`` (a row each, in place), each with its row of ``commands``."""
    rk4_step_rows(usv_derivative, t_s, states, commands, w_start, w_mid, w_end, p, dt_s)


def hand_point(state: UsvState, hand_point_distance_m: float) -> tuple[float, float]:
    """Eq. (8): the point L ahead of the hull centre along the heading."""
    return (
        state.x_m + hand_point_distance_m * math.cos(state.yaw_rad),
        state.y_m + hand_point_distance_m * math.sin(state.yaw_rad),
    )
