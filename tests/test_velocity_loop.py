"""vehicles.velocity_loop: the command filter feeding one sliding-mode controller per axis, checked by hand."""

from __future__ import annotations

import pytest

from vehicles.rbf import RbfFeatures
from vehicles.sliding_mode import SlidingModeGains
from vehicles.velocity_loop import VelocityLoop

GAINS = SlidingModeGains(c_per_s=2.0, l_per_s=3.0, eta_m_s2=0.5, boundary_layer_m_s=0.0, rho=0.1,
                         mu_varsigma=0.2, mu_gamma=2.0, mu_initial=1.0, mu_min=0.5, mu_max=1.5,
                         nn_gamma=5.0, nn_leakage=0.2)
FEATURES = RbfFeatures(2, (1.0, 2.0), 1.0)
TAU_S, DT_S, G = 0.05, 0.01, 0.04


def test_the_baseline_loop_tracks_the_filtered_command_with_the_filters_rate():
    """Second step after a command jump from (0, 0) to (1, -2): the filtered command is alpha u (alpha =
    dt / T = 0.2), its rate (u - alpha u) / T, and each axis's force -(l e + eta sgn(e) - rate) / G with
    e = v - alpha u, all by hand (1e-12)."""
    loop = VelocityLoop("baseline", GAINS, FEATURES, TAU_S)
    loop.step((0.0, 0.0), (0.0, 0.0), G, DT_S)
    velocity, u = (0.3, -0.1), (1.0, -2.0)
    fx, fy = loop.step(velocity, u, G, DT_S)
    alpha = DT_S / TAU_S
    expected = []
    for v, ui in zip(velocity, u):
        ref, rate = alpha * ui, (ui - alpha * ui) / TAU_S
        e = v - ref
        expected.append(-(GAINS.l_per_s * e + GAINS.eta_m_s2 * (1.0 if e > 0 else -1.0) - rate) / G)
    assert (fx, fy) == pytest.approx(tuple(expected), rel=1e-12)
    assert loop.reference == pytest.approx((alpha * u[0], alpha * u[1]), rel=1e-12)


def test_the_axes_are_independent():
    """Changing only y's velocity leaves x's force as it was (two separate controllers)."""
    a, b = (VelocityLoop("proposed", GAINS, FEATURES, TAU_S) for _ in range(2))
    fa = a.step((0.4, 0.0), (1.0, 1.0), G, DT_S)
    fb = b.step((0.4, 2.0), (1.0, 1.0), G, DT_S)
    assert fa[0] == fb[0] and fa[1] != fb[1]


def test_while_saturated_the_integrals_hold_and_a_reset_starts_the_axes_afresh():
    """saturated = True: both axes' integrals of e stay; reset(): integral 0, mu back to mu_initial, weights 0."""
    loop = VelocityLoop("proposed", GAINS, FEATURES, TAU_S)
    loop.step((0.5, -0.5), (0.0, 0.0), G, DT_S)
    held = [ax.integral_error for ax in loop.axes]
    loop.saturated = True
    loop.step((1.5, -1.5), (0.0, 0.0), G, DT_S)
    assert [ax.integral_error for ax in loop.axes] == held and held[0] != 0.0
    loop.reset()
    for ax in loop.axes:
        assert ax.integral_error == 0.0 and ax.mu_hat == GAINS.mu_initial and not any(ax.weights)


def test_an_unknown_controller_is_refused_naming_the_known_ones():
    with pytest.raises(ValueError, match="unknown controller 'pid'; expected one of proposed, baseline"):
        VelocityLoop("pid", GAINS, FEATURES, TAU_S)
