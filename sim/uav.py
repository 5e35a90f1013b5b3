"""UAV 6-DOF plant, eq. (1).

State (scenario frame, ENU: x east, y north, z = altitude up; ZYX Euler angles
of the FLU body; the angular rates are the Euler-angle rates, as in eq. 1), in
this order: see :class:`UavState`.
Input ``u`` = (thrust_n, roll_torque_n_m, pitch_torque_n_m, yaw_torque_n_m).
Disturbance ``w`` = the earth-frame acceleration (x, y, z), m/s^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from sim.integrators import rk4_step, rk4_step_rows


class UavState(NamedTuple):
    """The slots of a UAV state vector, in order."""

    x_m: float
    y_m: float
    z_m: float
    vx_m_s: float
    vy_m_s: float
    vz_m_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float


class UavInput(NamedTuple):
    """The slots of a UAV actuator vector, in order."""

    thrust_n: float
    roll_torque_n_m: float
    pitch_torque_n_m: float
    yaw_torque_n_m: float


@dataclass(frozen=True, slots=True)
class UavParams:
    mass_kg: float
    gravity_m_s2: float
    inertia_kg_m2: tuple[float, float, float]
    translational_drag_n_s_m: tuple[float, float, float]
    rotational_drag_n_m_s_rad: tuple[float, float, float]
    rotor_inertia_kg_m2: float
    residual_rotor_speed_rad_s: float

    def packed(self) -> np.ndarray:
        """The parameters as one flat array, in declaration order (what the kernel unpacks)."""
        return np.array([self.mass_kg, self.gravity_m_s2, *self.inertia_kg_m2, *self.translational_drag_n_s_m,
                         *self.rotational_drag_n_m_s_rad, self.rotor_inertia_kg_m2,
                         self.residual_rotor_speed_rad_s], dtype=np.float64)


@njit(cache=True)
def thrust_direction(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, float, float]:
    """R(phi, theta, psi) e3: the body z axis in the earth frame (eq. 4)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return (cr * sp * cy + sr * sy, cr * sp * sy - sr * cy, cp * cr)


@njit(cache=True)
def uav_derivative(t_s: float, x: np.ndarray, u: np.ndarray, w: np.ndarray, p: np.ndarray) -> np.ndarray:
    """d/dt of the state (:class:`UavState` slots) for actuators ``u`` (:class:`UavInput`) and disturbance ``w``, eq. (1)."""
    (m, g, jx, jy, jz, kx, ky, kz, k_roll, k_pitch, k_yaw, j_rotor, omega_rotor) = p
    vx, vy, vz = x[3], x[4], x[5]
    roll, pitch, yaw = x[6], x[7], x[8]
    dr, dp, dy = x[9], x[10], x[11]
    thrust, t_roll, t_pitch, t_yaw = u[0], u[1], u[2], u[3]
    ex, ey, ez = thrust_direction(roll, pitch, yaw)
    jr_omega = j_rotor * omega_rotor
    out = np.empty(12)
    out[0] = vx
    out[1] = vy
    out[2] = vz
    out[3] = (ex * thrust - kx * vx) / m + w[0]
    out[4] = (ey * thrust - ky * vy) / m + w[1]
    out[5] = (ez * thrust - kz * vz) / m - g + w[2]
    out[6] = dr
    out[7] = dp
    out[8] = dy
    out[9] = dp * dy * (jy - jz) / jx - jr_omega * dp / jx + (t_roll - k_roll * dr) / jx
    out[10] = dr * dy * (jz - jx) / jy + jr_omega * dr / jy + (t_pitch - k_pitch * dp) / jy
    out[11] = dr * dp * (jx - jy) / jz + (t_yaw - k_yaw * dy) / jz
    return out


@njit(cache=True)
def uav_rk4_step(t_s: float, x: np.ndarray, u: np.ndarray, w_start: np.ndarray, w_mid: np.ndarray,
                 w_end: np.ndarray, p: np.ndarray, dt_s: float) -> np.ndarray:
    """One RK4 step of the UAV model."""
    return rk4_step(uav_derivative, t_s, x, u, w_start, w_mid, w_end, p, dt_s)


@njit(cache=True)
def uav_rk4_steps(t_s: float, states: np.ndarray, commands: np.ndarray, w_start: np.ndarray, w_mid: np.ndarray,
                  w_end: np.ndarray, p: np.ndarray, dt_s: float) -> None:
    """One RK4 step of every UAV in ``states`` (a row each, in place), each with its row of ``commands``."""
    rk4_step_rows(uav_derivative, t_s, states, commands, w_start, w_mid, w_end, p, dt_s)
