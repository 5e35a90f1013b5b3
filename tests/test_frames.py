"""Frame maps: USV hand point (eqs. 8, 13), UAV force -> attitude (eq. 4), angle wrapping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sim.uav import thrust_direction
from sim.usv import UsvState, hand_point, usv_derivative, usv_rk4_step
from comms.frames import wrap_angle_rad
from vehicles.attitude import desired_attitude
from vehicles.hand_point import actuators_to_hand_point, hand_point_kinematics, hand_point_to_actuators

SURGE_MASS_KG = 25.8  # Table 1 m_u
YAW_INERTIA_KG_M2 = 2.76  # Table 1 m_r
HAND_POINT_M = 1.0  # case1.toml known_model.usv_hand_point_distance_m

# All round the circle, with the headings where the paper's form (14) is singular.
HEADINGS_RAD = sorted(set(np.linspace(-math.pi, math.pi, 25).tolist()
                          + [math.pi / 2, -math.pi / 2, 0.0, math.pi, 1e-9, math.pi / 2 + 1e-12]))
FORCES_N = [(10.0, 0.0), (0.0, 10.0), (-3.0, 7.5), (42.0, -17.0), (0.0, 0.0), (-1e-3, 2e-3)]


@pytest.mark.parametrize("yaw", HEADINGS_RAD)
def test_hand_point_map_round_trips_at_every_heading(yaw):
    """actuators_to_hand_point(hand_point_to_actuators(F)) = F / m_u, including psi = +-90 deg."""
    for fx, fy in FORCES_N:
        surge, moment = hand_point_to_actuators(fx, fy, yaw, SURGE_MASS_KG, YAW_INERTIA_KG_M2, HAND_POINT_M)
        assert math.isfinite(surge) and math.isfinite(moment)
        ax, ay = actuators_to_hand_point(surge, moment, yaw, SURGE_MASS_KG, YAW_INERTIA_KG_M2, HAND_POINT_M)
        # An orthogonal rotation and its transpose: only rounding, ~1e-16 of |F|/m_u.
        tol = 1e-13 * math.hypot(fx, fy) / SURGE_MASS_KG  # zero force maps to exactly zero
        assert ax == pytest.approx(fx / SURGE_MASS_KG, abs=tol)
        assert ay == pytest.approx(fy / SURGE_MASS_KG, abs=tol)
    # The inverse is bounded (no singularity): |tau_u| = |F| exactly for a rotation,
    # |tau_r| <= m_r / (L m_u) |F|; 1e-12 relative is rounding.
    surge, moment = hand_point_to_actuators(10.0, 0.0, yaw, SURGE_MASS_KG, YAW_INERTIA_KG_M2, HAND_POINT_M)
    assert math.hypot(surge, moment * HAND_POINT_M * SURGE_MASS_KG / YAW_INERTIA_KG_M2) == pytest.approx(10.0, rel=1e-12)


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, -math.pi / 2, math.pi, 2.2])
def test_hand_point_actuators_give_the_plant_the_asked_acceleration(yaw, usv_params):
    """At rest, the (tau_u, tau_r) of hand_point_to_actuators make the plant's hand point accelerate at F / m_u."""
    fx, fy = 12.0, -5.0
    surge, moment = hand_point_to_actuators(fx, fy, yaw, usv_params.surge_mass_kg, usv_params.yaw_inertia_kg_m2,
                                            HAND_POINT_M)
    state = UsvState(0.0, 0.0, yaw, 0.0, 0.0, 0.0)
    _, _, _, du, dv, dr = usv_derivative(0.0, np.array(state), np.array([surge, moment]), np.zeros(2),
                                         usv_params.packed())
    c, s = math.cos(yaw), math.sin(yaw)
    # d/dt of the hand-point velocity at u = v = r = 0: (du c - (dv + L dr) s, du s + (dv + L dr) c).
    ax = du * c - (dv + HAND_POINT_M * dr) * s
    ay = du * s + (dv + HAND_POINT_M * dr) * c
    # Linear algebra on O(1) numbers: 1e-12 absolute is rounding.
    assert ax == pytest.approx(fx / usv_params.surge_mass_kg, abs=1e-12)
    assert ay == pytest.approx(fy / usv_params.surge_mass_kg, abs=1e-12)


def test_hand_point_kinematics_matches_finite_difference_along_a_trajectory(usv_params):
    """The hand-point velocity of hand_point_kinematics equals d/dt of the hand-point position of a turning USV."""
    dt = 1e-3
    state = UsvState(5.0, -3.0, 1.2, 0.8, 0.05, 0.0)
    command, calm = np.array([15.0, 0.8]), np.zeros(2)  # surge force, yaw moment: accelerates and turns
    params = usv_params.packed()
    states = [state]
    for k in range(6000):  # 6 s, a good part of a turn
        state = UsvState(*usv_rk4_step(k * dt, np.array(state), command, calm, calm, calm, params, dt))
        states.append(state)
    assert abs(states[-1].yaw_rad - states[0].yaw_rad) > 1.0  # really turned
    checked = 0
    for k in range(1, len(states) - 1, 250):
        st_k = states[k]
        px, py, vx, vy = hand_point_kinematics(*st_k, HAND_POINT_M)
        assert (px, py) == pytest.approx(hand_point(st_k, HAND_POINT_M), abs=1e-12)
        before = hand_point(states[k - 1], HAND_POINT_M)
        after = hand_point(states[k + 1], HAND_POINT_M)
        fd_vx = (after[0] - before[0]) / (2 * dt)
        fd_vy = (after[1] - before[1]) / (2 * dt)
        # Central difference: truncation dt^2/6 |p'''| with |p'''| of order a few
        # m/s^3 here (~1e-6 m/s); roundoff 1e-16 * 10 m / 2e-3 s ~ 1e-12. 1e-5 m/s.
        assert vx == pytest.approx(fd_vx, abs=1e-5), f"t = {k * dt}"
        assert vy == pytest.approx(fd_vy, abs=1e-5), f"t = {k * dt}"
        checked += 1
    assert checked >= 20


MAX_TILT_RAD = 0.6  # a tilt limit of the order of case1's gains.*.max_tilt_rad
YAWS_RAD = [0.0, 0.5, math.pi / 2, 2.5, math.pi, -math.pi / 2, -2.0, -0.1]
HOVER_N = 25.8 * 9.8


@pytest.mark.parametrize("yaw", YAWS_RAD)
def test_desired_attitude_reproduces_force_direction_within_tilt_limit(yaw):
    """desired_attitude then thrust_direction points the body z axis along a commanded force inside the tilt cone."""
    for fx, fy in [(0.0, 0.0), (30.0, 0.0), (0.0, -30.0), (40.0, 55.0), (-60.0, 20.0)]:
        fz = HOVER_N
        assert math.hypot(fx, fy) <= fz * math.tan(MAX_TILT_RAD)  # inside the cone by construction
        roll, pitch, realised = desired_attitude(fx, fy, fz, yaw, MAX_TILT_RAD)
        assert realised == (fx, fy, fz)  # inside the cone: returned untouched, exactly
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        # Trig identities only: 1e-12 absolute on unit-vector components is rounding.
        assert thrust_direction(roll, pitch, yaw) == pytest.approx((fx / norm, fy / norm, fz / norm), abs=1e-12)


@pytest.mark.parametrize("yaw", YAWS_RAD)
def test_desired_attitude_limits_tilt_and_keeps_horizontal_direction(yaw):
    """A force outside the tilt cone is realised at exactly max tilt, in the commanded horizontal direction."""
    fx, fy, fz = 300.0, -200.0, HOVER_N
    roll, pitch, realised = desired_attitude(fx, fy, fz, yaw, MAX_TILT_RAD)
    ex, ey, ez = thrust_direction(roll, pitch, yaw)
    # Rounding only (1e-12) on angles and unit-vector components.
    assert math.acos(min(1.0, ez)) == pytest.approx(MAX_TILT_RAD, abs=1e-12)
    assert math.atan2(ey, ex) == pytest.approx(math.atan2(fy, fx), abs=1e-12)
    norm = math.sqrt(sum(c * c for c in realised))
    assert (ex, ey, ez) == pytest.approx(tuple(c / norm for c in realised), abs=1e-12)
    assert realised[2] == fz  # the vertical part is kept


@settings(max_examples=500, deadline=None)
@given(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False))
@example(math.pi)
@example(-math.pi)
@example(math.nextafter(-math.pi, -math.inf))  # just below -pi
@example(3 * math.pi)
@example(-3 * math.pi)
@example(0.0)
def test_wrap_angle_lands_in_half_open_interval(angle):
    """wrap_angle_rad(a) is in [-pi, pi) and differs from a by a whole number of turns."""
    wrapped = wrap_angle_rad(angle)
    assert -math.pi <= wrapped < math.pi
    turns = (angle - wrapped) / (2 * math.pi)
    # The float % is exact up to one rounding of |a| + pi: 1e-15 of (|a| + 1) turns.
    assert abs(turns - round(turns)) <= 1e-15 * (abs(angle) + 1.0)
