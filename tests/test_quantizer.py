"""The uniform quantizer of eq. (21) and its linear model of eq. (38) (comms/quantizer.py)."""

from __future__ import annotations

import math
import sys

from hypothesis import example, given, settings
from hypothesis import strategies as st

from comms.quantizer import linear_model, quantize, quantize_all

EPS = sys.float_info.epsilon

# Actuator values (N, N m) well past any limit, and steps from fine to coarse,
# including the paper's k = 0.2.
taus = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
steps = st.one_of(st.sampled_from([0.2, 0.01, 1.0, 0.05]),
                  st.floats(min_value=1e-3, max_value=10.0, allow_nan=False, allow_infinity=False))

COMMON = settings(max_examples=400, deadline=None)


def _float_slack(tau: float, step: float) -> float:
    """Rounding of |tau|/k, +0.5, n*k: a few ulps of the operands' magnitude."""
    return 16 * EPS * (abs(tau) + step)


@COMMON
@given(tau=taus, step=steps)
@example(tau=0.1, step=0.2)  # exactly half a step: rounds away from zero
@example(tau=-0.3, step=0.2)
@example(tau=0.0, step=0.2)
def test_quantization_error_is_at_most_half_a_step(tau, step):
    """|Q(tau) - tau| <= k/2 (plus float slack)."""
    assert abs(quantize(tau, step) - tau) <= step / 2 + _float_slack(tau, step)


@COMMON
@given(tau=taus, step=steps)
def test_quantized_value_never_has_the_opposite_sign(tau, step):
    """Q(tau) is zero or has the sign of tau."""
    assert quantize(tau, step) * tau >= 0.0


@COMMON
@given(tau=taus, step=steps)
def test_quantized_value_is_an_integer_multiple_of_the_step(tau, step):
    """Q(tau) = n k for an integer n."""
    q = quantize(tau, step)
    n = round(q / step)
    # Q is computed as n * k (with a sign), so recomputing n * k reproduces it
    # bit for bit: no tolerance. n is recovered from q / k, which is within an
    # ulp of an integer, so round() finds the right one.
    assert abs(q) == abs(n) * step
    # And it is the nearest multiple: |n - tau/k| <= 1/2 up to rounding of tau/k.
    assert abs(n - tau / step) <= 0.5 + 16 * EPS * (abs(tau) / step + 1)


@COMMON
@given(tau=taus, step=steps)
def test_quantizer_is_odd_symmetric(tau, step):
    """Q(-tau) = -Q(tau), exactly (the quantizer works on |tau| and restores the sign)."""
    assert quantize(-tau, step) == -quantize(tau, step)


def test_quantize_all_applies_each_step_and_passes_zero_step_through():
    """quantize_all quantizes channel by channel; a step of 0 leaves the value alone."""
    assert quantize_all((1.26, -0.31, 7.123), (0.2, 0.2, 0.0)) == (quantize(1.26, 0.2), quantize(-0.31, 0.2), 7.123)


thresholds_over_steps = st.floats(min_value=1.0, max_value=50.0, allow_nan=False)


@COMMON
@given(tau=taus, step=steps, ratio=thresholds_over_steps)
@example(tau=1.0, step=0.2, ratio=5.0)  # case1.toml: threshold 1.0, k = 0.2, tau exactly at it
@example(tau=0.2, step=0.2, ratio=1.0)  # threshold = k, tau = k
@example(tau=-0.2, step=0.2, ratio=1.0)
def test_linear_model_above_threshold_has_positive_gain_and_no_offset(tau, step, ratio):
    """For |tau| >= threshold >= k: q1 > 0 (in [1/2, 3/2]) and q2 = 0."""
    threshold = ratio * step
    if abs(tau) < threshold:
        tau = math.copysign(threshold + abs(tau), tau if tau != 0.0 else 1.0)
    q1, q2 = linear_model(tau, quantize(tau, step), threshold)
    assert q2 == 0.0
    assert q1 > 0.0
    # |Q - tau| <= k/2 <= |tau|/2, so q1 = Q/tau lies in [1/2, 3/2] (plus float slack).
    slack = 16 * EPS
    assert 0.5 - slack <= q1 <= 1.5 + slack


@COMMON
@given(tau=taus, step=steps, ratio=thresholds_over_steps)
@example(tau=0.1, step=0.2, ratio=5.0)  # half a step, inside case1's threshold
@example(tau=0.0, step=0.2, ratio=5.0)
def test_linear_model_below_threshold_has_unit_gain_and_bounded_offset(tau, step, ratio):
    """For |tau| < threshold: q1 = 1 and |q2| <= k/2."""
    threshold = ratio * step
    tau = math.fmod(tau, threshold)  # bring tau into (-threshold, threshold)
    q1, q2 = linear_model(tau, quantize(tau, step), threshold)
    assert q1 == 1.0
    assert abs(q2) <= step / 2 + _float_slack(tau, step)


@COMMON
@given(tau=taus, step=steps, ratio=thresholds_over_steps)
@example(tau=1.0, step=0.2, ratio=5.0)
@example(tau=0.999, step=0.2, ratio=5.0)
def test_linear_model_reproduces_the_quantized_value(tau, step, ratio):
    """q1 tau + q2 == Q(tau) for every tau, on both sides of the threshold."""
    threshold = ratio * step
    quantized = quantize(tau, step)
    q1, q2 = linear_model(tau, quantized, threshold)
    # (Q/tau)*tau or tau + (Q - tau): two roundings, each half an ulp of the
    # larger of |Q|, |tau|; 4 eps of their sum bounds it.
    assert abs(q1 * tau + q2 - quantized) <= 4 * EPS * (abs(quantized) + abs(tau))
    assert q1 > 0.0  # threshold >= k: never a zero or negative gain
