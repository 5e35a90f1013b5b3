"""The extended state observer of eq. (30) (vehicles/observer.py).

The observer is fed samples of a signal z(t) whose derivative is a known
``drive`` plus an unknown rho(t); rho_hat must recover rho. With
ztilde = z_hat - z and rtilde = rho_hat - rho the continuous error dynamics are
ztilde' = rtilde - k1 ztilde, rtilde' = -k2 ztilde - rho', so

    rho_hat = H(s) rho,   H(s) = k2 / (s^2 + k1 s + k2)
    ztilde  = -s rho / (s^2 + k1 s + k2)

and the tolerances below come from these transfer functions.
"""

from __future__ import annotations

import cmath
import math

import pytest

from vehicles.observer import ExtendedStateObserver

# The ESO gains of case1.toml's gain sets at the time of writing (a double pole
# at -5 /s). Fixed here: the test is about the observer, not the scenario.
K1_PER_S = 10.0
K2_PER_S2 = 25.0
DT_S = 0.01  # the control period of case1 (100 Hz)


def _run(z_of_t, drive_of_t, t_end_s: float):
    """Step the observer from t = 0; yield (t_{k+1}, rho_hat, z_hat) after each step."""
    obs = ExtendedStateObserver(K1_PER_S, K2_PER_S2)
    steps = round(t_end_s / DT_S)
    for k in range(steps):
        t = k * DT_S
        rho_hat = obs.step(z_of_t(t), drive_of_t(t), DT_S)
        yield t + DT_S, rho_hat, tuple(obs.z_hat)


def test_rho_hat_converges_to_a_constant_unknown_term():
    """With rho constant, rho_hat -> rho and z_hat -> z once the transient (poles at -5 /s) is over."""
    rho = (0.8, -1.2)
    drive = (0.5, -0.3)

    def z(t):
        return (2.0 + (drive[0] + rho[0]) * t, -1.0 + (drive[1] + rho[1]) * t)

    checked = 0
    for t, rho_hat, z_hat in _run(z, lambda t: drive, 8.0):
        if t < 5.0:
            continue
        checked += 1
        # z is linear, so forward Euler is exact on it and the error obeys the
        # discrete double pole 0.95 per step: after 500 steps the initial error
        # of 1.2 has shrunk to ~500 * 0.95^500 * 1.2 < 1e-8. 1e-6 is safe.
        assert rho_hat == pytest.approx(rho, abs=1e-6), f"t = {t}"
        assert z_hat == pytest.approx(z(t), abs=1e-6), f"t = {t}"
    assert checked > 100


def test_rho_hat_tracks_a_slow_sinusoidal_unknown_term():
    """With rho a slow sinusoid, rho_hat follows it with the lag and error the ESO's H(s) predicts."""
    amp, w, bias = (0.6, 0.4), 0.3, (0.2, -0.5)

    def rho(t):
        return (bias[0] + amp[0] * math.sin(w * t), bias[1] + amp[1] * math.cos(w * t))

    def drive(t):
        return (0.3 * math.cos(0.5 * t), -0.4)

    def z(t):
        """Integral of drive + rho from z(0) = (1, 2)."""
        return (1.0 + 0.6 * math.sin(0.5 * t) + bias[0] * t + amp[0] * (1.0 - math.cos(w * t)) / w,
                2.0 - 0.4 * t + bias[1] * t + amp[1] * math.sin(w * t) / w)

    s = 1j * w
    h_rho = K2_PER_S2 / (s * s + K1_PER_S * s + K2_PER_S2)
    h_z = -s / (s * s + K1_PER_S * s + K2_PER_S2)
    # Continuous-time steady-state amplitudes: |1 - H| A ~ 0.12 A for rho_hat - rho,
    # |s / (s^2 + k1 s + k2)| A ~ 0.012 A for z_hat - z.
    rho_error_bound = [abs(1.0 - h_rho) * a for a in amp]
    z_error_bound = [abs(h_z) * a for a in amp]
    # Forward Euler at dt adds a bias of about dt/2 * z'' (z'' <= 0.15 + A w ~ 0.33 here):
    # ~2e-3. 5e-3 covers it with margin and is still well below the lag error.
    discretisation = 5e-3

    worst = [0.0, 0.0]
    for t, rho_hat, z_hat in _run(z, drive, 40.0):
        if t < 5.0:  # transient: (1 + 5 t) e^{-5 t} < 1e-9 by then
            continue
        truth = rho(t)
        predicted = (bias[0] + (amp[0] * h_rho * cmath.exp(1j * w * t)).imag,
                     bias[1] + (amp[1] * h_rho * cmath.exp(1j * w * t)).real)
        zt = z(t)
        for axis in (0, 1):
            # Tracks rho within the ESO's own steady-state lag error...
            assert abs(rho_hat[axis] - truth[axis]) <= rho_error_bound[axis] + discretisation, f"t = {t}"
            # ...and that error is the predicted one, not an accident.
            assert abs(rho_hat[axis] - predicted[axis]) <= discretisation, f"t = {t}"
            assert abs(z_hat[axis] - zt[axis]) <= z_error_bound[axis] + discretisation, f"t = {t}"
            worst[axis] = max(worst[axis], abs(rho_hat[axis] - truth[axis]))
    # Sanity: with the slow sinusoid the estimate is good to ~10 % of its amplitude.
    assert worst[0] < 0.15 * amp[0] and worst[1] < 0.15 * amp[1]


def test_observer_starts_from_the_first_sample():
    """The first step initialises z_hat at the first measurement, with rho_hat = 0."""
    obs = ExtendedStateObserver(K1_PER_S, K2_PER_S2)
    rho_hat = obs.step((3.0, -4.0), (1.0, 2.0), DT_S)
    assert rho_hat == (0.0, 0.0)  # rho_hat only moves once z_hat and z disagree
    # One Euler step of z_hat' = drive from z_hat = z: exact up to rounding.
    assert obs.z_hat == pytest.approx([3.0 + DT_S * 1.0, -4.0 + DT_S * 2.0], abs=1e-15)
