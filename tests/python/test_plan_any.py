"""sqgrasp.plan (issue 18): one call plans the best grasp of a superquadric, a real mesh or a point cloud
with each strategy; the learned prior's transfer between frames; the shipped model; `sqgrasp plan --mesh`."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import sqgrasp
from sqgrasp.planning import (_MAX_ASCENT, DEFAULT_MODEL_PATH, STRATEGIES, default_model, learned_candidates, load_prior, palm_y,
                              transfer_roll, transfer_to_mesh)


def _pybullet(name: str) -> str:
    data = pytest.importorskip("pybullet_data", reason="real meshes come from pybullet_data: pip install 'sqgrasp[test]'")
    return os.path.join(data.getDataPath(), name)


@pytest.fixture(scope="module")
def hand():
    return sqgrasp.barrett_hand()


@pytest.fixture(scope="module")
def duck():
    return sqgrasp.load_mesh(_pybullet("duck.obj"), units="m", scale=0.1)


def test_the_shipped_prior_is_small_versioned_and_useful(hand, tmp_path) -> None:
    rbf, header = load_prior(DEFAULT_MODEL_PATH)
    assert header["feature_layout"] == "sqgrasp.table1.v1" and header["learner"] == "gp"
    assert header["n_train"] == 1215 and DEFAULT_MODEL_PATH.stat().st_size < 300_000
    assert rbf.n_features == 9 and default_model() is default_model()
    # the prior is worth seeding with: on the paper's shape (1, 0.3) its candidates hold (measured 0.44;
    # the paper's SVR gives 0.02 there)
    sq = sqgrasp.Superquadric(1.0, 0.3)
    c, predicted = learned_candidates(default_model(), sq, 5)
    q = sqgrasp.GraspTester(hand, sq).test_many(c.points, c.normals, c.rolls, c.spreads).quality
    assert q.max() > 0.3 and np.all(predicted > 0.2)
    bad = tmp_path / "bad.npz"
    np.savez(bad, header=np.array('{"format": "other"}'), centers=np.zeros((1, 9)))
    with pytest.raises(ValueError, match="not a sqgrasp prior"):
        load_prior(bad)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_every_strategy_on_a_paper_shape(hand, strategy) -> None:
    sq = sqgrasp.Superquadric(0.6, 0.5)
    g = sqgrasp.plan(sq, hand, strategy=strategy, budget=30, seed=1)
    assert g.strategy == strategy and g.fit is None
    assert g.simulations == (min(30, 5) if strategy == "learned" else 30)
    assert g.result.quality == g.simulated_quality and g.result.status == g.status  # the replay
    assert g.simulated_quality >= 0.0
    if strategy.startswith("learned"):
        assert g.prior_shape is sq and len(g.candidates) == 5
        assert all(c["transfer"] is None for c in g.candidates)
        best_candidate = max(c["simulated_quality"] for c in g.candidates)
        assert g.simulated_quality >= best_candidate  # seeds are never lost
    else:
        assert g.predicted_quality is None and g.candidates == []
    if strategy == "learned":
        # the first candidate is the paper's ascent on the prior (the planner's, at most _MAX_ASCENT steps),
        # simulated as plan_and_test simulates it; the others are the best-predicted training grasps, in order
        res = sqgrasp.plan_and_test(default_model(), 0.6, 0.5, candidates=1, max_iter=_MAX_ASCENT)
        assert g.candidates[0]["simulated_quality"] == pytest.approx(res.simulated_quality, abs=1e-9)
        assert g.candidates[0]["predicted_quality"] == pytest.approx(res.predicted_quality, abs=1e-9)
        later = [c["predicted_quality"] for c in g.candidates[1:]]
        assert later == sorted(later, reverse=True)
        assert g.simulated_quality == max(c["simulated_quality"] for c in g.candidates)


def test_the_shipped_prior_gives_way_where_it_is_wrong(hand) -> None:
    # on (0.6, 0.5) the paper-size prior's candidates simulate at 0.002 and below: learned+search must then
    # be the search itself, short of the 5 seeds' simulations only (it fell below search on 7/23 objects
    # when poor seeds took elite places)
    sq = sqgrasp.Superquadric(0.6, 0.5)
    for seed in (0, 1):
        both = sqgrasp.plan(sq, hand, strategy="learned+search", budget=100, seed=seed)
        alone = sqgrasp.plan(sq, hand, strategy="search", budget=100, seed=seed)
        assert max(c["simulated_quality"] for c in both.candidates) < 0.01
        assert np.array_equal(both.search.evaluated.points[5:], alone.search.evaluated.points[:95])
        assert both.simulated_quality >= alone.search.quality_at(95) > 0.2


def test_deterministic_and_thread_independent(hand) -> None:
    sq = sqgrasp.Superquadric(1.3, 0.2)
    a = sqgrasp.plan(sq, hand, budget=40, seed=2, threads=1)
    b = sqgrasp.plan(sq, hand, budget=40, seed=2, threads=2)
    assert a.simulated_quality == b.simulated_quality and np.array_equal(a.point, b.point) and a.roll == b.roll
    assert np.array_equal(a.search.evaluated.quality, b.search.evaluated.quality)


def test_roll_transfer_round_trips_and_keeps_the_palm() -> None:
    rng = np.random.default_rng(0)
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    n[0] = (0.0, 0.0, 1.0)  # a pole: the reference is object +X there
    r = rng.uniform(0, 2 * math.pi, 50)
    assert np.allclose(np.exp(1j * transfer_roll(n, r, np.eye(3), n)), np.exp(1j * r), atol=1e-12)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    r2 = transfer_roll(n, r, q, n @ q.T)
    assert np.allclose(palm_y(n @ q.T, r2), palm_y(n, r) @ q.T, atol=1e-12)  # the same palm, turned


def test_a_posed_superquadrics_candidates_grasp_as_the_unposed_ones(hand) -> None:
    # the planner's grasps on a turned, moved paper shape are the same grasps relative to the object:
    # palm poses agree through the pose and qualities agree
    t = np.eye(4)
    c, s = math.cos(0.7), math.sin(0.7)
    t[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    t[:3, 3] = (40.0, -20.0, 300.0)
    plain, posed = sqgrasp.Superquadric(1.0, 0.3), sqgrasp.Superquadric(1.0, 0.3, pose=t)
    model = default_model()
    a, pa = learned_candidates(model, plain, 3)
    b, pb = learned_candidates(model, posed, 3)
    assert np.array_equal(pa, pb)
    ra = sqgrasp.GraspTester(hand, plain).test_many(a.points, a.normals, a.rolls, a.spreads)
    rb = sqgrasp.GraspTester(hand, posed).test_many(b.points, b.normals, b.rolls, b.spreads)
    assert np.allclose(np.einsum("ij,njk->nik", t, ra.palm_pose), rb.palm_pose, atol=1e-6)
    assert np.all(ra.status == rb.status)
    # epsilon itself is not exactly frame-invariant: each contact's friction pyramid is laid out from the
    # world axes, so a turned object's pyramids are turned differently (about 1 % here, measured)
    assert np.allclose(ra.quality, rb.quality, rtol=0.03)


def test_transfer_to_a_mesh_moves_points_onto_it(duck) -> None:
    sq = sqgrasp.fit.superquadric(duck.sample_surface(1000, seed=0)[0]).shape
    cands, _ = learned_candidates(default_model(), sq, 5)
    kept = transfer_to_mesh(cands, duck, "keep")
    moved = transfer_to_mesh(cands, duck, "project")
    assert kept is cands
    # every projected point lies on the mesh (independently: the tests' brute-force point-triangle
    # distance) and on its line
    from reference_geometry import point_triangle_distance

    m = duck.mesh()
    tris = m.vertices[m.faces]
    assert max(float(point_triangle_distance(p[None], tris).min()) for p in moved.points) < 1e-6
    off = moved.points - cands.points
    assert np.allclose(np.cross(off, cands.normals), 0.0, atol=1e-6)
    assert np.all(np.linalg.norm(off, axis=1) > 1e-3)  # the fit is not the duck: every point moved
    assert np.allclose(np.linalg.norm(moved.normals, axis=1), 1.0)
    with pytest.raises(ValueError, match="mode"):
        transfer_to_mesh(cands, duck, "snap")


def test_a_real_mesh_plans_with_the_geometry_prior_and_no_fit(hand, duck) -> None:
    g = sqgrasp.plan(duck, hand, budget=40, seed=0)
    assert g.fit is None and g.prior_shape is None and g.simulations == 40
    assert [c["prior"] for c in g.candidates] == ["geometry"] * 10 and all(c["transfer"] is None for c in g.candidates)
    assert g.simulated_quality >= max(c["simulated_quality"] for c in g.candidates)
    assert g.result.quality == g.simulated_quality and g.tester.object is duck
    # the seeds are the geometry prior's, simulated first, and the same for any thread count
    seeds = g.search.evaluated[:10]
    from sqgrasp.geometry_prior import default_geometry_prior, geometry_candidates
    from sqgrasp.search import surface_pool

    want, predicted = geometry_candidates(default_geometry_prior(), g.tester, surface_pool(g.tester, seed=0), 10, seed=0)
    assert np.array_equal(seeds.points, want.points) and [c["predicted_quality"] for c in g.candidates] == list(predicted)
    one = sqgrasp.plan(duck, hand, budget=40, seed=0, threads=1)
    assert one.simulated_quality == g.simulated_quality and np.array_equal(one.point, g.point)
    learned = sqgrasp.plan(duck, hand, strategy="learned", budget=40, seed=0)
    assert learned.simulations == 10 and learned.simulated_quality == max(c["simulated_quality"] for c in g.candidates)


def test_a_real_mesh_plans_on_its_fit_with_a_given_model_and_both_transfers(hand, duck) -> None:
    g = sqgrasp.plan(duck, hand, budget=40, seed=0, model=default_model("sqgrasp.axes.v1"))
    assert g.fit is not None and g.prior_shape is g.fit.shape and g.simulations == 40
    assert [c["transfer"] for c in g.candidates] == ["keep"] * 5 + ["project"] * 5
    assert [c["prior"] for c in g.candidates] == ["superquadric"] * 10
    assert g.simulated_quality >= max(c["simulated_quality"] for c in g.candidates)
    assert g.result.quality == g.simulated_quality and g.tester.object is duck


def test_a_point_cloud_plans_end_to_end_on_a_real_object(hand, duck) -> None:
    # a cloud of the duck is fitted, planned on, and the grasp is then tested on the real duck
    points, normals = duck.sample_surface(1500, seed=3)
    g = sqgrasp.plan(sqgrasp.PointCloud(points, normals), hand, budget=40, seed=0)
    assert g.fit is not None and isinstance(g.tester.object, sqgrasp.Superquadric)
    ext = np.ptp(points, axis=0)
    assert np.all(np.abs(2 * np.sort(g.fit.shape.semi_axes) - np.sort(ext)) < 0.35 * ext.max())
    on_duck = sqgrasp.GraspTester(hand, duck).test(g.point, g.normal, g.roll, g.spread)
    assert on_duck.status in sqgrasp.STATUS_NAMES and np.isfinite(on_duck.quality)
    assert g.simulated_quality > 0.0


def test_a_composite_plans_with_the_learned_prior_on_its_outer_surface(hand) -> None:
    # any GraspObject plans with a prior: the geometry prior by default; a given model on a superquadric
    # fitted on the union's outer surface (its own sample_surface). Both search from that surface, so no
    # grasp starts on a part's face inside another part
    from sqgrasp.search import surface_pool

    t = np.eye(4)
    t[:3, 3] = (0.0, 0.0, 60.0)
    comp = sqgrasp.CompositeObject([sqgrasp.Superquadric(1.0, 1.0, axes=(40, 40, 40)),
                                    sqgrasp.Superquadric(0.5, 0.5, axes=(30, 30, 70), pose=t)])
    geo = sqgrasp.plan(comp, hand, budget=30, seed=0)
    assert geo.fit is None and [c["prior"] for c in geo.candidates] == ["geometry"] * 10 and geo.simulations == 30
    assert np.all(comp.inside_outside(geo.search.evaluated.points) >= 1.0 - 1e-6)
    g = sqgrasp.plan(comp, hand, budget=30, seed=0, model=default_model("sqgrasp.axes.v1"))
    assert g.fit is not None and g.tester.object is comp and g.simulations == 30
    assert [c["transfer"] for c in g.candidates] == ["keep"] * 5 + ["project"] * 5
    assert g.simulated_quality >= max(c["simulated_quality"] for c in g.candidates)
    want = sqgrasp.fit.superquadric(comp.sample_surface(2000, seed=0)[0], seed=0)
    assert g.fit.shape == want.shape and g.fit.residual == want.residual
    pool = surface_pool(g.tester, seed=0)
    assert np.all(comp.inside_outside(pool.points) >= 1.0 - 1e-6)  # on the union's surface, none inside a part
    assert np.allclose(np.linalg.norm(pool.normals, axis=1), 1.0)


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"strategy": "greedy"}, ValueError, "strategy"), ({"strategy": None}, ValueError, "strategy"),
    ({"budget": 0}, ValueError, "budget"), ({"budget": 1.5}, TypeError, "budget"),
    ({"seed": -1}, ValueError, "seed"), ({"candidates": 0}, ValueError, "candidates"),
])
def test_bad_arguments_are_refused(hand, kwargs, exc, match) -> None:
    with pytest.raises(exc, match=match):
        sqgrasp.plan(sqgrasp.Superquadric(1.0, 1.0), hand, **kwargs)


def test_bad_objects_are_refused(hand) -> None:
    with pytest.raises(TypeError, match="object must be"):
        sqgrasp.plan("mug.obj", hand)
    with pytest.raises(ValueError, match="at least 10 points"):
        sqgrasp.plan(np.zeros((3, 3)), hand)


def test_the_plan_command_on_a_mesh_file(tmp_path, capsys) -> None:
    from sqgrasp.cli import main

    png = tmp_path / "plan.png"
    assert main(["plan", "--mesh", _pybullet("objects/mug.obj"), "--units", "m", "--budget", "30",
                 "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert "learned+search, 30 simulations" in out and "the geometry prior on the mesh itself (10 seeds" in out
    assert png.stat().st_size > 1000
    assert main(["plan", "--mesh", _pybullet("objects/mug.obj"), "--units", "m", "--strategy", "nope"]) == 2
    assert "strategy = 'nope'" in capsys.readouterr().err
    assert main(["plan", "--budget", "10"]) == 2
    assert "plan needs MODEL --e1 E1 --e2 E2" in capsys.readouterr().err
