"""The collision/obstacle potential field, eqs. (23)-(26) (vehicles/potential_field.py).

Sign convention: ``gradient`` is d phi / d p_i. phi grows as the bodies close
in, so the gradient itself points *towards* the other body; the guidance law
(35) commands -K q / Pi with q = z + gradient, so the motion it produces is
along -gradient, which must point *away* from the other body.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicles.potential_field import field_sum, gradient, potential

# Section 5 of the paper: (R_lo, R_hi) between vessels, (R_olo, R_ohi) to obstacles.
PAPER_RADII = [(4.0, 8.0), (3.0, 5.0)]
RADII_IDS = ["vessels-4-8", "obstacles-3-5"]
MARGIN_M = 0.05  # case1.toml avoidance.barrier_margin_m
FD_STEP_M = 1e-6


def _phi_at(x: float, y: float, lower: float, upper: float) -> float:
    return potential(math.hypot(x, y), lower, upper)


def _ring_points(lower: float, upper: float, n: int, seed: int) -> list[tuple[float, float]]:
    """Random offsets p_i - p_j with lower + 0.1 < d < upper (clear of the barrier margin)."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(lower + 0.1, upper, size=n)
    angle = rng.uniform(-math.pi, math.pi, size=n)
    return [(float(r * math.cos(a)), float(r * math.sin(a))) for r, a in zip(d, angle)]


@pytest.mark.parametrize(("lower", "upper"), PAPER_RADII, ids=RADII_IDS)
def test_gradient_matches_finite_difference_of_potential(lower, upper):
    """Inside the ring the analytic gradient equals a central difference of phi."""
    for dx, dy in _ring_points(lower, upper, 400, seed=int(10 * lower)):
        gx, gy = gradient(dx, dy, lower, upper, MARGIN_M)
        h = FD_STEP_M
        fd_x = (_phi_at(dx + h, dy, lower, upper) - _phi_at(dx - h, dy, lower, upper)) / (2 * h)
        fd_y = (_phi_at(dx, dy + h, lower, upper) - _phi_at(dx, dy - h, lower, upper)) / (2 * h)
        scale = math.hypot(gx, gy)
        # Central difference: truncation h^2 phi'''/6 and roundoff eps phi / h.
        # At d = R_lo + 0.1 (worst case) phi ~ 600 and |grad| ~ 1e4, so roundoff
        # is ~1e-7 absolute and truncation ~1e-8 relative. rel 1e-6 of |grad|
        # plus 1e-6 absolute (for the vanishing gradient near R_hi) covers both.
        tol = 1e-6 * scale + 1e-6
        assert abs(gx - fd_x) <= tol and abs(gy - fd_y) <= tol, (
            f"at ({dx}, {dy}), d = {math.hypot(dx, dy)}: analytic ({gx}, {gy}) vs FD ({fd_x}, {fd_y})")


@pytest.mark.parametrize(("lower", "upper"), PAPER_RADII, ids=RADII_IDS)
def test_gradient_is_exactly_zero_at_and_beyond_upper_radius(lower, upper):
    """Beyond R_hi the field is off: gradient (0, 0) and potential 0, exactly."""
    # 1 + 1e-12 keeps the offset outside R_hi despite cos/sin rounding (~1e-16 relative).
    for d in (upper * (1 + 1e-12), upper + 1e-6, upper + 0.5, 2 * upper, 1e6):
        for angle in np.linspace(-math.pi, math.pi, 13):
            dx, dy = d * math.cos(angle), d * math.sin(angle)
            assert gradient(dx, dy, lower, upper, MARGIN_M) == (0.0, 0.0), f"d = {d}, angle = {angle}"
            assert potential(math.hypot(dx, dy), lower, upper) == 0.0
    # Exactly at R_hi on the axes (no rounding in d): zero too.
    for dx, dy in ((upper, 0.0), (0.0, -upper), (-upper, 0.0)):
        assert gradient(dx, dy, lower, upper, MARGIN_M) == (0.0, 0.0)
        assert potential(upper, lower, upper) == 0.0


@pytest.mark.parametrize(("lower", "upper"), PAPER_RADII, ids=RADII_IDS)
def test_gradient_is_continuous_at_upper_radius(lower, upper):
    """Just inside R_hi the gradient is already vanishingly small (phi is C1 there)."""
    # For d = R_hi - delta, |grad| = 4 (R_hi^2 - R_lo^2) |d^2 - R_hi^2| d / (d^2 - R_lo^2)^3
    # ~ 8 R_hi^2 delta / (R_hi^2 - R_lo^2)^2 < 1e-9 at delta = 1e-9 for both radius
    # pairs; 1e-7 leaves room for rounding in d^2 - R_hi^2.
    for angle in np.linspace(-math.pi, math.pi, 13):
        d = upper - 1e-9
        gx, gy = gradient(d * math.cos(angle), d * math.sin(angle), lower, upper, MARGIN_M)
        assert math.hypot(gx, gy) < 1e-7


@pytest.mark.parametrize(("lower", "upper"), PAPER_RADII, ids=RADII_IDS)
def test_descent_direction_points_away_from_the_other_body(lower, upper):
    """Inside the ring -gradient is a non-zero positive multiple of p_i - p_j (radial repulsion)."""
    for dx, dy in _ring_points(lower, upper - 1e-3, 200, seed=7):
        gx, gy = gradient(dx, dy, lower, upper, MARGIN_M)
        d = math.hypot(dx, dy)
        push = -(gx * dx + gy * dy) / d  # component of -gradient along p_i - p_j
        cross = (gx * dy - gy * dx) / d  # component across it
        assert push > 0.0
        # Purely radial: the cross component is rounding only (relative 1e-12).
        assert abs(cross) <= 1e-12 * push


@pytest.mark.parametrize(("lower", "upper"), PAPER_RADII, ids=RADII_IDS)
def test_barrier_margin_still_repels_at_and_inside_lower_radius(lower, upper):
    """At d <= R_lo (and even d = 0) the saturated barrier pushes away with the strongest force."""
    floor = gradient(lower + MARGIN_M, 0.0, lower, upper, MARGIN_M)
    strongest = math.hypot(*floor)
    assert strongest > 0.0
    for d in (lower + MARGIN_M / 2, lower, lower - 1e-9, 0.5 * lower, 1e-3):
        for angle in (0.0, 0.4, math.pi / 2, -2.5, math.pi):
            dx, dy = d * math.cos(angle), d * math.sin(angle)
            gx, gy = gradient(dx, dy, lower, upper, MARGIN_M)
            assert all(math.isfinite(g) for g in (gx, gy)), f"d = {d}"
            push = -(gx * dx + gy * dy) / math.hypot(dx, dy)
            assert push > 0.0, f"d = {d}, angle = {angle}: gradient ({gx}, {gy})"
            # Saturated: the magnitude equals the value at R_lo + margin
            # (same formula evaluated at the same radius; rel 1e-9 for rounding
            # of the rescaled offset).
            assert math.hypot(gx, gy) == pytest.approx(strongest, rel=1e-9)
    # Coincident bodies: a finite, non-zero push in some direction.
    gx, gy = gradient(0.0, 0.0, lower, upper, MARGIN_M)
    assert math.isfinite(gx) and math.isfinite(gy) and math.hypot(gx, gy) > 0.0


@pytest.mark.parametrize(("lower", "upper"), PAPER_RADII, ids=RADII_IDS)
def test_repulsion_grows_as_the_bodies_close_in(lower, upper):
    """|gradient| is non-increasing in d over the whole ring (no dip before the barrier)."""
    distances = np.linspace(0.0, upper + 1.0, 2001)[1:]
    magnitudes = [math.hypot(*gradient(float(d), 0.0, lower, upper, MARGIN_M)) for d in distances]
    # Exact comparison with 1e-9 relative slack for rounding on the saturated plateau.
    for i in range(len(magnitudes) - 1):
        assert magnitudes[i + 1] <= magnitudes[i] * (1 + 1e-9), f"d = {distances[i + 1]}"


def test_field_sum_adds_the_gradients_of_every_body():
    """field_sum is the sum of gradient() over the listed bodies (eq. 34, one kind)."""
    me = (1.0, 2.0)
    others = [(4.0, 5.0), (-2.0, 1.0), (30.0, 30.0), (1.0, -3.5)]
    gx, gy = field_sum(me[0], me[1], others, 3.0, 5.0, MARGIN_M)
    parts = [gradient(me[0] - ox, me[1] - oy, 3.0, 5.0, MARGIN_M) for ox, oy in others]
    # Same additions in the same order: rel 1e-12 only for rounding.
    assert gx == pytest.approx(sum(p[0] for p in parts), rel=1e-12)
    assert gy == pytest.approx(sum(p[1] for p in parts), rel=1e-12)
