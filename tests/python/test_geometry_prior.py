"""The geometry prior (sqgrasp.geometry_prior, issue 18): its features against an independent numpy
reading of the layout and the tester's own palm frame, its trees against scikit-learn's, the shipped file,
its candidates and screen on real meshes, its build."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

import sqgrasp
from sqgrasp import geometry_prior as gp
from sqgrasp.planning import palm_y
from sqgrasp.search import GraspCandidates, random_grasps, surface_pool


def _pybullet(name: str) -> str:
    data = pytest.importorskip("pybullet_data", reason="real meshes come from pybullet_data: pip install 'sqgrasp[test]'")
    return os.path.join(data.getDataPath(), name)


@pytest.fixture(scope="module")
def hand():
    return sqgrasp.barrett_hand()


@pytest.fixture(scope="module")
def mug():
    return sqgrasp.load_mesh(_pybullet("objects/mug.obj"), units="m")


def _numpy_features(cloud, center, extent, g: GraspCandidates) -> np.ndarray:
    """The layout sqgrasp.handframe.v1 read from its description, in numpy: every point in every grasp's
    palm frame at once, cells by floor, moments about the mean."""
    z = -g.normals
    y = palm_y(g.normals, g.rolls)
    rot = np.stack([np.cross(y, z), y, z], axis=1)
    loc = np.einsum("nij,nkj->nki", rot, cloud[None] - g.points[:, None])  # (N, K, 3)
    ix = np.floor((loc[..., 0] + 110) / 220 * 4)
    iy = np.floor((loc[..., 1] + 110) / 220 * 8)
    iz = np.floor((loc[..., 2] + 50) / 240 * 6)
    inside = (ix >= 0) & (ix < 4) & (iy >= 0) & (iy < 8) & (iz >= 0) & (iz < 6)
    rows = []
    for i in range(len(g)):
        occ = np.zeros(192)
        cell = ((ix[i] * 8 + iy[i]) * 6 + iz[i])[inside[i]].astype(int)
        np.add.at(occ, cell, 1.0)
        pts = loc[i][inside[i]]
        c = rot[i] @ (center - g.points[i])
        mean = pts.mean(axis=0) if len(pts) else np.zeros(3)
        sd = pts[:, :2].std(axis=0) if len(pts) else np.zeros(2)
        cov = np.mean((pts[:, 0] - mean[0]) * (pts[:, 1] - mean[1])) if len(pts) else 0.0
        foot = (np.abs(loc[i, :, 0]) < 45) & (np.abs(loc[i, :, 1]) < 45)
        standoff = loc[i, foot, 2].min() if foot.any() else 0.0
        rows.append(np.concatenate([occ / len(cloud), c, [math.hypot(c[0], c[1]), math.cos(g.spreads[i]),
                                                          math.sin(g.spreads[i]), extent], mean, sd,
                                    [cov / 1e3, len(pts) / len(cloud), standoff]]))
    return np.array(rows)


def test_features_match_an_independent_reading_of_the_layout(hand, mug) -> None:
    tester = sqgrasp.GraspTester(hand, mug)
    pool = surface_pool(tester, size=2000, seed=1)
    g = random_grasps(tester, 1, seed=0, pool=pool)  # only to borrow the pool's draw; the grasps come next
    rng = np.random.default_rng(4)
    idx = rng.integers(0, len(pool.points), 60)
    normals = pool.normals[idx].copy()
    normals[:2] = [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]  # the poles, where the roll reference is object +X
    grasps = GraspCandidates(pool.points[idx], normals, rng.uniform(0, 2 * np.pi, 60), rng.uniform(0, np.pi / 2, 60))
    cloud = gp._cloud(pool)
    got = gp.hand_frame_features(cloud, tester.object_center, pool.extent, grasps)
    want = _numpy_features(cloud, tester.object_center, pool.extent, grasps)
    assert got.shape == (60, gp.N_FEATURES) and g.simulations == 1
    assert np.allclose(got, want, rtol=1e-9, atol=1e-6)
    assert got[:, :192].sum(axis=1).max() <= 1.0 + 1e-12 and got[:, 192 + 13].max() > 0.2  # shares of the cloud


def test_the_feature_frame_is_the_testers_palm_frame(hand, mug) -> None:
    # the palm's orientation after the approach is the surface grasp's (the approach only translates it)
    tester = sqgrasp.GraspTester(hand, mug)
    pool = surface_pool(tester, size=500, seed=2)
    rng = np.random.default_rng(0)
    for i in rng.integers(0, len(pool.points), 5):
        roll = float(rng.uniform(0, 2 * np.pi))
        r = tester.test(pool.points[i], pool.normals[i], roll, 0.3)
        rot = np.asarray(r.palm_pose)[:3, :3]
        y = palm_y(pool.normals[i:i + 1], [roll])[0]
        assert np.allclose(rot[:, 2], -pool.normals[i], atol=1e-9) and np.allclose(rot[:, 1], y, atol=1e-9)


def test_the_trees_predict_as_scikit_learn(tmp_path) -> None:
    from sklearn.ensemble import HistGradientBoostingRegressor

    rng = np.random.default_rng(0)
    X = rng.normal(size=(3000, gp.N_FEATURES))
    y = np.sin(X[:, 0]) + X[:, 5] * X[:, 7] + 0.1 * rng.normal(size=3000)
    model = HistGradientBoostingRegressor(max_iter=40, max_leaf_nodes=15, early_stopping=False, random_state=0).fit(X, y)
    arrays = gp._tree_arrays(model)
    header = {"format": gp.PRIOR_FORMAT, "format_version": gp.PRIOR_FORMAT_VERSION,
              "feature_layout": gp.HANDFRAME_LAYOUT, "n_features": gp.N_FEATURES}
    path = tmp_path / "trees.npz"
    np.savez(path, header=np.array(json.dumps(header)), **arrays)
    prior = gp.load_geometry_prior(path)
    Xt = rng.normal(size=(500, gp.N_FEATURES))
    assert np.allclose(prior.predict(Xt), model.predict(Xt), rtol=0, atol=1e-12)
    assert prior.trees.n_trees == 40


def test_a_file_of_another_kind_is_refused(tmp_path) -> None:
    bad = tmp_path / "bad.npz"
    np.savez(bad, header=np.array('{"format": "sqgrasp.rbf_prior"}'), centers=np.zeros((1, 9)))
    with pytest.raises(ValueError, match="not a sqgrasp geometry prior"):
        gp.load_geometry_prior(bad)
    arrays = {k: np.zeros(1) for k in ("feature", "threshold", "left", "right", "value", "roots", "baseline")}
    header = {"format": gp.PRIOR_FORMAT, "format_version": 1, "feature_layout": "sqgrasp.table1.v1", "n_features": 9}
    np.savez(bad, header=np.array(json.dumps(header)), **arrays)
    with pytest.raises(ValueError, match="feature_layout 'sqgrasp.table1.v1'"):
        gp.load_geometry_prior(bad)
    header.update(feature_layout=gp.HANDFRAME_LAYOUT, n_features=gp.N_FEATURES)
    np.savez(bad, header=np.array(json.dumps(header)), **arrays)
    with pytest.raises(ValueError, match="baseline a scalar"):
        gp.load_geometry_prior(bad)
    arrays["baseline"] = np.array(0.0)
    arrays["feature"] = np.array([5], dtype=np.int32)  # a split with no children
    np.savez(bad, header=np.array(json.dumps(header)), **arrays)
    with pytest.raises(ValueError, match="no valid trees: .*child"):
        gp.load_geometry_prior(bad)


def test_the_shipped_prior_is_small_versioned_and_ranks_real_grasps(hand, mug) -> None:
    prior = gp.default_geometry_prior()
    assert prior is gp.default_geometry_prior() and gp.GEOMETRY_PRIOR_PATH.stat().st_size < 400_000
    h = prior.header
    assert h["feature_layout"] == gp.HANDFRAME_LAYOUT and h["training"]["random_urdfs"] == [10, 129]
    assert h["training"]["rows"] == 600_000
    # on a mesh it never saw (the mug), its best 10 of 4,000 against 200 random grasps: measured medians
    # 0.22 against 0.05 (the mug's best of 10,000 random grasps is 0.39)
    tester = sqgrasp.GraspTester(hand, mug)
    pool = surface_pool(tester, seed=0)
    seeds, predicted = gp.geometry_candidates(prior, tester, pool, 10, seed=0)
    q = tester.test_many(seeds.points, seeds.normals, seeds.rolls, seeds.spreads).quality
    rnd = random_grasps(tester, 200, seed=5, pool=pool).evaluated.quality
    assert np.median(q) > 2 * np.median(rnd) and q.max() > np.quantile(rnd, 0.95)


def test_candidates_are_the_best_predicted_and_spread_out(hand, mug) -> None:
    prior = gp.default_geometry_prior()
    tester = sqgrasp.GraspTester(hand, mug)
    pool = surface_pool(tester, seed=0)
    seeds, predicted = gp.geometry_candidates(prior, tester, pool, 8, n_candidates=500, seed=3)
    again, _ = gp.geometry_candidates(prior, tester, pool, 8, n_candidates=500, seed=3)
    assert len(seeds) == 8 and np.array_equal(seeds.points, again.points) and np.array_equal(seeds.rolls, again.rolls)
    assert np.all(np.diff(predicted) <= 0) and np.allclose(prior.screen(tester, pool)(seeds), predicted)
    for i in range(8):
        for j in range(i):
            far = np.linalg.norm(seeds.points[i] - seeds.points[j]) > 0.1 * pool.extent
            turned = abs(math.remainder(seeds.rolls[i] - seeds.rolls[j], 2 * math.pi)) > 0.6
            assert far or turned
    # k = 1 keeps the prediction's maximum over the same draws
    best, p1 = gp.geometry_candidates(prior, tester, pool, 1, n_candidates=500, seed=3)
    assert np.array_equal(best.points[0], seeds.points[0]) and p1[0] == predicted[0]
    with pytest.raises(ValueError, match="n_candidates"):
        gp.geometry_candidates(prior, tester, pool, 8, n_candidates=4)


def test_a_small_build_writes_a_prior_that_loads(tmp_path) -> None:
    pytest.importorskip("pybullet_data", reason="the training objects come from pybullet_data")
    data = tmp_path / "rows"
    path = gp.build_geometry_prior(tmp_path / "p.npz", data=data, urdfs=range(10, 12), superquadrics=1, grasps=60,
                                   threads=2, progress=False)
    prior = gp.load_geometry_prior(path)
    assert prior.header["training"]["rows"] == 180 and len(list(data.iterdir())) == 3
    again = gp.build_geometry_prior(tmp_path / "q.npz", data=data, urdfs=range(10, 12), superquadrics=1, grasps=60,
                                    progress=False)  # resumed from the rows kept: the same trees
    assert np.array_equal(gp.load_geometry_prior(again).predict(np.zeros((2, gp.N_FEATURES))),
                          prior.predict(np.zeros((2, gp.N_FEATURES))))
    with pytest.raises(ValueError, match="at least one training object"):
        gp.build_geometry_prior(tmp_path / "r.npz", urdfs=range(0), superquadrics=0)
