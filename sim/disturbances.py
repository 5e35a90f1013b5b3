"""Pluggable disturbance models: callables t_s -> acceleration (m/s^2), scenario frame.

Section 5's disturbances are sums of sinusoids; other models (currents, gusts,
waves) plug in by returning the same callables.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Sinusoid:
    """a_k(t) = amplitude_k cos(frequency_k t + phase_k) on each axis k."""

    amplitude_m_s2: tuple[float, ...]
    frequency_rad_s: tuple[float, ...]
    phase_rad: tuple[float, ...]

    def __call__(self, t_s: float) -> tuple[float, ...]:
        return tuple(
            a * math.cos(w * t_s + p) for a, w, p in zip(self.amplitude_m_s2, self.frequency_rad_s, self.phase_rad)
        )


def zero(dims: int) -> Callable[[float], tuple[float, ...]]:
    values = (0.0,) * dims

    def none(t_s: float) -> tuple[float, ...]:
        return values

    return none


def sinusoid(amplitude: Sequence[float], frequency: Sequence[float], phase: Sequence[float]) -> Sinusoid:
    return Sinusoid(tuple(amplitude), tuple(frequency), tuple(phase))
