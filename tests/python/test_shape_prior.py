"""sqgrasp.shape_prior (issue 18): the any-axes learned prior -- its layout round-trips, its sampling protocol
is a function of its seed, its shipped model is small, versioned and reproducible, and plan uses it for
superquadrics with unequal semi-axes (fitted ones included) while the paper-layout prior stays as it was."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import sqgrasp
from sqgrasp.planning import (AXES_MODEL_PATH, DEFAULT_MODEL_PATH, build_axes_model, default_model,
                              learned_candidates, load_prior)
from sqgrasp.shape_prior import (AXES_FEATURE_NAMES, AXES_LAYOUT, AxesProtocol, axes_grasp_features,
                                 axes_shape_features, grasps_from_axes_features, select_rows)


@pytest.fixture(scope="module")
def hand():
    return sqgrasp.barrett_hand()


def test_the_layout_round_trips_on_unequal_axes() -> None:
    protocol = AxesProtocol(n_shapes=3, grasps_per_shape=40, seed=5)
    for i, sq in enumerate(protocol.shapes()):
        p, n, r, s = protocol.grasps(i, sq)
        X = axes_grasp_features(sq, p, r, s)
        assert X.shape == (40, len(AXES_FEATURE_NAMES)) == (40, 13)
        a = sq.semi_axes
        assert np.allclose(X[:, 2:5], a / a.max()) and np.allclose(X[:, 5], a.max() / 90.0)
        assert np.all(X[:, 6:9] >= 0.0)  # the protocol's grasps lie in the first octant, as the ascent's
        back = grasps_from_axes_features(sq, X)
        for got, want in zip(back, (p, n, r, s)):
            assert np.allclose(got, want, atol=1e-9)


def test_the_protocol_is_a_function_of_its_seed() -> None:
    a, b, c = AxesProtocol(4, 10, seed=1), AxesProtocol(4, 10, seed=1), AxesProtocol(4, 10, seed=2)
    sa, sb, sc = a.shapes(), b.shapes(), c.shapes()
    assert [repr(x) for x in sa] == [repr(x) for x in sb] != [repr(x) for x in sc]
    for sq in AxesProtocol(40, 1, seed=0).shapes():
        ax = sq.semi_axes
        assert 0.1 <= sq.e1 <= 2.0 and 0.1 <= sq.e2 <= 2.0
        assert 30.0 <= ax.max() <= 110.0 and np.all(ax >= 0.15 * ax.max() - 1e-9)
    assert np.array_equal(a.grasps(2, sa[2])[2], b.grasps(2, sb[2])[2])


def test_select_rows_takes_each_shapes_best_and_some_others() -> None:
    y = np.array([0.0, 0.5, 0.2, 0.0, 0.0, 0.1, 0.3, 0.0])
    g = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    rows = select_rows(y, g, n_best=1, n_random=1, seed=0)
    assert len(rows) == 4 and {1, 6} <= set(rows.tolist())
    assert sum(r < 4 for r in rows) == 2
    assert np.array_equal(rows, select_rows(y, g, n_best=1, n_random=1, seed=0))


def test_the_shipped_axes_prior_is_small_versioned_and_useful(hand) -> None:
    rbf, header = load_prior(AXES_MODEL_PATH)
    assert header["feature_layout"] == AXES_LAYOUT and header["learner"] == "gp"
    assert header["protocol"]["n_shapes"] == 120 and header["protocol"]["grasps_per_shape"] == 150
    assert rbf.n_features == 13 and AXES_MODEL_PATH.stat().st_size < 300_000
    assert default_model(AXES_LAYOUT) is default_model(AXES_LAYOUT) is not default_model()
    # the paper-layout prior is the file it was (its own test checks its contents)
    assert load_prior(DEFAULT_MODEL_PATH)[1]["feature_layout"] == "sqgrasp.table1.v1"
    # a shape of none of the protocol's draws: a flat box-like superquadric, 130 x 70 x 50 mm
    sq = sqgrasp.Superquadric(0.4, 0.6, axes=(65.0, 35.0, 25.0))
    c, predicted = learned_candidates(default_model(AXES_LAYOUT), sq, 5)
    q = sqgrasp.GraspTester(hand, sq).test_many(c.points, c.normals, c.rolls, c.spreads).quality
    assert np.allclose(sq.inside_outside(c.points), 1.0, atol=1e-6)
    rnd = sqgrasp.search.random_grasps(sqgrasp.GraspTester(hand, sq), 200, seed=0).evaluated.quality
    assert q.max() > np.quantile(rnd, 0.9), (q, np.quantile(rnd, 0.9))


def test_a_posed_shapes_candidates_are_the_unposed_ones_posed(hand) -> None:
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, [10.0, -20.0, 5.0]
    own = sqgrasp.Superquadric(0.7, 1.2, axes=(50.0, 40.0, 30.0))
    posed = sqgrasp.Superquadric(0.7, 1.2, axes=(50.0, 40.0, 30.0), pose=pose)
    a, pa = learned_candidates(default_model(AXES_LAYOUT), own, 3)
    b, pb = learned_candidates(default_model(AXES_LAYOUT), posed, 3)
    assert np.array_equal(pa, pb)
    assert np.allclose(b.points, a.points @ rot.T + pose[:3, 3]) and np.allclose(b.normals, a.normals @ rot.T)
    ra = sqgrasp.GraspTester(hand, own).test_many(a.points, a.normals, a.rolls, a.spreads)
    rb = sqgrasp.GraspTester(hand, posed).test_many(b.points, b.normals, b.rolls, b.spreads)
    assert np.allclose(np.einsum("ij,njk->nik", pose, ra.palm_pose), rb.palm_pose, atol=1e-6)  # palms included
    assert np.all(ra.status == rb.status)
    # epsilon's friction pyramids are laid out from the world axes: not exactly frame-invariant (~2 % here)
    assert np.allclose(ra.quality, rb.quality, rtol=0.05)


def test_plan_uses_the_axes_prior_for_unequal_axes_and_fitted_shapes(hand) -> None:
    box = sqgrasp.Superquadric(0.4, 0.6, axes=(65.0, 35.0, 25.0))
    g = sqgrasp.plan(box, hand, strategy="learned", seed=0)
    _, predicted = learned_candidates(default_model(AXES_LAYOUT), box, 5)
    assert [c["predicted_quality"] for c in g.candidates] == predicted.tolist()
    paper = sqgrasp.plan(sqgrasp.Superquadric(1.0, 0.3), hand, strategy="learned", seed=0)
    _, predicted = learned_candidates(default_model(), sqgrasp.Superquadric(1.0, 0.3), 5)
    assert [c["predicted_quality"] for c in paper.candidates] == predicted.tolist()  # equal axes: the paper's prior
    data = pytest.importorskip("pybullet_data")
    duck = sqgrasp.load_mesh(os.path.join(data.getDataPath(), "duck.obj"), units="m", scale=0.1)
    # a cloud's fit is planned on by the axes prior itself; a mesh by it when it is the model given (the
    # shipped default for meshes is the geometry prior, tests/python/test_geometry_prior.py)
    cloud = sqgrasp.PointCloud(*duck.sample_surface(1500, seed=2))
    g = sqgrasp.plan(cloud, hand, strategy="learned", seed=0)
    _, predicted = learned_candidates(default_model(AXES_LAYOUT), g.prior_shape, 5)
    assert g.prior_shape.feature_layout is None and g.tester.object is g.prior_shape
    assert [c["predicted_quality"] for c in g.candidates] == predicted.tolist()
    g = sqgrasp.plan(duck, hand, strategy="learned", seed=0, model=default_model(AXES_LAYOUT))
    _, predicted = learned_candidates(default_model(AXES_LAYOUT), g.prior_shape, 5)
    assert g.prior_shape.feature_layout is None
    assert [c["predicted_quality"] for c in g.candidates] == predicted.tolist() * 2  # keep, then project


def test_building_the_axes_prior_is_reproducible(tmp_path) -> None:
    a = build_axes_model(tmp_path / "a.npz", n_shapes=3, grasps_per_shape=40, n_best=8, n_random=2, threads=1)
    b = build_axes_model(tmp_path / "b.npz", n_shapes=3, grasps_per_shape=40, n_best=8, n_random=2, threads=2)
    ra, ha = load_prior(a)
    rb, hb = load_prior(b)
    assert np.array_equal(ra.centers, rb.centers) and np.array_equal(ra.coef, rb.coef) and ra.intercept == rb.intercept
    assert ha == hb and ha["n_train"] == len(ra.centers) <= 30


def test_bad_input_is_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match="deformed"):
        axes_shape_features(sqgrasp.Superquadric(1.0, 1.0, taper=(0.3, 0.0)))
    posed = sqgrasp.Superquadric(1.0, 1.0, axes=(40.0, 30.0, 20.0), pose=np.diag([1.0, -1.0, -1.0, 1.0]))
    with pytest.raises(ValueError, match="posed"):
        axes_grasp_features(posed, [[40.0, 0.0, 0.0]], [0.0], [0.0])
    with pytest.raises(TypeError, match="shape must be a sqgrasp.Superquadric"):
        axes_shape_features("box")
    with pytest.raises(ValueError, match="n_shapes"):
        AxesProtocol(n_shapes=0)
    with pytest.raises(ValueError, match="axis_share"):
        AxesProtocol(axis_share=(0.5, 1.5))
    with pytest.raises(ValueError, match="layout = 'x'"):
        default_model("x")
    bad = tmp_path / "bad.npz"
    header = {"format": "sqgrasp.rbf_prior", "format_version": 1, "feature_layout": AXES_LAYOUT}
    z = np.zeros((2, 9))
    np.savez(bad, header=np.array(json.dumps(header)), centers=z, coef=np.zeros(2), intercept=np.array(0.0),
             gamma=np.array(0.5), offset=np.zeros(9), scale=np.ones(9))
    with pytest.raises(ValueError, match=r"allowed \(n, 13\)"):
        load_prior(bad)
