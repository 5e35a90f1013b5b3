"""vehicles.rbf: Gaussian features h_j(X) = exp(-||X - c_j||^2 / b^2) on a regular grid of centres."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vehicles.rbf import RbfFeatures


def test_the_centres_are_the_product_grid_over_each_inputs_span():
    """3 per input over [-1, 1] and [-2, 2]: the first input varies slowest (itertools.product order)."""
    features = RbfFeatures(3, (1.0, 2.0), 1.0)
    expected = [(a, b) for a in (-1.0, 0.0, 1.0) for b in (-2.0, 0.0, 2.0)]
    np.testing.assert_array_equal(features.centres, np.array(expected))
    assert len(features) == 9
    assert RbfFeatures(1, (5.0, 7.0), 1.0).centres.tolist() == [[0.0, 0.0]]  # one centre: the origin


def test_each_feature_is_the_gaussian_of_the_distance_to_its_centre():
    """Hand values: 1 at a centre, exp(-1) one width away, exp(-d^2/b^2) in general (1e-15)."""
    width = 0.5
    features = RbfFeatures(2, (1.0, 1.0), width)  # centres (+-1, +-1)
    x = (0.3, -0.8)
    h = features(x)
    for j, (c0, c1) in enumerate(features.centres):
        d2 = (x[0] - c0) ** 2 + (x[1] - c1) ** 2
        assert h[j] == pytest.approx(math.exp(-d2 / width ** 2), rel=1e-15, abs=1e-300)
    at_centre = features((1.0, -1.0))
    assert at_centre[list(map(tuple, features.centres)).index((1.0, -1.0))] == 1.0
    one_width = RbfFeatures(1, (1.0, 1.0), width)((width, 0.0))
    assert one_width[0] == pytest.approx(math.exp(-1.0), rel=1e-15)


def test_the_features_gradient_matches_finite_differences():
    """dh_j/dX = -2 (X - c_j) / b^2 h_j(X), the gradient a sliding-mode analysis uses, against central
    differences with step 1e-6 (truncation O(1e-12), rounding about 1e-10 relative)."""
    features = RbfFeatures(3, (1.0, 2.0), 0.8)
    x = np.array([0.2, -0.7])
    step = 1e-6
    analytic = -2.0 * (x - features.centres) / 0.8 ** 2 * np.array(features(tuple(x)))[:, None]
    for axis in (0, 1):
        dx = np.zeros(2)
        dx[axis] = step
        numeric = (np.array(features(tuple(x + dx))) - np.array(features(tuple(x - dx)))) / (2 * step)
        np.testing.assert_allclose(numeric, analytic[:, axis], rtol=1e-6, atol=1e-9)
