"""Planning with any learner (issue 21) through the public path: sqgrasp.plan_grasps, plan_and_test and
`sqgrasp plan MODEL` take a gp, gbt, mlp or two-stage model as they take the paper's SVR."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

import sqgrasp
from sqgrasp import learn, learners, planner, sampling
from sqgrasp.cli import main


@pytest.fixture(scope="module")
def models() -> dict[str, object]:
    """gp, gbt and mlp fitted on 400 grasps of the paper's protocol with a smooth stand-in quality."""
    X = sampling.paper_protocol(seed=0).sample().features()
    X = X[np.random.default_rng(1).choice(len(X), 400, replace=False)]
    y = 0.25 * np.exp(-3.0 * (X[:, 4] - 0.6) ** 2) * (0.6 + 0.4 * X[:, 8]) + 0.03 * X[:, 0]
    fast = {"gp": {"max_train": 400}, "gbt": {"max_iter": 40}, "mlp": {"max_iter": 200}}
    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")  # the MLP's short run does not converge
        return {name: learn.make_learner(name, **kw).fit(X, y) for name, kw in fast.items()}


@pytest.fixture(autouse=True)
def one_thread():
    with threadpool_limits(1):
        yield


def test_gp_plans_as_its_expansion(models) -> None:
    """A GP is planned exactly as the paper plans an RBF expansion: the same grasps, bit for bit."""
    gp = models["gp"]
    a = sqgrasp.plan_grasps(gp, 0.6, 0.5, 3)
    b = sqgrasp.plan_grasps(gp.expansion(), 0.6, 0.5, 3)
    assert len(a) == len(b) >= 1
    for ga, gb in zip(a, b):
        np.testing.assert_array_equal(ga.features, gb.features)
        assert ga.predicted_quality == gb.predicted_quality
    assert a[0].predicted_quality == pytest.approx(float(gp.predict(a[0].features[None])[0]), abs=1e-9)


@pytest.mark.parametrize("name", ["gbt", "mlp"])
def test_learner_without_expansion_plans_from_its_best_seed(models, name) -> None:
    m = models[name]
    grasps = sqgrasp.plan_grasps(m, 0.6, 0.5, 4, n_seeds=500)
    assert 1 <= len(grasps) <= 4
    pred = [g.predicted_quality for g in grasps]
    assert pred == sorted(pred, reverse=True)
    for g in grasps:  # the predicted quality is the model's at the planned grasp, a valid one
        assert g.predicted_quality == pytest.approx(float(m.predict(g.features[None])[0]), abs=1e-9)
        np.testing.assert_allclose(g.features[2:], planner.project_grasp_part(g.features[2:]), atol=1e-12)
    # Brute force: no seed predicts more than the best plan (the ascent from the best seed never goes down).
    seeds = planner.octant_seeds(500, 0)
    full = np.column_stack([np.full((500, 2), [0.6, 0.5]), seeds])
    assert float(m.predict(full).max()) <= grasps[0].predicted_quality + 1e-12
    one = learners.plan_grasp_any(m, 0.6, 0.5, n_seeds=500)
    np.testing.assert_array_equal(one.features, sqgrasp.plan_grasp(m, 0.6, 0.5, n_seeds=500).features)


def test_bad_models() -> None:
    with pytest.raises(ValueError, match="not fitted"):
        sqgrasp.plan_grasps(learn.make_learner("gbt"), 0.6, 0.5)
    with pytest.raises(TypeError, match="must be a fitted sqgrasp learner"):
        sqgrasp.plan_grasps("model.joblib", 0.6, 0.5)
    X = np.random.default_rng(0).uniform(size=(60, 5))
    five = learn.make_learner("gbt", max_iter=5).fit(X, X[:, 0])
    with pytest.raises(ValueError, match="takes 5 features"):
        sqgrasp.plan_grasps(five, 0.6, 0.5)
    with pytest.raises(ValueError, match="n_seeds"):
        sqgrasp.plan_grasps(learn.make_learner("gbt"), 0.6, 0.5, n_seeds=0)


@pytest.mark.parametrize("name", ["gp", "gbt"])
def test_cli_plans_with_any_learner(models, name, tmp_path, capsys) -> None:
    """`sqgrasp plan MODEL` with a gp or gbt file: the grasps plan_grasps gives, and with --simulate the
    qualities the tester gives them."""
    path = learn.save_model(models[name], tmp_path / f"{name}.joblib")
    assert main(["plan", str(path), "--e1", "0.6", "--e2", "0.5", "--candidates", "3", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    expected = sqgrasp.plan_grasps(models[name], 0.6, 0.5, 3)
    assert [r["predicted_quality"] for r in rows] == [g.predicted_quality for g in expected]
    assert rows[0]["chosen"] and sum(r["chosen"] for r in rows) == 1  # unsimulated: the best predicted
    np.testing.assert_allclose([r["point_mm"] for r in rows], [g.point for g in expected], rtol=0, atol=1e-9)
    assert main(["plan", str(path), "--e1", "0.6", "--e2", "0.5", "--candidates", "3", "--simulate", "--json"]) == 0
    sim = json.loads(capsys.readouterr().out)
    tester = planner.default_tester_factory(0.6, 0.5)
    for r, g in zip(sim, expected):
        assert r["status"] in sqgrasp.STATUS_NAMES
        assert r["simulated_quality"] == tester.test(g.point, g.normal, g.roll, g.spread).quality
    assert sum(r["chosen"] for r in sim) == 1
    chosen = next(r for r in sim if r["chosen"])
    assert chosen["simulated_quality"] == max(r["simulated_quality"] for r in sim)
    assert main(["plan", str(path), "--e1", "0.6", "--e2", "0.5"]) == 0
    assert "<- chosen" in capsys.readouterr().out


def test_plan_and_test_with_a_learner(models) -> None:
    res = sqgrasp.plan_and_test(models["gbt"], 1.0, 0.3, candidates=2)
    assert 1 <= len(res.candidates) <= 2 and res.simulated_quality == max(c.simulated_quality for c in res.candidates)
