"""Extended state observer, eq. (30), one per horizontal axis.

With z~ = z^ - z:  z^' = d_i U_i - a_i0 pL' + rho^ - k1 z~,  rho^' = -k2 z~.
rho^ estimates the neighbours' velocity terms, so an agent needs only their
positions. Discretised with forward Euler at the control period.
"""

from __future__ import annotations


class ExtendedStateObserver:
    """Two-axis ESO with explicit state ``z_hat`` and ``rho_hat``."""

    def __init__(self, k1_per_s: float, k2_per_s2: float) -> None:
        self.k1_per_s = k1_per_s
        self.k2_per_s2 = k2_per_s2
        self.z_hat = [0.0, 0.0]
        self.rho_hat = [0.0, 0.0]
        self.initialised = False

    def reset(self, z: tuple[float, float]) -> None:
        self.z_hat = [z[0], z[1]]
        self.rho_hat = [0.0, 0.0]
        self.initialised = True

    def step(self, z: tuple[float, float], drive: tuple[float, float], dt_s: float) -> tuple[float, float]:
        """Advance by ``dt_s``; ``drive`` = d_i [U_i, V_i] - a_i0 pL'. Returns rho_hat."""
        if not self.initialised:
            self.reset(z)
        for axis in (0, 1):
            err = self.z_hat[axis] - z[axis]
            self.z_hat[axis] += dt_s * (drive[axis] + self.rho_hat[axis] - self.k1_per_s * err)
            self.rho_hat[axis] -= dt_s * self.k2_per_s2 * err
        return self.rho_hat[0], self.rho_hat[1]
