"""Plant models, the RK4 integrator and the physics node (sim/)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from numba import njit

from comms.messages import ActuatorCommand, UsvStateMsg
from sim.integrators import integrate
from sim.physics import ActuatorLimits, Physics, SimVehicle, initial_uav_state, initial_usv_state
from sim.disturbances import sinusoid
from sim.uav import UavState, uav_derivative, uav_rk4_step
from sim.usv import UsvState, usv_derivative, usv_rk4_step

DT_S = 0.01  # case1.toml: control_rate_hz = 100, physics_substeps = 1

# Table 1 / paper-digest section 2, written out independently of the source.
PAPER_SURGE_MASS_KG = 25.8
PAPER_SURGE_CUBIC = 5.87
PAPER_SURGE_QUADRATIC = 1.33
PAPER_SURGE_LINEAR = 0.72


def _paper_surge_decay(t_s: float, y: np.ndarray) -> list[float]:
    """[path length s, surge u]: s' = u, m_u u' = -5.87 u^3 - 1.33 |u| u - 0.72 u."""
    s, u = y
    force = -PAPER_SURGE_CUBIC * u**3 - PAPER_SURGE_QUADRATIC * abs(u) * u - PAPER_SURGE_LINEAR * u
    return [u, force / PAPER_SURGE_MASS_KG]


def test_usv_surge_decays_as_table1_hydrodynamics_predict(usv_params):
    """An unforced USV at 1.5 m/s surge slows exactly as m_u u' = -5.87 u^3 - 1.33|u|u - 0.72 u says."""
    x0, y0, yaw = 3.0, -2.0, 0.32175
    u0 = 1.5
    reference = solve_ivp(_paper_surge_decay, (0.0, 10.0), [0.0, u0], rtol=1e-10, atol=1e-12,
                          dense_output=True, method="DOP853")
    state = UsvState(x0, y0, yaw, u0, 0.0, 0.0)
    steps_per_s = round(1.0 / DT_S)
    for second in range(1, 11):
        state = UsvState(*integrate(usv_derivative, (second - 1) * 1.0, np.array(state), np.zeros(2), np.zeros(2),
                                    usv_params.packed(), DT_S, steps_per_s))
        s_ref, u_ref = reference.sol(float(second))
        # RK4 at dt = 0.01 on a system whose fastest rate is ~1.7 /s: local error
        # ~(1.7 * 0.01)^5 / 120 per step, observed global error ~1e-13 m/s and
        # ~1e-10 m; solve_ivp is at rtol 1e-10. 1e-8 keeps two orders of margin
        # and is far below any modelling slip (0.725 instead of 0.72 shifts u by ~1e-3).
        assert state.surge_m_s == pytest.approx(u_ref, abs=1e-8), f"surge at t = {second} s"
        # The hull moves along its unchanged heading by the distance travelled.
        assert state.x_m == pytest.approx(x0 + s_ref * math.cos(yaw), abs=1e-8), f"x at t = {second} s"
        assert state.y_m == pytest.approx(y0 + s_ref * math.sin(yaw), abs=1e-8), f"y at t = {second} s"
        # With v = r = 0 every term of f_v and f_r carries a factor v or r, and
        # psi' = r: exactly zero, no tolerance.
        assert state.sway_m_s == 0.0
        assert state.yaw_rate_rad_s == 0.0
        assert state.yaw_rad == yaw
    # Sanity: the boat really decelerated (so the comparison was not trivial).
    assert state.surge_m_s < 0.5 * u0


def test_uav_hovers_with_weight_thrust_and_no_torque(uav_params):
    """With thrust m g and zero torques (no disturbance) the UAV stays put and level for 10 s."""
    start = initial_uav_state(1.0, -2.0, 8.0, 0.0)
    thrust = uav_params.mass_kg * uav_params.gravity_m_s2
    hover = np.array([thrust, 0.0, 0.0, 0.0])  # thrust m g, no torque; no disturbance below
    end = UavState(*integrate(uav_derivative, 0.0, np.array(start), hover, np.zeros(3), uav_params.packed(), DT_S,
                              1000))
    drift = math.dist((end.x_m, end.y_m, end.z_m), (start.x_m, start.y_m, start.z_m))
    # Only floating-point residue of (m g)/m - g (~1e-15 m/s^2) can move it:
    # 0.5 * 1e-15 * 10^2 ~ 1e-13 m; 1e-9 m is the brief's bound.
    assert drift < 1e-9
    # Every angular acceleration term carries a rate or a torque, all exactly 0.
    assert (end.roll_rad, end.pitch_rad, end.yaw_rad) == (0.0, 0.0, 0.0)
    assert (end.roll_rate_rad_s, end.pitch_rate_rad_s, end.yaw_rate_rad_s) == (0.0, 0.0, 0.0)


@njit
def _oscillator(t_s, x, u, w, p):
    """x'' = -x as [x, x']."""
    return np.array([x[1], -x[0]])


@njit
def _gaussian(t_s, x, u, w, p):
    """x' = -2 t x, x(0) = 1: x = exp(-t^2); exercises the stage times."""
    return np.array([-2.0 * t_s * x[0]])


@pytest.mark.parametrize(
    ("f", "x0", "exact"),
    [
        (_oscillator, (1.0, 0.0), lambda t: math.cos(t)),
        (_gaussian, (1.0,), lambda t: math.exp(-t * t)),
    ],
    ids=["harmonic-oscillator", "time-varying-gaussian"],
)
def test_rk4_converges_at_fourth_order(f, x0, exact):
    """Halving dt divides the RK4 global error by about 2^4 = 16."""
    t_end = 2.0
    errors = []
    for steps in (40, 80, 160):
        x = integrate(f, 0.0, np.array(x0), np.zeros(0), np.zeros(0), np.zeros(0), t_end / steps, steps)
        errors.append(abs(x[0] - exact(t_end)))
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(len(errors) - 1)]
    # Errors here are 1e-7..1e-10, far above roundoff (1e-16), so the observed
    # order sits close to the asymptotic 4; 3.8..4.2 allows the pre-asymptotic
    # drift of the coarsest step.
    for order in orders:
        assert 3.8 <= order <= 4.2, f"observed orders {orders}, errors {errors}"


def _limits() -> ActuatorLimits:
    return ActuatorLimits((-150.0, -50.0), (150.0, 50.0))  # case1.toml surge_force_max_n, yaw_moment_max_n_m


def _usv_node(usv_params) -> Physics:
    vehicle = SimVehicle(sysid=2, kind="usv", state=initial_usv_state(0.0, 0.0, 0.3), params=usv_params,
                         limits=_limits(), command=(0.0, 0.0), key="fleet/test/2/state")
    return Physics([vehicle], dt_s=DT_S, substeps=2, fleet_id="test")


def _usv_state(outputs) -> UsvStateMsg:
    (_, msg), = outputs
    assert isinstance(msg, UsvStateMsg)
    return msg


def test_physics_holds_last_command_and_counts_misses(usv_params):
    """A step without a new ActuatorCommand reuses the previous one and counts one miss."""
    command = (20.0, 1.5)
    held = _usv_node(usv_params)
    resent = _usv_node(usv_params)
    held_out = _usv_state(held.step([ActuatorCommand(2, 0.0, command)]))
    resent_out = _usv_state(resent.step([ActuatorCommand(2, 0.0, command)]))
    assert held_out == resent_out
    assert held.vehicles[2].missed_commands == 0
    for k in range(1, 6):
        held_out = _usv_state(held.step([]))
        resent_out = _usv_state(resent.step([ActuatorCommand(2, k * DT_S, command)]))
        # Same command, same arithmetic: the two runs must agree bit for bit.
        assert held_out == resent_out, f"step {k}"
        assert held.vehicles[2].command == command
        assert held.vehicles[2].missed_commands == k
    assert resent.vehicles[2].missed_commands == 0
    # The held command really acted on the plant.
    assert held_out.surge_m_s > 0.0 and held_out.yaw_rate_rad_s > 0.0


def test_physics_clamps_command_to_actuator_limits(usv_params):
    """An over-range ActuatorCommand is saturated to ActuatorLimits before it is integrated."""
    clamped = _usv_node(usv_params)
    direct = _usv_node(usv_params)
    out = _usv_state(clamped.step([ActuatorCommand(2, 0.0, (1000.0, -1000.0))]))
    assert clamped.vehicles[2].command == (150.0, -50.0)
    ref = _usv_state(direct.step([ActuatorCommand(2, 0.0, (150.0, -50.0))]))
    assert out == ref  # identical command after clamping: bit-for-bit identical state
    # Within-range values pass unchanged.
    clamped.step([ActuatorCommand(2, DT_S, (-149.0, 49.5))])
    assert clamped.vehicles[2].command == (-149.0, 49.5)


def test_physics_step_integrates_the_plant_with_the_command(usv_params):
    """One node step equals `substeps` RK4 steps of usv_derivative with the (clamped) command."""
    node = _usv_node(usv_params)
    out = _usv_state(node.step([ActuatorCommand(2, 0.0, (30.0, 2.0))]))
    h = DT_S / 2
    x = np.array(initial_usv_state(0.0, 0.0, 0.3))
    command, calm = np.array([30.0, 2.0]), np.zeros(2)  # the command, no disturbance
    for k in range(2):
        x = usv_rk4_step(k * h, x, command, calm, calm, calm, usv_params.packed(), h)
    x = UsvState(*x)
    # Same operations in the same order: agreement to the last bit is expected;
    # 1e-15 only absorbs the heading wrap of the message.
    assert (out.x_m, out.y_m, out.surge_m_s, out.sway_m_s, out.yaw_rate_rad_s) == pytest.approx(
        (x.x_m, x.y_m, x.surge_m_s, x.sway_m_s, x.yaw_rate_rad_s), abs=1e-15)
    assert out.yaw_rad == pytest.approx(x.yaw_rad, abs=1e-15)
    assert out.time_s == pytest.approx(DT_S, abs=1e-15)


def test_vehicles_stepped_together_match_each_stepped_alone(usv_params, uav_params):
    """Physics steps the vehicles that share a kind, parameters and disturbance in one call (PlantBatch):
    each must end exactly where stepping it alone with its kind's single-vehicle RK4 puts it, whatever
    its batch (three USVs under one disturbance, one USV under another, two UAVs), over 20 steps of
    commands that differ per vehicle, some saturated, and one vehicle that gets no commands at all."""
    usv_sea = sinusoid((0.3, -0.2), (0.5, 0.8), (0.1, 1.0))
    usv_other = sinusoid((0.1, 0.1), (1.5, 0.2), (0.0, 0.0))
    uav_wind = sinusoid((0.2, 0.1, -0.1), (0.4, 0.6, 0.9), (0.0, 0.5, 1.0))
    uav_limits = ActuatorLimits((0.0, -100.0, -100.0, -50.0), (500.0, 100.0, 100.0, 50.0))
    plan = [("usv", usv_sea), ("uav", uav_wind), ("usv", usv_sea), ("usv", usv_other), ("usv", usv_sea),
            ("uav", uav_wind)]
    vehicles, alone = [], {}
    for sysid, (kind, disturbance) in enumerate(plan, start=1):
        if kind == "usv":
            state, limits, idle = initial_usv_state(2.0 * sysid, -1.0 * sysid, 0.2 * sysid), _limits(), (0.0, 0.0)
        else:
            state, limits, idle = initial_uav_state(1.0 * sysid, 0.5, 8.0, 0.1 * sysid), uav_limits, (0.0,) * 4
        params = usv_params if kind == "usv" else uav_params
        vehicles.append(SimVehicle(sysid, kind, state, params, limits, idle, f"fleet/test/{sysid}/state", disturbance))
        alone[sysid] = (kind, np.array(state, dtype=np.float64), params.packed(), disturbance, limits, idle)
    node = Physics(vehicles, dt_s=DT_S, substeps=2, fleet_id="test")
    assert sorted(len(b.members) for b in node.batches) == [1, 2, 3]
    held = {sysid: alone[sysid][5] for sysid in alone}
    h = DT_S / 2
    for k in range(20):
        t = k * DT_S
        commands = []
        for sysid, (kind, *_rest) in alone.items():
            if sysid == 3:
                continue  # never commanded: holds its idle command
            values = (40.0 * math.sin(t + sysid), 500.0 * math.cos(t)) if kind == "usv" else (
                24.0 + sysid, 0.01 * sysid, -0.02, 150.0 * math.sin(t))  # 500 N m and 150 N m saturate
            commands.append(ActuatorCommand(sysid, t, values))
            held[sysid] = alone[sysid][4].clamp(values)
        out = dict((msg.sysid, msg) for _, msg in node.step(commands))
        for sysid, (kind, x, p, w, _limits_of, _idle) in alone.items():
            stepper = usv_rk4_step if kind == "usv" else uav_rk4_step
            u = np.array(held[sysid], dtype=np.float64)
            for sub in range(2):
                ts = t + sub * h
                x = stepper(ts, x, u, w(ts), w(ts + 0.5 * h), w(ts + h), p, h)
            alone[sysid] = (kind, x, p, w, _limits_of, _idle)
            assert np.array_equal(node.vehicles[sysid].state, x), f"vehicle {sysid} after step {k + 1}"
        assert out[1].time_s == pytest.approx((k + 1) * DT_S, abs=1e-15)
    assert node.vehicles[3].missed_commands == 20 and node.vehicles[1].saturated_commands == 20


def test_physics_clamps_uav_thrust_to_its_floor(uav_params):
    """A negative UAV thrust command is raised to thrust_min_n and torques to +-torque_max."""
    limits = ActuatorLimits((0.0, -100.0, -100.0, -50.0), (500.0, 100.0, 100.0, 50.0))  # case1.toml choices
    vehicle = SimVehicle(1, "uav", initial_uav_state(0.0, 0.0, 8.0, 0.0), uav_params, limits,
                         (0.0, 0.0, 0.0, 0.0), "fleet/test/1/state")
    node = Physics([vehicle], dt_s=DT_S, substeps=1, fleet_id="test")
    node.step([ActuatorCommand(1, 0.0, (-10.0, 300.0, -300.0, 0.0))])
    assert node.vehicles[1].command == (0.0, 100.0, -100.0, 0.0)


def test_an_actuator_without_commands_goes_idle_after_the_timeout_and_back_on_the_next_command():
    """A USV driven at full surge, then left without commands: the physics holds the last command until
    actuator_timeout_s (0.5 s here) has passed since the last one, then applies the idle (initial) command;
    the next command is applied at once. One timeout is counted per silence."""
    from helpers import CASE1, ROOT

    from scenario.schema import load_scenario
    from sim.build import build_physics

    physics = build_physics(load_scenario(ROOT / CASE1), 0, "t")
    usv = next(v for v in physics.vehicles.values() if v.kind == "usv")
    physics.actuator_timeout_s = 0.5
    physics.step([ActuatorCommand(usv.sysid, 0.0, (100.0, 5.0))])
    applied = []
    for _ in range(80):
        physics.step([])
        applied.append(usv.command)
    dt = physics.dt_s
    held_ticks = sum(1 for c in applied if c == (100.0, 5.0))
    assert abs(held_ticks - (round(0.5 / dt) - 1)) <= 1 and all(c == (0.0, 0.0) for c in applied[held_ticks:])
    assert usv.actuator_timeouts == 1
    physics.step([ActuatorCommand(usv.sysid, physics.time_s, (20.0, 0.0))])
    assert usv.command == (20.0, 0.0) and not usv.timed_out
    for _ in range(60):
        physics.step([])
    assert usv.actuator_timeouts == 2 and physics.actuator_timeouts()[str(usv.sysid)] == 2
