"""Velocity-level controllers for one axis: the paper's adaptive RBF sliding mode
with input quantization (eqs. 39-50) and a conventional baseline.

Both see the plant as  v' = F + G Q(tau) + Gamma  with G the nominal input gain
(1/kg) and track a filtered guidance command (v_c, v_c').
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vehicles.rbf import RbfFeatures


@dataclass(frozen=True, slots=True)
class SlidingModeGains:
    c_per_s: float
    l_per_s: float
    eta_m_s2: float
    boundary_layer_m_s: float
    rho: float
    mu_varsigma: float
    mu_gamma: float
    mu_initial: float
    mu_min: float
    mu_max: float
    nn_gamma: float
    nn_leakage: float


def switching(s: float, boundary_layer: float) -> float:
    """sgn(s), or its saturated boundary-layer version when ``boundary_layer`` > 0."""
    if boundary_layer > 0.0:
        x = s / boundary_layer
        return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)
    return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)


class AdaptiveQuantizedSlidingMode:
    """Eqs. (39), (46), (48)-(50) for one axis.

    The absolute values in (48)-(49) are restored from the cited literature:
    tau = -G^-1 s mu^2 kappa^2 / (|s mu kappa| + rho), mu' = gamma1 |s kappa| -
    gamma1 varsigma mu; mu is kept in [mu_min, mu_max] by projection. The RBF
    weights follow W' = gamma3 (s h - k W) (sigma modification with leakage k).
    """

    def __init__(self, gains: SlidingModeGains, features: RbfFeatures) -> None:
        self.g = gains
        self.features = features
        self.integral_error = 0.0
        self.mu_hat = gains.mu_initial
        self.weights = [0.0] * len(features)
        self.disturbance_estimate = 0.0

    def step(self, velocity: float, command: float, command_rate: float, input_gain: float, dt_s: float) -> float:
        g = self.g
        e = velocity - command
        self.integral_error += e * dt_s
        s = g.c_per_s * self.integral_error + e
        h = self.features((e, velocity))
        w = self.weights
        rate = dt_s * g.nn_gamma
        decay = 1.0 - rate * g.nn_leakage
        step = rate * s
        d_hat = 0.0
        for j, hj in enumerate(h):
            wj = w[j]
            d_hat += wj * hj
            w[j] = decay * wj + step * hj
        self.disturbance_estimate = d_hat
        kappa = (
            g.l_per_s * s
            + g.eta_m_s2 * switching(s, g.boundary_layer_m_s)
            + 0.5 * input_gain * s
            + d_hat
            + g.c_per_s * e
            - command_rate
        )
        mu = self.mu_hat
        smk = s * mu * kappa
        tau = -(s * mu * mu * kappa * kappa) / (abs(smk) + g.rho) / input_gain
        mu += dt_s * g.mu_gamma * (abs(s * kappa) - g.mu_varsigma * mu)
        self.mu_hat = min(g.mu_max, max(g.mu_min, mu))
        return tau


class BaselineSlidingMode:
    """Comparison controller (project choice for the paper's unnamed ref. [59]):
    a conventional first-order sliding mode on the velocity error, s = e, with
    the same l, eta and boundary layer; no integral surface, no RBF estimate, no
    mu adaptation, and no account of quantization (Q(tau) - tau is left to the
    robustness term)."""

    def __init__(self, gains: SlidingModeGains) -> None:
        self.g = gains
        self.disturbance_estimate = 0.0
        self.mu_hat = math.nan

    def step(self, velocity: float, command: float, command_rate: float, input_gain: float, dt_s: float) -> float:
        g = self.g
        s = velocity - command
        kappa = g.l_per_s * s + g.eta_m_s2 * switching(s, g.boundary_layer_m_s) - command_rate
        return -kappa / input_gain
