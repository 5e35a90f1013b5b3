"""Uniform quantizer (eq. 21) and the linear time-varying model of eq. (38)."""

from __future__ import annotations

import math
from collections.abc import Sequence


def quantize(value: float, step: float) -> float:
    """Q(tau) = k round(tau / k), rounding half away from zero (symmetric in sign)."""
    if step <= 0.0:
        return value
    n = math.floor(abs(value) / step + 0.5)
    return math.copysign(n * step, value) if n else 0.0


def quantize_all(values: Sequence[float], steps: Sequence[float]) -> tuple[float, ...]:
    """Quantize each value with its own step; a step of 0 passes the value through."""
    return tuple([quantize(v, k) for v, k in zip(values, steps)])


def linear_model(tau: float, quantized: float, threshold: float) -> tuple[float, float]:
    """(q1, q2) with Q(tau) = q1 tau + q2 (eq. 38).

    q1 = Q(tau)/tau, q2 = 0 when |tau| >= threshold; q1 = 1, q2 = Q(tau) - tau
    otherwise. For a threshold of at least one step, q1 > 0 and |q2| <= step/2.
    """
    if abs(tau) >= threshold:
        return quantized / tau, 0.0
    return 1.0, quantized - tau
