"""Gaussian radial-basis-function features h_j(X) = exp(-||X - c_j||^2 / b^2).

Centres lie on a regular grid, ``centres_per_input`` per input over
[-span_k, span_k] (project choice: the paper gives no centres or widths).
"""

from __future__ import annotations

import itertools
import math


class RbfFeatures:
    def __init__(self, centres_per_input: int, input_span: tuple[float, ...], width: float) -> None:
        axes = [_grid(centres_per_input, span) for span in input_span]
        self.centres = [tuple(c) for c in itertools.product(*axes)]
        self.inv_width_sq = 1.0 / (width * width)

    def __len__(self) -> int:
        return len(self.centres)

    def __call__(self, x: tuple[float, float]) -> list[float]:
        x0, x1 = x
        k = self.inv_width_sq
        return [math.exp(-((x0 - c0) ** 2 + (x1 - c1) ** 2) * k) for c0, c1 in self.centres]


def _grid(n: int, span: float) -> list[float]:
    if n == 1:
        return [0.0]
    return [-span + 2.0 * span * i / (n - 1) for i in range(n)]
