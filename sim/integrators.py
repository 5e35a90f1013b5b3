"""Fixed-step integrators over tuples of floats (separate from the models)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, TypeVar

S = TypeVar("S", bound=tuple)

Derivative = Callable[[float, Sequence[float], Sequence[float], Any], list[float]]


def rk4_step(f: Derivative, t_s: float, x: S, u: Sequence[float], params: Any, dt_s: float) -> S:
    """One classical Runge-Kutta step; ``u`` is held over the step (zero-order hold)."""
    h2 = 0.5 * dt_s
    k1 = f(t_s, x, u, params)
    k2 = f(t_s + h2, [a + h2 * b for a, b in zip(x, k1)], u, params)
    k3 = f(t_s + h2, [a + h2 * b for a, b in zip(x, k2)], u, params)
    k4 = f(t_s + dt_s, [a + dt_s * b for a, b in zip(x, k3)], u, params)
    h6 = dt_s / 6.0
    values = [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
    make = getattr(x, "_make", None)
    return make(values) if make is not None else tuple(values)  # type: ignore[return-value]


def integrate(f: Derivative, t0_s: float, x0: S, u: Sequence[float], params: Any, dt_s: float, steps: int) -> S:
    """``steps`` RK4 steps of ``dt_s`` from ``(t0_s, x0)`` with ``u`` held."""
    x = x0
    for k in range(steps):
        x = rk4_step(f, t0_s + k * dt_s, x, u, params, dt_s)
    return x
