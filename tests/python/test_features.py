"""Table I features, their inverse and Superquadric.angles (the inverse of eq. (1))."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sqgrasp
from sqgrasp import Superquadric, features, sampling


@pytest.mark.parametrize("e1, e2", [(0.1, 0.1), (0.3, 1.7), (1.0, 1.0), (1.7, 0.3), (2.0, 2.0), (0.6, 0.5)])
def test_angles_round_trip_with_surface_point(e1: float, e2: float) -> None:
    sq = Superquadric(e1, e2, a=(1.0, 2.0, 0.5))
    rng = np.random.default_rng(0)
    eta = rng.uniform(-math.pi / 2, math.pi / 2, 400).reshape(20, 20)
    omega = rng.uniform(-math.pi, math.pi, 400).reshape(20, 20)
    pts = sq.surface_point(eta, omega)
    e, w = sq.angles(pts)
    assert e.shape == (20, 20) and w.shape == (20, 20)
    np.testing.assert_allclose(e, eta, atol=1e-12)
    np.testing.assert_allclose(w, omega, atol=1e-12)
    np.testing.assert_allclose(sq.surface_point(e, w), pts, atol=1e-10)
    # scaling a point towards the centre keeps its longitude
    np.testing.assert_allclose(sq.angles(pts * 0.5)[1], omega, atol=1e-12)
    assert sq.angles([0.0, 0.0, 10.0])[0] == pytest.approx(math.pi / 2)
    with pytest.raises(ValueError, match="points"):
        sq.angles([1.0, 2.0])


def test_features_layout_and_units() -> None:
    g = sampling.paper_protocol().sample()
    X = g.features()
    assert X.shape == (14_400, 9) and features.FEATURE_NAMES[2:5] == ("Ux", "Uy", "Uz")
    np.testing.assert_allclose(np.linalg.norm(X[:, 2:5], axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(X[:, 5], X[:, 6]), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(X[:, 7], X[:, 8]), 1.0, atol=1e-12)
    np.testing.assert_array_equal(X[:, 0], g.e1)
    assert np.all(X[:, 2:5] >= -1e-12)  # the sampled octant
    np.testing.assert_allclose(X, features.features_from_angles(g.e1, g.e2, g.eta, g.omega, g.roll, g.spread),
                               atol=1e-12)


def test_inverse_round_trips() -> None:
    proto = sampling.grid_protocol([(0.3, 1.7), (1.0, 1.0), (1.7, 0.3), (0.6, 0.5)], np.linspace(-1.5, 1.5, 7),
                                   np.linspace(-3.0, 3.0, 7), 4, seed=1)
    g = proto.sample()
    p = features.grasp_from_features(g.features())
    np.testing.assert_allclose(p.points, g.points, atol=1e-9)
    np.testing.assert_allclose(p.normals, g.normals, atol=1e-9)
    np.testing.assert_allclose(p.eta, g.eta, atol=1e-10)
    np.testing.assert_allclose(p.omega, g.omega, atol=1e-10)
    np.testing.assert_allclose(p.roll, g.roll, atol=1e-12)
    np.testing.assert_allclose(p.spread, g.spread, atol=1e-12)
    assert np.all((p.roll >= 0) & (p.roll < 2 * math.pi))
    # a single vector, not exactly unit
    x = g.features()[3].copy()
    x[2:5] *= 3.0
    x[5:7] *= 0.5
    one = features.grasp_from_features(x)
    np.testing.assert_allclose(one.points[0], g.points[3], atol=1e-9)
    assert one.roll[0] == pytest.approx(g.roll[3])


def test_feature_errors() -> None:
    with pytest.raises(ValueError, match="e1"):
        features.grasp_features(0.0, 1.0, [[1.0, 0.0, 0.0]], [0.0], [0.0])
    with pytest.raises(ValueError, match="e2"):
        features.grasp_features(1.0, [2.5], [[1.0, 0.0, 0.0]], [0.0], [0.0])
    with pytest.raises(ValueError, match="zero point"):
        features.grasp_features(1.0, 1.0, [[0.0, 0.0, 0.0]], [0.0], [0.0])
    with pytest.raises(ValueError, match="rolls"):
        features.grasp_features(1.0, 1.0, [[1.0, 0.0, 0.0]], [0.0, 1.0], [0.0])
    with pytest.raises(ValueError, match=r"shape \(N, 9\)"):
        features.grasp_from_features(np.ones((2, 8)))
    with pytest.raises(ValueError, match="U"):
        features.grasp_from_features([1, 1, 0, 0, 0, 1, 0, 1, 0])
    with pytest.raises(ValueError, match="roll"):
        features.grasp_from_features([1, 1, 1, 0, 0, 0, 0, 1, 0])
    with pytest.raises(ValueError, match="must be finite"):
        features.grasp_from_features([1, 1, np.nan, 0, 0, 1, 0, 1, 0])
    assert sqgrasp.FEATURE_LAYOUT == features.FEATURE_LAYOUT
