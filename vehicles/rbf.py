"""Gaussian radial-basis-function features h_j(X) = exp(-||X - c_j||^2 / b^2).

Centres lie on a regular grid, ``centres_per_input`` per input over
[-span_k, span_k] (project choice: the paper gives no centres or widths).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numba import njit


class RbfFeatures:
    def __init__(self, centres_per_input: int, input_span: tuple[float, ...], width: float) -> None:
        axes = [_grid(centres_per_input, span) for span in input_span]
        self.centres = np.array(list(itertools.product(*axes)), dtype=np.float64)
        self.inv_width_sq = 1.0 / (width * width)

    def __len__(self) -> int:
        return len(self.centres)

    def __call__(self, x: tuple[float, float]) -> np.ndarray:
        out = np.empty(len(self.centres))
        gaussian_features(x[0], x[1], self.centres, self.inv_width_sq, out)
        return out


@njit(cache=True)
def gaussian_features(x0: float, x1: float, centres: np.ndarray, inv_width_sq: float, out: np.ndarray) -> None:
    """Write h_j(X) for X = (x0, x1) into ``out``."""
    for j in range(centres.shape[0]):
        d0 = x0 - centres[j, 0]
        d1 = x1 - centres[j, 1]
        out[j] = math.exp(-(d0 * d0 + d1 * d1) * inv_width_sq)


def _grid(n: int, span: float) -> list[float]:
    if n == 1:
        return [0.0]
    return [-span + 2.0 * span * i / (n - 1) for i in range(n)]
