"""Superquadric recovery (sqgrasp.fit) and the test clouds of sqgrasp.cloud_sampling: exact recovery of
noise-free clouds (full and one-view partial), invariance to a rigid transform, scale and units, order
and determinism, outliers, and the refusals of bad input."""

from __future__ import annotations

import numpy as np
import pytest

import sqgrasp
from sqgrasp import PointCloud, Superquadric
from sqgrasp.cloud_sampling import sample_superquadric


def _random_pose(rng: np.random.Generator, spread: float) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    pose = np.eye(4)
    pose[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    pose[:3, 3] = rng.normal(size=3) * spread
    return pose


def _surface_gap(truth: Superquadric, fitted: Superquadric) -> float:
    """Largest relative radial distance |F^(e1/2) - 1| of the fitted surface's grid points from `truth`:
    zero exactly when the surfaces agree, whatever their parameterisations."""
    eta, omega = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, 21), np.linspace(-np.pi, np.pi, 40))
    q = fitted.surface_point(eta.ravel(), omega.ravel())
    return float(np.max(np.abs(truth.inside_outside(q) ** (truth.e1 / 2) - 1.0)))


def _expect_same_parameters(truth: Superquadric, fitted: Superquadric, tol: float) -> None:
    """Parameters up to the symmetries of a superquadric with e1 != e2: own z fixed up to sign, x and y
    may swap (a quarter turn about z)."""
    size = truth.extent
    assert fitted.e1 == pytest.approx(truth.e1, abs=tol)
    assert fitted.e2 == pytest.approx(truth.e2, abs=tol)
    rt, rf = truth.pose[:3, :3], fitted.pose[:3, :3]
    assert np.linalg.norm(fitted.pose[:3, 3] - truth.pose[:3, 3]) < tol * size
    assert abs(rt[:, 2] @ rf[:, 2]) > 1 - tol
    swapped = abs(rt[:, 0] @ rf[:, 0]) < abs(rt[:, 0] @ rf[:, 1])
    a = fitted.semi_axes[[1, 0, 2]] if swapped else fitted.semi_axes
    np.testing.assert_allclose(a, truth.semi_axes, atol=tol * size)


CASES = [(0.3, 1.2, (60.0, 35.0, 90.0)), (1.6, 0.5, (120.0, 80.0, 45.0)), (0.9, 1.9, (30.0, 70.0, 50.0))]


@pytest.mark.parametrize("e1, e2, axes", CASES)
def test_recovers_noise_free_clouds_exactly(e1, e2, axes):
    rng = np.random.default_rng(int(e1 * 10))
    truth = Superquadric(e1, e2, axes=axes, pose=_random_pose(rng, 200.0))
    cloud = sample_superquadric(truth, 1500, seed=3)
    fit = sqgrasp.fit.superquadric(cloud.points)
    _expect_same_parameters(truth, fit.shape, 1e-3)
    assert _surface_gap(truth, fit.shape) < 1e-6
    assert fit.inliers.all() and fit.residual < 1e-6 * truth.extent
    assert fit.iterations > 0 and fit.em_iterations >= 1


@pytest.mark.parametrize("e1, e2, axes", [(0.2, 0.2, (50.0, 50.0, 50.0)), (0.5, 0.2, (60.0, 60.0, 30.0))])
def test_recovers_boxes_whose_principal_axes_are_not_determined(e1, e2, axes):
    # A cube's (or square box's) covariance is isotropic (in a plane): the start's turn is arbitrary.
    truth = Superquadric(e1, e2, axes=axes, pose=_random_pose(np.random.default_rng(6), 30.0))
    fit = sqgrasp.fit.superquadric(sample_superquadric(truth, 1500, seed=2).points)
    assert _surface_gap(truth, fit.shape) < 1e-6


def test_recovers_a_noise_free_one_view_partial_cloud():
    truth = Superquadric(0.5, 1.4, axes=(70.0, 40.0, 55.0), pose=_random_pose(np.random.default_rng(4), 50.0))
    cloud = sample_superquadric(truth, 1500, view=(1.0, 0.5, 0.2), seed=5)
    fit = sqgrasp.fit.superquadric(cloud.points)
    _expect_same_parameters(truth, fit.shape, 1e-3)


def test_invariant_to_rigid_transform_scale_units_and_order():
    rng = np.random.default_rng(8)
    truth = Superquadric(0.7, 1.3, axes=(80.0, 50.0, 30.0), pose=_random_pose(rng, 40.0))
    pts = sample_superquadric(truth, 1000, noise=0.005, seed=2).points
    base = sqgrasp.fit.superquadric(pts)
    move = _random_pose(rng, 1000.0)
    moved = pts @ move[:3, :3].T + move[:3, 3]
    # Metres in, millimetres out: the same solid as the first fit, carried by the same move.
    other = sqgrasp.fit.superquadric(moved / 1000.0, units="m")
    assert other.shape.e1 == pytest.approx(base.shape.e1, abs=1e-6)
    assert other.shape.e2 == pytest.approx(base.shape.e2, abs=1e-6)
    back = np.linalg.inv(move) @ other.shape.pose
    carried = Superquadric(other.shape.e1, other.shape.e2, axes=other.shape.semi_axes, pose=back)
    assert _surface_gap(base.shape, carried) < 1e-6
    assert other.residual == pytest.approx(base.residual, rel=1e-6)
    order = rng.permutation(len(pts))
    shuffled = sqgrasp.fit.superquadric(pts[order])
    assert _surface_gap(base.shape, shuffled.shape) < 1e-6
    np.testing.assert_allclose(shuffled.inlier_probability, base.inlier_probability[order], atol=1e-6)


def test_deterministic_and_takes_a_point_cloud():
    truth = Superquadric(1.1, 0.6, axes=(40.0, 60.0, 80.0))
    cloud = sample_superquadric(truth, 600, noise=0.01, seed=9)
    a = sqgrasp.fit.superquadric(cloud.points, seed=7)
    b = sqgrasp.fit.superquadric(PointCloud(cloud.points, cloud.normals), seed=7)
    assert (a.shape.e1, a.shape.e2) == (b.shape.e1, b.shape.e2)
    np.testing.assert_array_equal(a.shape.pose, b.shape.pose)
    np.testing.assert_array_equal(a.shape.semi_axes, b.shape.semi_axes)
    np.testing.assert_array_equal(a.inlier_probability, b.inlier_probability)
    assert a.iterations == b.iterations and "inliers" in repr(a)


def test_robust_to_twenty_percent_outliers():
    truth = Superquadric(0.5, 1.0, axes=(100.0, 70.0, 50.0), pose=_random_pose(np.random.default_rng(1), 100.0))
    cloud = sample_superquadric(truth, 1200, noise=0.002, outliers=0.2, seed=4)
    assert cloud.outlier.mean() == pytest.approx(0.2, abs=1e-3)
    fit = sqgrasp.fit.superquadric(cloud.points)
    _expect_same_parameters(truth, fit.shape, 0.05)
    assert _surface_gap(truth, fit.shape) < 0.03
    assert (~fit.inliers[cloud.outlier]).mean() > 0.7
    assert fit.inliers[~cloud.outlier].mean() > 0.95


def test_sampling_noise_outliers_and_views():
    s = Superquadric(0.4, 1.5, axes=(30.0, 50.0, 70.0), pose=_random_pose(np.random.default_rng(2), 10.0))
    clean = sample_superquadric(s, 500, seed=1)
    assert clean.points.shape == (500, 3) and not clean.outlier.any()
    np.testing.assert_allclose(s.inside_outside(clean.points), 1.0, atol=1e-9)
    view = np.array([0.0, 1.0, 1.0]) / np.sqrt(2.0)
    part = sample_superquadric(s, 500, view=view, seed=1)
    assert len(part.points) == 500 and (part.normals @ view > 0).all()
    noisy = sample_superquadric(s, 4000, noise=0.01, seed=1)
    # Distance to the surface along the ray from the centre: about the noise's sigma (one component of three).
    off = np.linalg.norm(noisy.points - s.ray_point(noisy.points - s.pose[:3, 3]), axis=1)
    assert 0.3 * 0.01 * s.extent < np.sqrt(np.mean(off**2)) < 1.8 * 0.01 * s.extent
    out = sample_superquadric(s, 800, outliers=0.2, seed=1)
    assert len(out.points) == 1000 and out.outlier.sum() == 200
    lo, hi = out.points[~out.outlier].min(axis=0), out.points[~out.outlier].max(axis=0)
    assert ((out.points[out.outlier] >= lo) & (out.points[out.outlier] <= hi)).all()
    np.testing.assert_array_equal(sample_superquadric(s, 50, seed=3).points, sample_superquadric(s, 50, seed=3).points)


@pytest.mark.parametrize("points, message", [
    (np.ones((9, 3)), "at least 10 points"),
    (np.full((20, 3), 5.0), "points are all equal"),
    (np.c_[np.random.default_rng(0).normal(size=(30, 2)), np.zeros(30)], "points lie on a plane"),
    (np.outer(np.arange(20.0), [1.0, 2.0, 3.0]), "points lie on a line"),
    (np.r_[np.random.default_rng(0).normal(size=(20, 3)), [[np.nan, 0.0, 0.0]]], "points must be finite"),
    (np.zeros((20, 2)), "points must have shape"),
])
def test_bad_points_raise_value_error_naming_the_problem(points, message):
    with pytest.raises(ValueError, match=message):
        sqgrasp.fit.superquadric(points)


def test_bad_options_raise_value_error_naming_the_parameter():
    pts = sample_superquadric(Superquadric(1.0, 1.0, axes=(10.0, 20.0, 30.0)), 50, seed=0).points
    for kwargs, name in [({"outlier_ratio": 1.0}, "outlier_ratio"), ({"units": "inch"}, "units"),
                         ({"max_em_iterations": 0}, "max_em_iterations"), ({"normals": np.ones((3, 3))}, "normals")]:
        with pytest.raises(ValueError, match=name):
            sqgrasp.fit.superquadric(pts, **kwargs)
