"""UAV 6-DOF plant, eq. (1).

State (earth frame x, y horizontal, z = altitude up; ZYX Euler angles):
``UavState(x_m, y_m, z_m, vx_m_s, vy_m_s, vz_m_s, roll_rad, pitch_rad, yaw_rad,
roll_rate_rad_s, pitch_rate_rad_s, yaw_rate_rad_s)``; the angular rates are the
Euler-angle rates, as in eq. (1).
Input: ``UavInput(thrust_n, roll_torque_n_m, pitch_torque_n_m, yaw_torque_n_m)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple


class UavState(NamedTuple):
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
    thrust_n: float
    roll_torque_n_m: float
    pitch_torque_n_m: float
    yaw_torque_n_m: float


def _no_disturbance(t_s: float) -> tuple[float, float, float]:
    return (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class UavParams:
    mass_kg: float
    gravity_m_s2: float
    inertia_kg_m2: tuple[float, float, float]
    translational_drag_n_s_m: tuple[float, float, float]
    rotational_drag_n_m_s_rad: tuple[float, float, float]
    rotor_inertia_kg_m2: float
    residual_rotor_speed_rad_s: float
    disturbance_m_s2: Callable[[float], tuple[float, float, float]] = _no_disturbance


def thrust_direction(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, float, float]:
    """R(phi, theta, psi) e3: the body z axis in the earth frame (eq. 4)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return (cr * sp * cy + sr * sy, cr * sp * sy - sr * cy, cp * cr)


def uav_derivative(t_s: float, x: Sequence[float], u: Sequence[float], p: UavParams) -> list[float]:
    """d/dt of :class:`UavState` for input :class:`UavInput` (eq. 1)."""
    _, _, _, vx, vy, vz, roll, pitch, yaw, dr, dp, dy = x
    thrust, t_roll, t_pitch, t_yaw = u
    m = p.mass_kg
    jx, jy, jz = p.inertia_kg_m2
    kx, ky, kz = p.translational_drag_n_s_m
    kr, kp, ky_rot = p.rotational_drag_n_m_s_rad
    jr_omega = p.rotor_inertia_kg_m2 * p.residual_rotor_speed_rad_s
    ex, ey, ez = thrust_direction(roll, pitch, yaw)
    gx, gy, gz = p.disturbance_m_s2(t_s)
    return [
        vx,
        vy,
        vz,
        (ex * thrust - kx * vx) / m + gx,
        (ey * thrust - ky * vy) / m + gy,
        (ez * thrust - kz * vz) / m - p.gravity_m_s2 + gz,
        dr,
        dp,
        dy,
        dp * dy * (jy - jz) / jx - jr_omega * dp / jx + (t_roll - kr * dr) / jx,
        dr * dy * (jz - jx) / jy + jr_omega * dr / jy + (t_pitch - kp * dp) / jy,
        dr * dp * (jx - jy) / jz + (t_yaw - ky_rot * dy) / jz,
    ]
