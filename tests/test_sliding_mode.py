"""vehicles.sliding_mode against the equations in its docstring (paper-digest section 6), computed here by hand.

For one axis, with e = v - v_c, s = c * integral(e) + e:

    kappa = l s + eta sgn(s) + G s / 2 + W.h(X) + c e - v_c'             (46)
    tau   = -s mu^2 kappa^2 / (|s mu kappa| + rho) / G                   (48)
    mu'   = gamma1 (|s kappa| - varsigma mu), projected on [mu_min, mu_max] (49)
    W'    = gamma3 (s h - k W)                                           (50, sigma modification)

one explicit Euler step of dt each; h(X) are the RBF features of X = (e, v).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from vehicles.rbf import RbfFeatures
from vehicles.sliding_mode import AdaptiveQuantizedSlidingMode, BaselineSlidingMode, SlidingModeGains, switching

GAINS = SlidingModeGains(c_per_s=2.0, l_per_s=3.0, eta_m_s2=0.5, boundary_layer_m_s=0.0, rho=0.1,
                         mu_varsigma=0.2, mu_gamma=2.0, mu_initial=1.0, mu_min=0.5, mu_max=1.5,
                         nn_gamma=5.0, nn_leakage=0.2)
FEATURES = RbfFeatures(2, (1.0, 2.0), 1.0)  # centres (+-1, +-2)


def gaussian(x: tuple[float, float]) -> list[float]:
    """h_j(X) written out for FEATURES' four centres and width 1."""
    return [math.exp(-((x[0] - a) ** 2 + (x[1] - b) ** 2)) for a, b in ((-1, -2), (-1, 2), (1, -2), (1, 2))]


def test_one_step_is_the_hand_computed_step_of_eqs_46_to_50():
    """A controller with an integral, a mu and weights of its own, one step of 0.01 s, every quantity by
    hand: tau, the new integral, mu and weights, and the disturbance estimate (with the weights before
    the step). Tolerance 1e-12: the same arithmetic in another order."""
    ctl = AdaptiveQuantizedSlidingMode(GAINS, FEATURES)
    ctl.integral_error, ctl.mu_hat = 0.1, 1.2
    w0 = [0.3, -0.2, 0.5, 0.1]
    ctl.weights[:] = w0
    v, vc, vc_dot, G, dt = 0.9, 0.5, 0.2, 0.04, 0.01
    tau = ctl.step(v, vc, vc_dot, G, dt)

    g = GAINS
    e = v - vc
    integral = 0.1 + e * dt
    s = g.c_per_s * integral + e
    h = gaussian((e, v))
    d_hat = sum(w * hj for w, hj in zip(w0, h))
    kappa = g.l_per_s * s + g.eta_m_s2 * 1.0 + 0.5 * G * s + d_hat + g.c_per_s * e - vc_dot
    mu = 1.2
    expected_tau = -s * mu ** 2 * kappa ** 2 / (abs(s * mu * kappa) + g.rho) / G
    expected_mu = mu + dt * g.mu_gamma * (abs(s * kappa) - g.mu_varsigma * mu)
    expected_w = [w + dt * g.nn_gamma * (s * hj - g.nn_leakage * w) for w, hj in zip(w0, h)]
    assert tau == pytest.approx(expected_tau, rel=1e-12)
    assert ctl.integral_error == pytest.approx(integral, rel=1e-12)
    assert ctl.mu_hat == pytest.approx(expected_mu, rel=1e-12) and g.mu_min < expected_mu < g.mu_max
    np.testing.assert_allclose(ctl.weights, expected_w, rtol=1e-12)
    assert ctl.disturbance_estimate == pytest.approx(d_hat, rel=1e-12)


def test_with_mu_one_and_no_rho_the_law_gives_the_designed_sliding_dynamics():
    """The closed form the law is built for: on v' = G tau (no unknown dynamics, W = 0, mu = 1, rho = 0,
    s and kappa of one sign) G tau = -kappa, so s' = c e + v' - v_c' = -(l + G/2) s - eta sgn(s), whatever
    v_c'. Checked on both signs of s and with the command moving; tolerance 1e-12 relative."""
    gains = dataclasses.replace(GAINS, rho=0.0, mu_initial=1.0)
    G = 0.5
    for v, vc, vc_dot in ((1.3, 0.2, 0.4), (-0.7, 0.5, -1.1), (0.05, 0.0, 0.0)):
        ctl = AdaptiveQuantizedSlidingMode(gains, FEATURES)
        tau = ctl.step(v, vc, vc_dot, G, 1e-3)
        e = v - vc
        s = gains.c_per_s * ctl.integral_error + e
        v_dot = G * tau
        s_dot = gains.c_per_s * e + v_dot - vc_dot
        assert s_dot == pytest.approx(-(gains.l_per_s + G / 2) * s - gains.eta_m_s2 * math.copysign(1.0, s),
                                      rel=1e-12)


def test_the_control_always_opposes_the_sliding_variable():
    """s G tau <= 0 for any state (the numerator of (48) is s times squares): over a grid of velocities,
    commands, command rates and weights."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        ctl = AdaptiveQuantizedSlidingMode(GAINS, FEATURES)
        ctl.weights[:] = rng.normal(0.0, 2.0, 4).tolist()
        ctl.integral_error = float(rng.normal(0.0, 0.5))
        v, vc, vc_dot = rng.normal(0.0, 2.0, 3)
        tau = ctl.step(v, vc, vc_dot, 0.04, 0.01)
        s = GAINS.c_per_s * ctl.integral_error + (v - vc)
        assert s * tau <= 0.0


def test_mu_stays_in_its_projection_bounds_and_held_integration_keeps_the_integral():
    """A large |s kappa| drives mu up to mu_max, none drives it towards 0, held at mu_min (projection of
    (49)); with integrate=False the integral of e does not move (conditional-integration anti-windup)."""
    ctl = AdaptiveQuantizedSlidingMode(GAINS, FEATURES)
    for _ in range(50):
        ctl.step(10.0, 0.0, 0.0, 0.04, 0.01)
    assert ctl.mu_hat == GAINS.mu_max
    rest = AdaptiveQuantizedSlidingMode(GAINS, FEATURES)
    for _ in range(2000):
        rest.step(0.0, 0.0, 0.0, 0.04, 0.01)  # s = 0: mu' = -gamma1 varsigma mu
    assert rest.mu_hat == GAINS.mu_min
    held = AdaptiveQuantizedSlidingMode(GAINS, FEATURES)
    held.step(1.0, 0.0, 0.0, 0.04, 0.01)
    before = held.integral_error
    held.step(2.0, 0.0, 0.0, 0.04, 0.01, integrate=False)
    assert held.integral_error == before == pytest.approx(0.01)


def test_switching_is_sgn_or_its_saturated_boundary_layer():
    assert [switching(s, 0.0) for s in (-2.0, 0.0, 3.0)] == [-1.0, 0.0, 1.0]
    assert [switching(s, 0.5) for s in (-2.0, -0.25, 0.0, 0.1, 0.5, 9.0)] == [-1.0, -0.5, 0.0, 0.2, 1.0, 1.0]


def test_the_baseline_is_a_first_order_sliding_mode_on_the_velocity_error():
    """s = e, tau = -(l s + eta sgn(s) - v_c') / G (its docstring), by hand; with a boundary layer the
    switching term is s / phi inside it."""
    base = BaselineSlidingMode(GAINS)
    G = 0.04
    tau = base.step(0.9, 0.5, 0.2, G, 0.01)
    assert tau == pytest.approx(-(3.0 * 0.4 + 0.5 * 1.0 - 0.2) / G, rel=1e-12)
    layered = BaselineSlidingMode(dataclasses.replace(GAINS, boundary_layer_m_s=0.8))
    assert layered.step(0.9, 0.5, 0.2, G, 0.01) == pytest.approx(-(3.0 * 0.4 + 0.5 * 0.5 - 0.2) / G, rel=1e-12)
    assert math.isnan(base.mu_hat) and base.disturbance_estimate == 0.0
