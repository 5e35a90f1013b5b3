"""Fixed-step integrators, separate from the models (compiled with numba).

A model is ``f(t_s, x, u, w, p) -> x'`` with state ``x``, actuator input
``u``, exogenous disturbance ``w`` and packed parameters ``p``, all float64
arrays; ``f`` must itself be a numba function. Over a step the actuator input
is held (zero-order hold) and the disturbance is taken at the start, middle and
end of the step, where RK4 evaluates the model.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def rk4_step(f, t_s: float, x: np.ndarray, u: np.ndarray, w_start: np.ndarray, w_mid: np.ndarray,
             w_end: np.ndarray, p: np.ndarray, dt_s: float) -> np.ndarray:
    """One classical Runge-Kutta step of ``dt_s``."""
    h2 = 0.5 * dt_s
    k1 = f(t_s, x, u, w_start, p)
    k2 = f(t_s + h2, x + h2 * k1, u, w_mid, p)
    k3 = f(t_s + h2, x + h2 * k2, u, w_mid, p)
    k4 = f(t_s + dt_s, x + dt_s * k3, u, w_end, p)
    return x + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@njit(cache=True, inline="always")
def rk4_step_rows(f, t_s: float, states: np.ndarray, commands: np.ndarray, w_start: np.ndarray,
                  w_mid: np.ndarray, w_end: np.ndarray, p: np.ndarray, dt_s: float) -> None:
    """:func:`rk4_step` of every row of ``states`` (one vehicle each, stepped in place) with its row of
    ``commands``, under one disturbance and one set of parameters: one call for a fleet's vehicles of a kind."""
    for i in range(states.shape[0]):
        states[i] = rk4_step(f, t_s, states[i], commands[i], w_start, w_mid, w_end, p, dt_s)


@njit  # not cached: each caller's model is a new function type, so every process added an entry to the cache
def integrate(f, t0_s: float, x0: np.ndarray, u: np.ndarray, w: np.ndarray, p: np.ndarray, dt_s: float,
              steps: int) -> np.ndarray:
    """``steps`` RK4 steps of ``dt_s`` from ``(t0_s, x0)`` with constant ``u`` and ``w``."""
    x = x0.copy()
    for k in range(steps):
        x = rk4_step(f, t0_s + k * dt_s, x, u, w, w, w, p, dt_s)
    return x
