"""Collision and obstacle potential field, eqs. (23)-(26) and (34).

phi(d) = (min{0, (d^2 - R_hi^2) / (d^2 - R_lo^2)})^2 between a vessel and a
neighbour (R_lo, R_hi) or an obstacle (R_olo, R_ohi). Its gradient w.r.t. p_i is
4 (R_hi^2 - R_lo^2)(d^2 - R_hi^2) / (d^2 - R_lo^2)^3 (p_i - p_j) inside the ring
and zero outside R_hi.

The paper's formula is singular at d = R_lo and, read literally, vanishes again
inside R_lo. The project evaluates the gradient no closer than
R_lo + barrier_margin_m (a saturated barrier, pointing away), so a vessel pushed
inside still gets the strongest repulsion instead of none.
"""

from __future__ import annotations

import math


def potential(distance_m: float, lower_m: float, upper_m: float) -> float:
    """phi(d); +inf at or inside the lower radius."""
    if distance_m >= upper_m:
        return 0.0
    d2 = distance_m * distance_m
    if distance_m <= lower_m:
        return math.inf
    ratio = (d2 - upper_m * upper_m) / (d2 - lower_m * lower_m)
    return ratio * ratio


def gradient(
    dx_m: float, dy_m: float, lower_m: float, upper_m: float, barrier_margin_m: float
) -> tuple[float, float]:
    """d phi / d p_i for p_i - p_j = (dx_m, dy_m)."""
    d2 = dx_m * dx_m + dy_m * dy_m
    hi2 = upper_m * upper_m
    if d2 >= hi2:
        return (0.0, 0.0)
    floor_m = lower_m + barrier_margin_m
    if d2 < floor_m * floor_m:
        d = math.sqrt(d2)
        if d == 0.0:
            dx_m, dy_m, d = 1.0, 0.0, 1.0
        scale = floor_m / d
        dx_m, dy_m, d2 = dx_m * scale, dy_m * scale, floor_m * floor_m
    lo2 = lower_m * lower_m
    den = d2 - lo2
    k = 4.0 * (hi2 - lo2) * (d2 - hi2) / (den * den * den)
    return (k * dx_m, k * dy_m)


def field_sum(
    x_m: float,
    y_m: float,
    others: list[tuple[float, float]],
    lower_m: float,
    upper_m: float,
    barrier_margin_m: float,
) -> tuple[float, float]:
    """Sum of gradients from every point in ``others`` (z_if of eq. 34, one kind)."""
    gx = gy = 0.0
    for ox, oy in others:
        ax, ay = gradient(x_m - ox, y_m - oy, lower_m, upper_m, barrier_margin_m)
        gx += ax
        gy += ay
    return gx, gy
