"""UAV altitude controller, eqs. (51)-(53).

e_p = z - z_d, e_v = z' - z_d', zeta = -k_zeta e_p, e_zeta = e_v - zeta,
u_z = G^-1 (-sigma e_zeta - e_zeta k11^ h'h/(2 s1^2) - e_zeta k12^/(2 s2^2)
            + z_d'' - k_zeta e_v) + g/G^
with the adaptive laws of (53) and G^ projected onto [G_lo, G_hi].

Project choices (the paper gives none of these): the known part of F_z, gravity,
is fed forward as g / G^ (leaving m g to adaptation alone leaves a steady
error); the leakage of G^ pulls towards the nominal 1/m instead of towards 0, so
the projection bound is not where the estimate rests; h(X) are Gaussian
features of X = (e_p, e_v).
"""

from __future__ import annotations

from dataclasses import dataclass

from vehicles.rbf import RbfFeatures


@dataclass(frozen=True, slots=True)
class AltitudeGains:
    k_zeta_per_s: float
    sigma_per_s: float
    l11: float
    k11: float
    varsigma1: float
    l12: float
    k12: float
    varsigma2: float
    iota13: float
    k13: float
    gain_bounds_per_kg: tuple[float, float]


class AdaptiveAltitudeController:
    def __init__(self, gains: AltitudeGains, features: RbfFeatures, nominal_mass_kg: float, gravity_m_s2: float) -> None:
        self.g = gains
        self.features = features
        self.gravity_m_s2 = gravity_m_s2
        self.nominal_gain_per_kg = 1.0 / nominal_mass_kg
        self.gain_hat_per_kg = self.nominal_gain_per_kg
        self.kappa11_hat = 0.0
        self.kappa12_hat = 0.0

    def step(self, z_m: float, vz_m_s: float, z_target_m: float, vz_target_m_s: float,
             az_target_m_s2: float, dt_s: float) -> float:
        """Vertical force u_z (N) for the current altitude state."""
        g = self.g
        e_p = z_m - z_target_m
        e_v = vz_m_s - vz_target_m_s
        e_zeta = e_v + g.k_zeta_per_s * e_p
        h = self.features((e_p, e_v))
        hth = sum(x * x for x in h)
        a1 = hth / (2.0 * g.varsigma1 ** 2)
        a2 = 1.0 / (2.0 * g.varsigma2 ** 2)
        accel = (
            -g.sigma_per_s * e_zeta
            - e_zeta * self.kappa11_hat * a1
            - e_zeta * self.kappa12_hat * a2
            + az_target_m_s2
            - g.k_zeta_per_s * e_v
            + self.gravity_m_s2
        )
        u_z = accel / self.gain_hat_per_kg
        ez2 = e_zeta * e_zeta
        self.kappa11_hat += dt_s * g.l11 * (-g.k11 * self.kappa11_hat + ez2 * a1)
        self.kappa12_hat += dt_s * g.l12 * (-g.k12 * self.kappa12_hat + ez2 * a2)
        lo, hi = g.gain_bounds_per_kg
        update = g.iota13 * (-g.k13 * (self.gain_hat_per_kg - self.nominal_gain_per_kg) + e_zeta * u_z)
        self.gain_hat_per_kg = min(hi, max(lo, self.gain_hat_per_kg + dt_s * update))
        return u_z
