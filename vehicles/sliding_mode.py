"""Velocity-level controllers for one axis: the paper's adaptive RBF sliding mode
with input quantization (eqs. 39-50) and a conventional baseline.

Both see the plant as  v' = F + G Q(tau) + Gamma  with G the nominal input gain
(1/kg) and track a filtered guidance command (v_c, v_c').
"""

from __future__ import annotations

import dataclasses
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

    def as_floats(self) -> tuple[float, ...]:
        """The gains as floats, in declaration order (what a step unpacks)."""
        return tuple(float(v) for v in dataclasses.astuple(self))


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
    Plain Python floats: a step takes about 4.5 us interpreted, 0.9 us compiled (comms/native.py;
    docs/design.md, Speed, says why).
    """

    def __init__(self, gains: SlidingModeGains, features: RbfFeatures) -> None:
        self.features = features
        self.set_gains(gains)
        self.integral_error = 0.0
        self.mu_hat = gains.mu_initial
        self.disturbance_estimate = 0.0
        self.weights = [0.0] * len(features)

    def set_gains(self, gains: SlidingModeGains) -> None:
        """New gains from the next step on; the integral, mu^ and the RBF weights are kept."""
        self.g = gains
        self._unpacked = gains.as_floats()

    def step(self, velocity: float, command: float, command_rate: float, input_gain: float, dt_s: float,
             integrate: bool = True) -> float:
        """One step of eqs. (39), (46), (48)-(50): tau; the integral, mu^ and the weights move on.

        ``integrate`` False holds the integral of the sliding surface (anti-windup
        while the actuators are saturated: conditional integration)."""
        (c, l_gain, eta, boundary_layer, rho, varsigma, mu_gamma, _mu_initial, mu_min, mu_max,
         nn_gamma, nn_leakage) = self._unpacked
        e = velocity - command
        integral = self.integral_error + (e * dt_s if integrate else 0.0)
        self.integral_error = integral
        s = c * integral + e
        h = self.features((e, velocity))
        rate = dt_s * nn_gamma
        decay = 1.0 - rate * nn_leakage
        step = rate * s
        weights = self.weights
        d_hat = 0.0
        for j, hj in enumerate(h):
            wj = weights[j]
            d_hat += wj * hj
            weights[j] = decay * wj + step * hj
        self.disturbance_estimate = d_hat
        kappa = l_gain * s + eta * switching(s, boundary_layer) + 0.5 * input_gain * s + d_hat + c * e - command_rate
        mu = self.mu_hat
        smk = s * mu * kappa
        tau = -(s * mu * mu * kappa * kappa) / (abs(smk) + rho) / input_gain
        mu += dt_s * mu_gamma * (abs(s * kappa) - varsigma * mu)
        self.mu_hat = min(mu_max, max(mu_min, mu))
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

    def set_gains(self, gains: SlidingModeGains) -> None:
        self.g = gains

    def step(self, velocity: float, command: float, command_rate: float, input_gain: float, dt_s: float,
             integrate: bool = True) -> float:
        g = self.g
        s = velocity - command
        kappa = g.l_per_s * s + g.eta_m_s2 * switching(s, g.boundary_layer_m_s) - command_rate
        return -kappa / input_gain
