"""Active learning (issue 21): deterministic for a seed, the acquisition it claims, the random baseline, the
simulator pool, bad input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from sqgrasp import active, learn, sampling


def quality(X: np.ndarray) -> np.ndarray:
    """A smooth stand-in for simulated quality, zero (no force closure) over part of the sphere."""
    q = 0.3 * np.exp(-4.0 * (X[:, 4] - 0.7) ** 2) * (0.6 + 0.4 * X[:, 8]) + 0.02 * X[:, 0]
    return np.where(X[:, 2] > 0.7, 0.0, q)


@pytest.fixture(scope="module")
def pool() -> tuple[np.ndarray, np.ndarray]:
    X = sampling.paper_protocol(seed=0).sample().features()[::12]  # 1,200 grasps, 9 shapes
    return X, quality(X)


GP = {"max_train": 400, "n_restarts_optimizer": 0}


def run(X, y, **kw):
    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")
        args = {"initial": 60, "batch": 40, "budget": 140, "learner_params": GP, "seed": 0, **kw}
        return active.active_learning(X, active.dataset_pool(y), **args)


def test_deterministic_for_a_seed(pool) -> None:
    X, y = pool
    a = run(X, y, strategy="ucb")
    b = run(X, y, strategy="ucb")
    np.testing.assert_array_equal(a.order, b.order)
    np.testing.assert_array_equal(a.labels, y[a.order])
    np.testing.assert_array_equal(a.model.predict(X[:50]), b.model.predict(X[:50]))
    assert len(a.order) == 140 and len(np.unique(a.order)) == 140
    assert [c["n_simulated"] for c in a.curve] == [60, 100, 140]
    c = run(X, y, strategy="ucb", seed=1)
    assert not np.array_equal(np.sort(a.order[:60]), np.sort(c.order[:60]))


def test_ucb_picks_the_highest_bound(pool) -> None:
    """Brute force: refit on the initial grasps and rank every other pool grasp by mean + beta * std."""
    X, y = pool
    r = run(X, y, strategy="ucb", budget=100, beta=1.5)
    first = r.order[:60]
    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")
        gp = learn.make_learner("gp", **GP).fit(X[first], y[first])
    rest = np.setdiff1d(np.arange(len(X)), first)
    ucb = gp.predict(X[rest]) + 1.5 * gp.predict_std(X[rest])
    expected = rest[np.argsort(-ucb, kind="stable")[:40]]
    assert set(r.order[60:].tolist()) == set(expected.tolist())


def test_random_baseline_shares_the_initial_draw(pool) -> None:
    X, y = pool
    u = run(X, y, strategy="ucb")
    r = run(X, y, strategy="random")
    np.testing.assert_array_equal(u.order[:60], r.order[:60])  # the same start, then they differ
    assert not np.array_equal(u.order, r.order)
    e = run(X, y, strategy="ei", budget=100)
    assert len(e.order) == 100


def test_balance_shapes_splits_each_batch_evenly(pool) -> None:
    X, y = pool
    r = run(X, y, strategy="ucb", batch=45, budget=150, balance_shapes=True)
    for lo in (60, 105):
        _, counts = np.unique(X[r.order[lo:lo + 45], :2], axis=0, return_counts=True)
        assert len(counts) == 9 and np.all(counts == 5)
    plain = run(X, y, strategy="ucb", batch=45, budget=150)
    np.testing.assert_array_equal(plain.order[:60], r.order[:60])


def test_positive_training_and_evaluate(pool) -> None:
    X, y = pool
    seen = []
    r = run(X, y, strategy="std", train_on="positive", evaluate=lambda m, n: seen.append(n) or {"n_eval": n})
    assert seen == [60, 100, 140] and [c["n_eval"] for c in r.curve] == seen
    assert all(c["n_fitted"] == int(np.count_nonzero(r.labels[:c["n_simulated"]] > 0)) for c in r.curve)


def test_bad_input(pool) -> None:
    X, y = pool
    sim = active.dataset_pool(y)
    with pytest.raises(ValueError, match="strategy = 'greedy'"):
        active.active_learning(X, sim, strategy="greedy")
    with pytest.raises(ValueError, match="needs a learner with predict_std"):
        active.active_learning(X, sim, strategy="ucb", learner="gbt", budget=400)
    with pytest.raises(ValueError, match="budget"):
        active.active_learning(X, sim, initial=100, budget=50)
    with pytest.raises(ValueError, match="batch"):
        active.active_learning(X, sim, batch=0, budget=400)
    with pytest.raises(ValueError, match="beta"):
        active.active_learning(X, sim, beta=-1.0, budget=400)
    with pytest.raises(ValueError, match="train_on"):
        active.active_learning(X, sim, train_on="worst", budget=400)
    with pytest.raises(ValueError, match="n_best"):
        active.active_learning(X, sim, train_on="best", n_best=0, budget=400)
    with pytest.raises(ValueError, match="diversity"):
        active.active_learning(X, sim, diversity=-0.1, budget=400)
    with pytest.raises(ValueError, match="length_scale"):
        active.active_learning(X, sim, learner_params={"length_scale": 0.0}, budget=400)
    with pytest.raises(TypeError, match="simulate must be callable"):
        active.active_learning(X, y, budget=400)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="returned 3 qualities"):
        active.active_learning(X, lambda idx: np.zeros(3), initial=10, budget=20, batch=10, strategy="random",
                               learner="gbt")


def _per_shape_best(X, q, n):
    """The best n of each shape by brute force: a set of row positions of q."""
    keys = [tuple(r) for r in X[:, :2]]
    out = set()
    for k in set(keys):
        rows = [i for i in range(len(q)) if keys[i] == k]
        out |= set(sorted(rows, key=lambda i: (-q[i], i))[:n])
    return out


def test_best_training_and_per_shape_expected_improvement(pool) -> None:
    """train_on="best" fits on the best 4 of each shape simulated; "ei" improves on each shape's own best.
    Brute force: refit on those rows and rank the rest of the pool by that expected improvement."""
    from scipy.stats import norm

    X, y = pool
    r = run(X, y, strategy="ei", train_on="best", n_best=4, budget=100)
    first = r.order[:60]
    top = sorted(_per_shape_best(X[first], y[first], 4))
    assert r.curve[0]["n_fitted"] == len(top) < 60
    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")
        gp = learn.make_learner("gp", **GP).fit(X[first[top]], y[first[top]])
    rest = np.setdiff1d(np.arange(len(X)), first)
    best = {}
    for i in first:
        best[tuple(X[i, :2])] = max(best.get(tuple(X[i, :2]), 0.0), y[i])
    b = np.array([best.get(tuple(row), 0.0) for row in X[rest, :2]])
    mu, sd = gp.predict(X[rest]), gp.predict_std(X[rest])
    ei = (mu - b) * norm.cdf((mu - b) / sd) + sd * norm.pdf((mu - b) / sd)
    expected = rest[np.argsort(-ei, kind="stable")[:40]]
    assert set(r.order[60:].tolist()) == set(expected.tolist())


def test_diversity_spreads_a_batch(pool) -> None:
    X, y = pool

    def closest(order):
        b = X[order[60:100]]
        d = np.sqrt(((b[:, None, :] - b[None, :, :]) ** 2).sum(-1))
        return d[np.triu_indices(len(b), 1)].min()

    plain = run(X, y, strategy="ucb", budget=100)
    spread = run(X, y, strategy="ucb", budget=100, diversity=0.3)
    assert closest(plain.order) < 0.3 <= closest(spread.order)  # UCB alone clusters; diversity keeps 0.3 apart
    np.testing.assert_array_equal(plain.order[:60], spread.order[:60])
    assert spread.settings["diversity"] == 0.3


def test_random_strategy_with_any_learner(pool) -> None:
    X, y = pool
    r = run(X, y, strategy="random", learner="gbt", learner_params={"max_iter": 20})
    assert len(r.order) == 140 and type(r.model).__name__ == "GBTLearner"


def test_simulator_pool_matches_the_tester() -> None:
    import sqgrasp
    from sqgrasp import Superquadric

    p = active.SimulatorPool([(1.0, 0.3), (0.6, 0.5)], n_per_shape=6, seed=2, threads=1)
    assert p.X.shape == (12, 9) and len(p) == 12
    assert np.all(p.params[:, 2:4] >= 0) and np.all(p.params[:, 2:4] <= np.pi / 2 + 1e-12)  # the octant
    q = p(np.array([7, 1, 0]))
    assert p.n_simulated == 3
    for i, v in zip((7, 1, 0), q):
        e1, e2, eta, omega, roll, spread = p.params[i]
        sq = Superquadric(e1, e2)
        t = sqgrasp.GraspTester(sqgrasp.barrett_hand(), sq.mesh(), object_material="metal")
        assert t.test(sq.surface_point(eta, omega), sq.normal(eta, omega), roll, spread).quality == v
    from sqgrasp.features import features_from_angles

    np.testing.assert_array_equal(p.X, features_from_angles(*p.params.T))
    with pytest.raises(ValueError, match="e1"):
        active.SimulatorPool([(0.0, 1.0)])
