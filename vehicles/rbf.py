"""Gaussian radial-basis-function features h_j(X) = exp(-||X - c_j||^2 / b^2).

Centres lie on a regular grid, ``centres_per_input`` per input over
[-span_k, span_k] (project choice: the paper gives no centres or widths).
Plain Python floats: a grid is a handful of centres (9 by default), where a
loop over floats beats array calls, and the vehicle processes need no
compiler (see docs/design.md, Speed).
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


class RbfFeatures:
    def __init__(self, centres_per_input: int, input_span: tuple[float, ...], width: float) -> None:
        axes = [_grid(centres_per_input, span) for span in input_span]
        self.centre_pairs: tuple[tuple[float, float], ...] = tuple((c0, c1) for c0, c1 in itertools.product(*axes))
        self.inv_width_sq = 1.0 / (width * width)

    @property
    def centres(self) -> np.ndarray:
        """The centres as an (n, 2) array (for inspection; the features use :attr:`centre_pairs`, and a vehicle
        process never loads numpy)."""
        import numpy as np

        return np.array(self.centre_pairs, dtype=np.float64)

    def __len__(self) -> int:
        return len(self.centre_pairs)

    def __call__(self, x: tuple[float, float]) -> list[float]:
        """h_j(X) for X = ``x``, in the order of the centres."""
        x0, x1 = x
        inv_width_sq = self.inv_width_sq
        exp = math.exp
        return [exp(-((x0 - c0) * (x0 - c0) + (x1 - c1) * (x1 - c1)) * inv_width_sq)
                for c0, c1 in self.centre_pairs]


def _grid(n: int, span: float) -> list[float]:
    if n == 1:
        return [0.0]
    return [-span + 2.0 * span * i / (n - 1) for i in range(n)]
