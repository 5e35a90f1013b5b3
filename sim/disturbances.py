"""Pluggable disturbance models: callables t_s -> acceleration array (m/s^2), scenario frame.

Section 5's disturbances are sums of sinusoids; other models (currents, gusts,
waves) plug in by returning the same callables.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np


class Sinusoid:
    """a_k(t) = amplitude_k cos(frequency_k t + phase_k) on each axis k.

    A function of time only, shared by every vehicle of a kind, so it keeps the
    last few values: one RK4 step asks for three distinct times, each vehicle
    asks for the same ones.
    """

    def __init__(self, amplitude_m_s2: Sequence[float], frequency_rad_s: Sequence[float],
                 phase_rad: Sequence[float]) -> None:
        self.axes = tuple(zip(amplitude_m_s2, frequency_rad_s, phase_rad))
        self._cache: dict[float, np.ndarray] = {}

    def __call__(self, t_s: float) -> np.ndarray:
        value = self._cache.get(t_s)
        if value is None:
            if len(self._cache) > 8:
                self._cache.clear()
            value = np.array([a * math.cos(w * t_s + p) for a, w, p in self.axes])
            value.flags.writeable = False
            self._cache[t_s] = value
        return value


def zero(dims: int) -> Callable[[float], np.ndarray]:
    values = np.zeros(dims)
    values.flags.writeable = False

    def none(t_s: float) -> np.ndarray:
        return values

    return none


def sinusoid(amplitude: Sequence[float], frequency: Sequence[float], phase: Sequence[float]) -> Sinusoid:
    return Sinusoid(amplitude, frequency, phase)
