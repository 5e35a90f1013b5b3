"""Frame and angle helpers shared by the physics and the vehicles."""

from __future__ import annotations

import math

_TAU = 2.0 * math.pi


def wrap_angle_rad(angle_rad: float) -> float:
    """Wrap to [-pi, pi)."""
    wrapped = (angle_rad + math.pi) % _TAU
    if wrapped >= _TAU:
        wrapped = 0.0
    return wrapped - math.pi
