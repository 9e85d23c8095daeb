"""Solina & Bajcsy's deformations (tapering, bending) of sqgrasp.Superquadric and of sqgrasp.fit: the
undeformed meshes and fits bit-identical to before deformations existed, deformed geometry against
analytic facts (volumes, the bent axis' circle, surface and normals), specs, sampling, recovery of tapered
and bent noise-free clouds, and the refusals of bad values."""

from __future__ import annotations

import hashlib
import json
import pickle
from pathlib import Path

import numpy as np
import pytest

import sqgrasp
from sqgrasp import ObjectSpec, Superquadric
from sqgrasp.cloud_sampling import sample_superquadric

GOLDEN = json.loads((Path(__file__).parent / "data" / "superquadric_golden.json").read_text())


def _pose(seed: int, spread: float = 50.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    p = np.eye(4)
    p[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    p[:3, 3] = rng.normal(size=3) * spread
    return p


def _golden_shapes(**deform) -> dict[str, Superquadric]:
    return {"paper_0.3_1.7": Superquadric(0.3, 1.7, **deform), "paper_1_1": Superquadric(1.0, 1.0, **deform),
            "a_extent": Superquadric(1.7, 0.3, a=(1.0, 0.8, 1.3), extent=150.0, **deform),
            "axes_posed": Superquadric(0.6, 1.4, axes=(80.0, 50.0, 30.0), pose=_pose(1), **deform)}


def _mesh_digest(shape: Superquadric) -> str:
    m = shape.mesh(25)
    return hashlib.sha256(np.ascontiguousarray(m.vertices, dtype="<f8").tobytes() +
                          np.ascontiguousarray(m.faces, dtype="<i4").tobytes()).hexdigest()


def _fit_record(fit: sqgrasp.fit.SuperquadricFit) -> dict:
    s = fit.shape
    values = [s.e1, s.e2, *s.semi_axes, *s.pose.ravel(), fit.residual]
    return {"values": [float(v).hex() for v in values], "iterations": fit.iterations,
            "inliers": int(fit.inliers.sum())}


def test_undeformed_meshes_specs_and_keys_are_what_they_were():
    plain = _golden_shapes()
    zero = _golden_shapes(taper=(0.0, -0.0), bend=(0.0, 1.2))  # no bending: its angle means nothing
    for name, shape in plain.items():
        assert _mesh_digest(shape) == GOLDEN["meshes"][name], name
        assert _mesh_digest(zero[name]) == GOLDEN["meshes"][name], name
        assert not zero[name].deformed and zero[name].spec == shape.spec and hash(zero[name]) == hash(shape)
        assert all(n not in dict(shape.spec.params) for n in ("taper", "bend"))
    assert plain["paper_1_1"].spec.stream_key() == "e1=1.0|e2=1.0"
    assert plain["paper_1_1"].feature_layout == "sqgrasp.table1.v1"


def test_undeformed_fit_is_bit_identical_to_before_deformations():
    truth = _golden_shapes()["axes_posed"]
    clouds = {"clean": sample_superquadric(truth, 800, seed=1).points,
              "noise_outliers": sample_superquadric(truth, 1600, noise=0.01, outliers=0.2, seed=2).points}
    for name, pts in clouds.items():
        fit = sqgrasp.fit.superquadric(pts, deformations=None)
        got, want = _fit_record(fit), GOLDEN["fits"][name]
        assert (got["iterations"], got["inliers"]) == (want["iterations"], want["inliers"]), name
        # Bit for bit on the machine that wrote the golden file; on another CPU within a few ulp: numpy's
        # and libm's transcendental functions are dispatched by CPU (AVX-512, AVX2, FMA paths) and differ
        # in their last bits (seen on the noisy cloud after a change of machine: 1-4 ulp, same iterations
        # and inliers). A change of method moves these values by far more than 1e-12.
        np.testing.assert_allclose([float.fromhex(v) for v in got["values"]],
                                   [float.fromhex(v) for v in want["values"]], rtol=1e-12, atol=0.0, err_msg=name)
        assert not fit.shape.deformed


def test_tapering_scales_the_cross_sections_and_the_volume_as_solina_bajcsy_define():
    a, kx, ky = (30.0, 20.0, 50.0), 0.6, -0.4
    plain = Superquadric(1.0, 1.0, axes=a)
    tapered = Superquadric(1.0, 1.0, axes=a, taper=(kx, ky))
    eta, omega = np.meshgrid(np.linspace(-1.5, 1.5, 9), np.linspace(-3.0, 3.0, 13))
    p, q = plain.surface_point(eta, omega), tapered.surface_point(eta, omega)
    s = p[..., 2] / a[2]
    np.testing.assert_allclose(q[..., 0], (1 + kx * s) * p[..., 0], atol=1e-12)
    np.testing.assert_allclose(q[..., 1], (1 + ky * s) * p[..., 1], atol=1e-12)
    np.testing.assert_array_equal(q[..., 2], p[..., 2])
    # An ellipsoid's section at height z has area pi a1 a2 (1 - s^2), tapered by (1 + kx s)(1 + ky s):
    # V = pi a1 a2 a3 (4/3 + 4 kx ky / 15).
    mesh = tapered.mesh(240)
    assert mesh.check().ok
    exact = np.pi * a[0] * a[1] * a[2] * (4 / 3 + 4 * kx * ky / 15)
    assert mesh.volume == pytest.approx(exact, rel=2e-4)


def test_bending_puts_the_axis_on_a_circle_and_keeps_the_volume():
    a, k, alpha = (15.0, 20.0, 80.0), 0.012, 0.8
    plain = Superquadric(1.0, 0.7, axes=a)
    bent = Superquadric(1.0, 0.7, axes=a, bend=(k, alpha))
    # The poles (the axis' ends, z = +-a3) land on the circle of radius 1/k about (cos, sin) alpha / k.
    for sign in (1.0, -1.0):
        p = bent.surface_point(sign * np.pi / 2, 0.0)
        g = sign * k * a[2]
        expect = np.array([np.cos(alpha) * (1 - np.cos(g)) / k, np.sin(alpha) * (1 - np.cos(g)) / k, np.sin(g) / k])
        np.testing.assert_allclose(p, expect, atol=1e-9)
    # A point at offset r = x cos alpha + y sin alpha from the axis stays at 1/k - r from the bending axis,
    # at the angle k z about it; its offset normal to the bending plane is kept.
    eta, omega = np.meshgrid(np.linspace(-1.4, 1.4, 7), np.linspace(-3.0, 3.0, 11))
    p0, p1 = plain.surface_point(eta, omega), bent.surface_point(eta, omega)
    d = np.array([np.cos(alpha), np.sin(alpha), 0.0])
    side = np.array([-np.sin(alpha), np.cos(alpha), 0.0])
    centre = d / k
    rel = p1 - centre
    np.testing.assert_allclose(rel @ side, p0 @ side, atol=1e-9)
    np.testing.assert_allclose(np.hypot(rel @ d, rel[..., 2]), 1 / k - p0 @ d, atol=1e-9)
    np.testing.assert_allclose(np.arctan2(rel[..., 2], -(rel @ d)), k * p0[..., 2], atol=1e-12)
    # Pappus: a section symmetric about the axis swept along an arc keeps its volume.
    m0, m1 = plain.mesh(200), bent.mesh(200)
    assert m1.check().ok
    assert m1.volume == pytest.approx(m0.volume, rel=1e-4)


@pytest.mark.parametrize("deform", [{"taper": (0.7, -0.5)}, {"bend": (0.01, -2.0)},
                                    {"taper": (-0.3, 0.9), "bend": (0.008, 0.4)}])
def test_deformed_surface_normals_sampling_and_angles_agree(deform):
    s = Superquadric(0.6, 1.3, axes=(35.0, 25.0, 70.0), pose=_pose(3), **deform)
    assert s.deformed and s.feature_layout is None
    eta, omega = np.meshgrid(np.linspace(-1.45, 1.45, 15) + 0.01, np.linspace(-3.1, 3.1, 23))
    p, n = s.surface_point(eta, omega), s.normal(eta, omega)
    np.testing.assert_allclose(s.inside_outside(p), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-12)
    h = 1e-6
    te = s.surface_point(eta + h, omega) - s.surface_point(eta - h, omega)
    tw = s.surface_point(eta, omega + h) - s.surface_point(eta, omega - h)
    for t in (te, tw):
        assert np.max(np.abs(np.einsum("...i,...i", n, t)) / np.linalg.norm(t, axis=-1)) < 1e-5
    assert (s.inside_outside(p + 0.5 * n) > 1.0).all() and (s.inside_outside(p - 0.5 * n) < 1.0).all()
    e, w = s.angles(p)
    np.testing.assert_allclose(s.surface_point(e, w), p, atol=1e-8)
    cloud = sample_superquadric(s, 400, seed=2)
    np.testing.assert_allclose(s.inside_outside(cloud.points), 1.0, atol=1e-9)
    np.testing.assert_allclose(cloud.normals, s.normal(*s.angles(cloud.points)), atol=1e-12)
    # project moves a point along the deformed radius: a surface point stays where it is.
    np.testing.assert_allclose(s.project(cloud.points), cloud.points, atol=1e-8)
    assert s.mesh(40).check().ok


def test_deformed_specs_round_trip():
    s = Superquadric(0.4, 1.1, a=(1.0, 0.7, 1.4), extent=120.0, pose=_pose(5), taper=(0.2, 0.1), bend=(0.005, 1.0))
    spec = s.spec
    assert dict(spec.params)["taper"] == (0.2, 0.1) and dict(spec.params)["bend"] == (0.005, 1.0)
    assert spec.build() == s and ObjectSpec.from_json(json.loads(json.dumps(spec.to_json()))) == spec
    again = pickle.loads(pickle.dumps(s))
    np.testing.assert_array_equal(again.mesh(12).vertices, s.mesh(12).vertices)
    assert spec.stream_key().startswith("object=") and s != Superquadric(0.4, 1.1, a=(1.0, 0.7, 1.4), extent=120.0)
    assert "taper=(0.2, 0.1)" in repr(s)


def _bend_direction(shape: Superquadric) -> np.ndarray:
    """The world direction the axis curves toward, times the curvature (independent of the own frame)."""
    k, alpha = shape.bend
    return k * (shape.pose[:3, :3] @ np.array([np.cos(alpha), np.sin(alpha), 0.0]))


def _surface_gap(truth: Superquadric, fitted: Superquadric) -> float:
    """Largest |F^(e1/2) - 1| of truth at the fitted surface's grid points: 0 exactly when they agree."""
    eta, omega = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, 21), np.linspace(-np.pi, np.pi, 40))
    q = fitted.surface_point(eta.ravel(), omega.ravel())
    return float(np.max(np.abs(truth.inside_outside(q) ** (truth.e1 / 2) - 1.0)))


@pytest.mark.parametrize("deformations, deform", [
    ("taper", {"taper": (0.5, -0.3)}),
    ("bend", {"bend": (0.01, 0.7)}),
    ("taper+bend", {"taper": (0.4, 0.2), "bend": (0.008, -1.2)}),
])
def test_recovers_tapered_and_bent_noise_free_clouds(deformations, deform):
    truth = Superquadric(0.5, 1.2, axes=(30.0, 20.0, 75.0), pose=_pose(7, 100.0), **deform)
    pts = sample_superquadric(truth, 1200, seed=4).points
    fit = sqgrasp.fit.superquadric(pts, deformations=deformations)
    f = fit.shape
    assert f.e1 == pytest.approx(truth.e1, abs=1e-3) and f.e2 == pytest.approx(truth.e2, abs=1e-3)
    assert np.linalg.norm(f.pose[:3, 3] - truth.pose[:3, 3]) < 1e-3 * truth.extent
    assert abs(f.pose[:3, 2] @ truth.pose[:3, 2]) > 1 - 1e-6
    swapped = abs(truth.pose[:3, 0] @ f.pose[:3, 0]) < 0.5
    flip = np.sign(f.pose[:3, 2] @ truth.pose[:3, 2])
    np.testing.assert_allclose(f.semi_axes[[1, 0, 2] if swapped else [0, 1, 2]], truth.semi_axes, atol=1e-3 * 75)
    kx, ky = f.taper[::-1] if swapped else f.taper
    np.testing.assert_allclose(flip * np.array([kx, ky]), truth.taper, atol=1e-3)
    np.testing.assert_allclose(_bend_direction(f), _bend_direction(truth), atol=1e-3 * truth.bend[0] + 1e-9)
    assert _surface_gap(truth, f) < 1e-6
    assert fit.inliers.all() and fit.residual < 1e-6 * truth.extent
    # The undeformed model cannot follow: its residual stays a visible fraction of the size.
    assert sqgrasp.fit.superquadric(pts).residual > 1e-3 * truth.extent


def test_deformed_fit_is_invariant_to_a_rigid_move_and_units():
    truth = Superquadric(0.8, 0.6, axes=(25.0, 35.0, 60.0), pose=_pose(9), taper=(0.3, 0.5), bend=(0.006, 2.5))
    pts = sample_superquadric(truth, 900, noise=0.003, seed=6).points
    base = sqgrasp.fit.superquadric(pts, deformations="taper+bend")
    move = _pose(10, 500.0)
    other = sqgrasp.fit.superquadric((pts @ move[:3, :3].T + move[:3, 3]) / 1000.0, units="m",
                                     deformations="taper+bend")
    carried = Superquadric(other.shape.e1, other.shape.e2, axes=other.shape.semi_axes,
                           pose=np.linalg.inv(move) @ other.shape.pose, taper=other.shape.taper,
                           bend=other.shape.bend)
    # The fit runs in the cloud's own normalised frame, so the moved fit is the same parameterisation.
    eta, omega = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, 15), np.linspace(-np.pi, np.pi, 24))
    gap = np.abs(carried.surface_point(eta, omega) - base.shape.surface_point(eta, omega)).max()
    assert gap < 1e-6 * truth.extent
    assert other.residual == pytest.approx(base.residual, rel=1e-6)
    # And it is the right solid, to the noise (0.3 % of the size).
    f = base.shape
    assert (f.e1, f.e2) == (pytest.approx(0.8, abs=0.02), pytest.approx(0.6, abs=0.02))
    assert np.abs(np.abs(f.taper) - np.array([0.5, 0.3])).max() < 0.02
    np.testing.assert_allclose(_bend_direction(f), _bend_direction(truth), atol=0.05 * truth.bend[0])


@pytest.mark.parametrize("kwargs, error, message", [
    ({"taper": (1.5, 0.0)}, ValueError, "taper kx = 1.5 is out of range"),
    ({"taper": (0.0, -1.01)}, ValueError, "taper ky"),
    ({"bend": (-0.1, 0.0)}, ValueError, "bend k = -0.1 is out of range"),
    ({"bend": (0.01, np.nan)}, ValueError, "bend alpha"),
    ({"bend": (0.05, 0.0)}, ValueError, "bend k = 0.05 is too large"),     # radius 20 mm < a1 = 30 mm
    ({"bend": (0.001, 0.0), "axes": (3.0, 3.0, 4000.0)}, ValueError, "the bent ends must not meet"),
    ({"taper": 0.5}, TypeError, "taper must be a pair"),
    ({"taper": "ab"}, TypeError, "taper must be a pair"),
    ({"bend": (0.1, 0.2, 0.3)}, ValueError, "bend must be a pair"),
    ({"taper": ("x", 0.0)}, TypeError, "taper kx must be a real number"),
])
def test_bad_deformations_are_refused_by_name(kwargs, error, message):
    kwargs = {"axes": (30.0, 20.0, 40.0), **kwargs}
    with pytest.raises(error, match=message):
        Superquadric(1.0, 1.0, **kwargs)


def test_deformed_shapes_have_no_ray_point_and_bad_fit_deformations_are_refused():
    s = Superquadric(1.0, 1.0, axes=(30.0, 20.0, 40.0), bend=(0.01, 0.0))
    with pytest.raises(ValueError, match="use project"):
        s.ray_point([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="map to the centre"):
        s.project([[0.0, 0.0, 0.0]])
    pts = sample_superquadric(s, 50, seed=0).points
    with pytest.raises(ValueError, match="deformations = 'twist' is not allowed: allowed None, 'taper'"):
        sqgrasp.fit.superquadric(pts, deformations="twist")
    with pytest.raises(TypeError, match="deformations must be None or a str"):
        sqgrasp.fit.superquadric(pts, deformations=["taper"])
