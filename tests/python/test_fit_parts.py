"""Several superquadrics (issue 17): composite objects (sqgrasp.composite: the union of posed superquadrics
as a grasp-object family), clouds sampled on their outer surface (sqgrasp.cloud_sampling.sample_composite)
and their recovery by hierarchical splitting (sqgrasp.fit.superquadrics): the right number of parts and a
small union Chamfer on 2- and 3-part clouds, one superquadric kept whole, determinism, invariance to frame,
scale and order, and the refusals. The composite is checked against independent constructions: one part
is its superquadric bit for bit, a part inside another changes nothing, and an L of two boxes grasps as a
directly built L mesh does."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from scipy.spatial import cKDTree

import sqgrasp
from sqgrasp import Mesh, MeshObject, ObjectSpec, Superquadric, _core
from sqgrasp.cloud_sampling import sample_composite
from sqgrasp.composite import CompositeObject


def _pose(rotation: np.ndarray | None = None, t: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    if rotation is not None:
        m[:3, :3] = rotation
    m[:3, 3] = t
    return m


def _random_pose(rng: np.random.Generator, spread: float) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return _pose(q, tuple(rng.normal(size=3) * spread))


def _two_parts() -> CompositeObject:
    """A rounded bar with an upright ellipsoidal post sunk into one end."""
    return CompositeObject([Superquadric(0.3, 0.3, axes=(60.0, 20.0, 20.0)),
                            Superquadric(0.8, 1.0, axes=(20.0, 20.0, 60.0), pose=_pose(t=(60.0, 0.0, 40.0)))])


def _three_parts() -> CompositeObject:
    return CompositeObject(list(_two_parts().parts) + [Superquadric(1.0, 1.0, axes=(25.0, 25.0, 25.0),
                                                                    pose=_pose(t=(-50.0, 0.0, 30.0)))])


def _chamfer(a: CompositeObject, b: CompositeObject, n: int = 6000) -> float:
    """Symmetric Chamfer distance between the outer surfaces as a fraction of a's extent: each point's
    distance to the plane of the nearest sample of the other surface (so equal surfaces score ~0, not the
    sample spacing)."""
    pa, na = a.sample_surface(n, seed=1)
    pb, nb = b.sample_surface(n, seed=2)

    def one_way(q: np.ndarray, ref: np.ndarray, normals: np.ndarray) -> float:
        _, i = cKDTree(ref).query(q)
        return float(np.mean(np.abs(np.einsum("ij,ij->i", q - ref[i], normals[i]))))

    return 0.5 * (one_way(pb, pa, na) + one_way(pa, pb, nb)) / a.extent


def _label_agreement(truth: np.ndarray, labels: np.ndarray) -> float:
    """Fraction of points whose fitted label is the one most of their true part's points got."""
    hits = 0
    for k in np.unique(truth[truth >= 0]):
        got = labels[truth == k]
        hits += np.bincount(got[got >= 0]).max() if np.any(got >= 0) else 0
    return hits / np.count_nonzero(truth >= 0)


# ------------------------------------------------------------------------------------------ the composite


def test_one_part_is_its_superquadric_bit_for_bit():
    sq = Superquadric(0.7, 1.4, axes=(50.0, 35.0, 70.0), pose=_random_pose(np.random.default_rng(1), 20.0))
    one = CompositeObject([sq])
    np.testing.assert_array_equal(one.mesh(20).vertices, sq.mesh(20).vertices)
    np.testing.assert_array_equal(one.mesh(20).faces, sq.mesh(20).faces)
    np.testing.assert_array_equal(one.center_of_mass(), sq.center_of_mass())
    assert one.torque_scale() == sq.torque_scale()
    hand = sqgrasp.barrett_hand()
    eta, omega = np.random.default_rng(2).uniform([-1.4, -np.pi], [1.4, np.pi], (40, 2)).T
    p, n = sq.surface_point(eta, omega), sq.normal(eta, omega)
    rolls, spreads = np.linspace(0.0, 6.0, 40), np.full(40, 0.8)
    a = sqgrasp.GraspTester(hand, one).test_many(p, n, rolls, spreads, threads=1)
    b = sqgrasp.GraspTester(hand, sq).test_many(p, n, rolls, spreads, threads=1)
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_array_equal(a.quality, b.quality)
    assert np.count_nonzero(a.quality > 0) > 5


def test_spec_is_hashable_picklable_and_round_trips():
    c = CompositeObject(_three_parts().parts, pose=_random_pose(np.random.default_rng(3), 100.0))
    spec = c.spec
    assert spec.kind == "composite" and hash(spec) == hash(spec.build().spec)
    assert spec.build() == c and pickle.loads(pickle.dumps(c)) == c
    assert ObjectSpec.from_json(spec.to_json()) == spec
    # the composite's pose moves every part
    moved = c.parts[2]
    np.testing.assert_allclose(moved.pose, c.pose @ _three_parts().parts[2].pose, atol=1e-12)
    assert len(c.mesh(16).faces) == sum(len(p.mesh(16).faces) for p in c.parts)


def test_inside_outside_is_the_min_over_parts_and_the_mesh_is_a_solid():
    c = _two_parts()
    q = np.random.default_rng(4).uniform(-100.0, 120.0, (500, 3))
    np.testing.assert_array_equal(c.inside_outside(q), np.minimum(*(p.inside_outside(q) for p in c.parts)))
    report = c.mesh().check()
    assert report.ok and report.components == 2  # overlapping closed parts: the core takes it as a solid
    assert sqgrasp.GraspTester(sqgrasp.barrett_hand(), c).object_is_solid
    coarse = sqgrasp.GraspTester.for_object(sqgrasp.barrett_hand(), c, resolution=12)
    assert len(coarse.mesh.faces) == len(c.mesh(12).faces)
    np.testing.assert_array_equal(coarse.object_center, c.center_of_mass(12))


def test_centre_and_area_leave_out_the_faces_inside_other_parts():
    far = CompositeObject([Superquadric(1.0, 0.5, axes=(30.0, 20.0, 25.0)),
                           Superquadric(0.4, 1.2, axes=(15.0, 25.0, 20.0), pose=_pose(t=(200.0, 10.0, 0.0)))])
    m = far.mesh()
    # disjoint parts: every face is outer surface, the centre is the whole mesh's surface centroid
    np.testing.assert_allclose(far.center_of_mass(), _core.surface_centroid(m.vertices, m.faces), atol=1e-9)
    tri = m.vertices[m.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    assert far.outer_area() == pytest.approx(area, rel=1e-12)
    outer = Superquadric(0.8, 0.8, axes=(60.0, 50.0, 40.0))
    nested = CompositeObject([outer, Superquadric(1.0, 1.0, axes=(20.0, 15.0, 10.0), pose=_pose(t=(5.0, 0.0, 0.0)))])
    np.testing.assert_allclose(nested.center_of_mass(), outer.center_of_mass(), atol=1e-9)
    assert nested.torque_scale() == pytest.approx(outer.torque_scale(), rel=1e-12)
    assert nested.outer_area() == pytest.approx(CompositeObject([outer]).outer_area(), rel=1e-12)
    # the hidden part's faces never touch the hand: the grasps are the outer superquadric's
    hand = sqgrasp.barrett_hand()
    p, n = nested.sample_surface(40, seed=5)
    rolls, spreads = np.linspace(0.0, 6.0, 40), np.full(40, 1.0)
    a = sqgrasp.GraspTester(hand, nested).test_many(p, n, rolls, spreads, threads=1)
    b = sqgrasp.GraspTester(hand, outer).test_many(p, n, rolls, spreads, threads=1)
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_allclose(a.quality, b.quality, atol=1e-9)


def _l_prism() -> Mesh:
    """An L-shaped prism built directly: the L (x, z) polygon extruded over y in [-20, 20], mm."""
    poly = [(-60, -20), (60, -20), (60, 20), (60, 100), (20, 100), (20, 20), (-60, 20)]
    n = len(poly)
    v = np.array([(x, y, z) for y in (-20.0, 20.0) for x, z in poly], dtype=float)
    faces = []
    for a, b, c in [(0, 1, 2), (0, 2, 5), (0, 5, 6), (5, 2, 3), (5, 3, 4)]:
        faces += [(a, b, c), (a + n, c + n, b + n)]
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j + n, j), (i, i + n, j + n)]
    m = Mesh(v, np.array(faces))
    return m if m.check().ok else Mesh(v, np.array(faces)[:, ::-1])


def test_an_l_of_two_boxes_grasps_as_a_directly_built_l_mesh():
    e = 0.02  # nearly sharp boxes: their rounded edges are 0.7 % of a half-axis
    comp = CompositeObject([Superquadric(e, e, axes=(60.0, 20.0, 20.0)),
                            Superquadric(e, e, axes=(20.0, 20.0, 50.0), pose=_pose(t=(40.0, 0.0, 50.0)))])
    l_mesh = _l_prism()
    assert l_mesh.check().ok
    direct = MeshObject(l_mesh, center="surface")
    np.testing.assert_allclose(comp.center_of_mass(), direct.center_of_mass(), atol=1.5)
    assert comp.torque_scale() == pytest.approx(direct.torque_scale(), rel=0.01)
    q = np.random.default_rng(6).uniform([-70, -30, -30], [70, 30, 110], (2000, 3))
    inside_l = ((np.abs(q[:, 1]) < 20) & (((np.abs(q[:, 0]) < 60) & (np.abs(q[:, 2]) < 20))
                                          | ((q[:, 0] > 20) & (q[:, 0] < 60) & (q[:, 2] > 0) & (q[:, 2] < 100))))
    assert np.mean((comp.inside_outside(q) < 1.0) == inside_l) > 0.99
    hand = sqgrasp.barrett_hand()
    n = 200
    p, nrm = comp.sample_surface(n, seed=4)
    rng = np.random.default_rng(0)
    rolls, spreads = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, np.pi / 2, n)
    a = sqgrasp.GraspTester(hand, comp).test_many(p, nrm, rolls, spreads, threads=1)
    b = sqgrasp.GraspTester(hand, direct).test_many(p, nrm, rolls, spreads, threads=1)
    assert np.mean(a.status == b.status) > 0.95
    closure = (a.quality > 0) | (b.quality > 0)
    assert closure.sum() > 20
    assert np.mean((a.quality > 1e-9) == (b.quality > 1e-9)) > 0.95
    # a few grasps touch an edge, rounded on one and sharp on the other; most agree closely
    diff = np.abs(a.quality - b.quality)[closure]
    assert np.median(diff) < 0.1 * np.median(a.quality[closure]) and np.mean(diff < 0.02) > 0.75


def test_bad_parts_are_refused():
    with pytest.raises(ValueError, match="at least one"):
        CompositeObject([])
    with pytest.raises(TypeError, match=r"parts\[1\]"):
        CompositeObject([Superquadric(1.0, 1.0), "box"])
    with pytest.raises(TypeError, match="sequence"):
        CompositeObject(Superquadric(1.0, 1.0))
    with pytest.raises(ValueError, match="pose"):
        CompositeObject([Superquadric(1.0, 1.0)], pose=np.ones((4, 4)))
    with pytest.raises(ValueError, match="parts"):
        ObjectSpec("composite", (("parts", ()),)).build()


# --------------------------------------------------------------------------------------------- sampling


def test_sampled_points_lie_on_the_outer_surface_spread_by_area():
    c = _two_parts()
    cloud = sample_composite(c, 3000, seed=1)
    assert cloud.points.shape == (3000, 3) and not cloud.outlier.any()
    np.testing.assert_allclose(c.inside_outside(cloud.points), 1.0, atol=1e-9)
    for k, part in enumerate(c.parts):
        np.testing.assert_allclose(part.inside_outside(cloud.points[cloud.part == k]), 1.0, atol=1e-9)
    # each part's share of the points is its share of the outer area (binomial, 4 sigma)
    _, w = sqgrasp.composite.outer_surface_weights(c.parts, [p.mesh(64) for p in c.parts])
    split = len(w) // 2
    share = w[:split].sum() / w.sum()
    assert abs(np.mean(cloud.part == 0) - share) < 4 * np.sqrt(share * (1 - share) / 3000)
    noisy = sample_composite(c, 800, noise=0.01, outliers=0.2, seed=2)
    assert len(noisy.points) == 1000 and noisy.outlier.sum() == 200
    np.testing.assert_array_equal(noisy.part == -1, noisy.outlier)
    np.testing.assert_array_equal(sample_composite(c, 50, seed=3).points, sample_composite(c, 50, seed=3).points)


def test_a_view_from_above_hides_what_a_part_covers():
    # the bar's top (z = 20) under the post (x in [40, 80]) is hidden from a camera straight above
    bar = Superquadric(0.1, 0.1, axes=(60.0, 20.0, 20.0))
    post = Superquadric(0.1, 0.1, axes=(20.0, 20.0, 40.0), pose=_pose(t=(40.0, 0.0, 50.0)))
    cloud = sample_composite(CompositeObject([bar, post]), 1500, view=(0.0, 0.0, 1.0), seed=4)
    assert (cloud.normals[:, 2] > 0).all()
    on_bar = cloud.part == 0
    assert np.count_nonzero(on_bar) > 300
    top = on_bar & (cloud.normals[:, 2] > 0.5)  # the bar's top face (the sides face the camera only grazing)
    x, y = cloud.points[top, 0], cloud.points[top, 1]
    # none under the post (x > 20), the rounded edges of both aside; plenty where nothing covers the bar
    assert not np.any((x > 24.0) & (np.abs(y) < 16.0))
    assert np.count_nonzero((x < 16.0) & (np.abs(y) < 16.0)) > 200
    with pytest.raises(ValueError, match="view"):
        sample_composite(CompositeObject([bar]), 10, view=(0.0, 0.0, 0.0))
    with pytest.raises(TypeError, match="CompositeObject"):
        sample_composite(bar, 10)


# ------------------------------------------------------------------------------------------ the recovery


@pytest.fixture(scope="module")
def two_part_fit():
    truth = _two_parts()
    cloud = sample_composite(truth, 1200, noise=0.005, seed=3)
    return truth, cloud, sqgrasp.fit.superquadrics(cloud.points)


def test_a_two_part_cloud_is_recovered(two_part_fit):
    truth, cloud, fit = two_part_fit
    assert len(fit.parts) == 2 and isinstance(fit.object, CompositeObject)
    assert _chamfer(truth, fit.object) < 0.01
    assert _label_agreement(cloud.part, fit.labels) > 0.95
    assert fit.labels.shape == (1200,) and fit.residual < 0.01 * truth.extent
    assert [p.shape for p in fit.parts] == list(fit.object.parts)
    assert "2 parts" in repr(fit)


def test_a_three_part_cloud_is_recovered():
    truth = _three_parts()
    cloud = sample_composite(truth, 1500, noise=0.005, seed=5)
    fit = sqgrasp.fit.superquadrics(cloud.points)
    assert len(fit.parts) == 3
    assert _chamfer(truth, fit.object) < 0.01
    assert _label_agreement(cloud.part, fit.labels) > 0.9
    # at most one part: the best single superquadric, much worse
    one = sqgrasp.fit.superquadrics(cloud.points, max_parts=1)
    assert len(one.parts) == 1 and _chamfer(truth, one.object) > 2 * _chamfer(truth, fit.object)


@pytest.mark.parametrize("noise", [0.0, 0.01])
def test_one_superquadric_stays_one_part(noise):
    truth = Superquadric(0.4, 1.3, axes=(70.0, 30.0, 45.0), pose=_random_pose(np.random.default_rng(7), 50.0))
    cloud = sample_composite(CompositeObject([truth]), 1000, noise=noise, seed=6)
    fit = sqgrasp.fit.superquadrics(cloud.points)
    assert len(fit.parts) == 1 and (fit.labels >= 0).mean() > 0.95


def test_outliers_are_labelled_minus_one():
    cloud = sample_composite(_two_parts(), 1200, noise=0.005, outliers=0.15, seed=8)
    fit = sqgrasp.fit.superquadrics(cloud.points)
    assert len(fit.parts) == 2 and _chamfer(_two_parts(), fit.object) < 0.015
    assert np.mean(fit.labels[cloud.outlier] == -1) > 0.6
    assert np.mean(fit.labels[~cloud.outlier] >= 0) > 0.95


def test_deterministic_and_invariant_to_frame_scale_and_order(two_part_fit):
    truth, cloud, base = two_part_fit
    again = sqgrasp.fit.superquadrics(cloud.points)
    np.testing.assert_array_equal(again.labels, base.labels)
    for a, b in zip(again.parts, base.parts):
        np.testing.assert_array_equal(a.shape.pose, b.shape.pose)
        assert (a.shape.e1, a.shape.e2) == (b.shape.e1, b.shape.e2)
    rng = np.random.default_rng(9)
    move = _random_pose(rng, 500.0)
    order = rng.permutation(len(cloud.points))
    moved = (cloud.points[order] @ move[:3, :3].T + move[:3, 3]) / 1000.0
    other = sqgrasp.fit.superquadrics(moved, units="m")
    assert len(other.parts) == len(base.parts)
    np.testing.assert_array_equal(other.labels, base.labels[order])
    back = CompositeObject(other.object.parts, pose=np.linalg.inv(move))
    for a, b in zip(back.parts, base.object.parts):  # the same parts, carried by the move
        np.testing.assert_allclose(a.pose[:3, 3], b.pose[:3, 3], atol=1e-6 * truth.extent)
        np.testing.assert_allclose(np.abs(a.pose[:3, :3].T @ b.pose[:3, :3]), np.eye(3), atol=1e-6)
        np.testing.assert_allclose(a.semi_axes, b.semi_axes, rtol=1e-6)
        assert (a.e1, a.e2) == pytest.approx((b.e1, b.e2), abs=1e-6)
    assert _chamfer(base.object, back) < 1e-3  # the metric's floor (equal surfaces, different samples)
    assert other.residual == pytest.approx(base.residual, rel=1e-4)


@pytest.mark.parametrize("kwargs, match", [
    ({"max_parts": 0}, "max_parts"), ({"max_parts": 2.5}, "max_parts"), ({"noise_floor": 0.0}, "noise_floor"),
    ({"outlier_ratio": 1.0}, "outlier_ratio"), ({"units": "inch"}, "units"), ({"min_part_fraction": 0.9}, "min_part_fraction"),
    ({"refine_rounds": -1}, "refine_rounds"), ({"seed": -1}, "seed"),
])
def test_bad_options_name_the_parameter(kwargs, match):
    pts = sample_composite(_two_parts(), 100, seed=0).points
    with pytest.raises((ValueError, TypeError), match=match):
        sqgrasp.fit.superquadrics(pts, **kwargs)


@pytest.mark.parametrize("points, match", [
    (np.ones((9, 3)), "at least 10 points"),
    (np.r_[np.random.default_rng(0).normal(size=(20, 3)), [[np.nan, 0.0, 0.0]]], "points must be finite"),
    (np.full((20, 3), 5.0), "points are all equal"),
    (np.c_[np.random.default_rng(0).normal(size=(30, 2)), np.zeros(30)], "points lie on a plane"),
    (np.zeros((20, 2)), "points must have shape"),
])
def test_bad_points_name_the_problem(points, match):
    with pytest.raises(ValueError, match=match):
        sqgrasp.fit.superquadrics(points)
