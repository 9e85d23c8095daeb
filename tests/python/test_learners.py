"""Pluggable learners (issue 21): the registry, scikit-learn conventions, exact gradients against finite
differences, model files, train_model / `sqgrasp train --learner`, shape-grouped CV."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from sqgrasp import learn, learners, model_selection, sampling
from sqgrasp.cli import main


def synthetic_quality(X: np.ndarray) -> np.ndarray:
    """A smooth stand-in for simulated quality (zero on a part of the sphere, as force closure would be)."""
    q = (0.25 * np.exp(-3.0 * (X[:, 4] - 0.6) ** 2) * (0.6 + 0.4 * X[:, 8]) * (0.8 + 0.2 * X[:, 5])
         + 0.03 * X[:, 0] - 0.02 * X[:, 1])
    return q


@pytest.fixture(scope="module")
def data() -> tuple[np.ndarray, np.ndarray]:
    X = sampling.paper_protocol(seed=0).sample().features()
    y = synthetic_quality(X) + np.random.default_rng(0).normal(0.0, 0.005, len(X))
    return X, np.where(X[:, 2] > 0.6, 0.0, np.maximum(y, 1e-4))


@pytest.fixture(scope="module")
def small(data) -> tuple[np.ndarray, np.ndarray]:
    X, y = data
    rows = np.random.default_rng(1).choice(len(X), 400, replace=False)
    return X[rows], y[rows]


@pytest.fixture(autouse=True)
def one_thread():
    """The trees and BLAS on one thread: the machine is small and shared, and oversubscription is slow."""
    with threadpool_limits(1):
        yield


FAST = {"svr": {}, "gp": {"max_train": 400}, "gbt": {"max_iter": 40}, "mlp": {"max_iter": 200},
        "two_stage": {"regressor": "mlp", "regressor_params": {"max_iter": 200}, "classifier_params": {"max_iter": 200}},
        "nearest_shape": {}}


@pytest.fixture(scope="module")
def fitted(small) -> dict[str, object]:
    X, y = small
    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")  # ConvergenceWarning of the short MLP runs
        return {name: learners.make_learner(name, **FAST[name]).fit(X, y) for name in learners.learner_names()}


def test_registry() -> None:
    assert learn.learners() == ("svr", "gp", "gbt", "mlp", "two_stage", "nearest_shape")
    assert type(learn.make_learner("svr")) is learn.GraspQualityModel
    assert learn.make_learner("svr").get_params() == learn.GraspQualityModel().get_params()
    for name in learn.learners():
        m = learn.make_learner(name)
        assert learners.learner_name(m) == name and isinstance(m, learners.Learner)
        assert type(m).gradient_kind in ("exact", "finite_difference")
    assert learners.GBTLearner.gradient_kind == "finite_difference"
    assert learn.make_learner("gbt", max_iter=7).max_iter == 7


@pytest.mark.parametrize("name, kwargs, match", [
    ("boost", {}, "learner = 'boost' is not known"),
    ("gp", {"length_scale": -1.0}, "length_scale"),
    ("gp", {"max_train": 0}, "max_train"),
    ("gbt", {"max_iter": 0}, "max_iter"),
    ("gbt", {"learning_rate": float("nan")}, "learning_rate"),
    ("mlp", {"activation": "sigmoid"}, "activation"),
    ("mlp", {"hidden_layer_sizes": (0,)}, "hidden_layer_sizes"),
    ("mlp", {"depth": 3}, "no parameter"),
    ("svr", {"C": 0.0}, "C"),
    ("two_stage", {"regressor": "two_stage"}, "regressor"),
    ("two_stage", {"regressor": "gp", "regressor_params": {"noise_level": 0.0}}, "noise_level"),
    ("two_stage", {"classifier": "svm"}, "classifier"),
    ("nearest_shape", {"n_shapes": 0}, "n_shapes"),
    ("nearest_shape", {"n_neighbors": 0}, "n_neighbors"),
    ("nearest_shape", {"n_shape": -1}, "n_shape"),
])
def test_bad_hyperparameters(name, kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        learn.make_learner(name, **kwargs)


def test_bad_types() -> None:
    with pytest.raises(TypeError, match="optimize"):
        learn.make_learner("gp", optimize="yes")
    with pytest.raises(TypeError, match="max_iter"):
        learn.make_learner("gbt", max_iter=2.5)
    with pytest.raises(TypeError, match="learner must be a name"):
        learn.make_learner(3)  # type: ignore[arg-type]


@pytest.mark.parametrize("name, kwargs", [
    ("gp", {"optimize": False}),
    ("gp", {"max_train": 15}),  # learns its kernel, on a random subset of 15 of each check's rows
    ("gbt", {"max_iter": 5, "max_leaf_nodes": 8}),
    ("mlp", {"max_iter": 50}),
    ("two_stage", {"regressor": "gp", "regressor_params": {"optimize": False}, "classifier_params": {"max_iter": 50}}),
    ("two_stage", {"regressor": "gbt", "regressor_params": {"max_iter": 30}, "classifier": "gbt",
                   "classifier_params": {"max_iter": 30}}),
    ("nearest_shape", {}),
    ("nearest_shape", {"n_shapes": 3, "n_neighbors": 2}),
])
def test_check_estimator(name, kwargs) -> None:
    from sklearn.utils.estimator_checks import check_estimator

    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")
        check_estimator(learn.make_learner(name, **kwargs))


@pytest.mark.parametrize("name", ["svr", "gp", "mlp", "two_stage"])
def test_exact_gradients_match_finite_differences(fitted, data, name) -> None:
    X, _ = data
    m = fitted[name]
    assert type(m).gradient_kind == "exact"
    x = X[np.random.default_rng(2).choice(len(X), 40, replace=False)] + 0.01  # off the training rows
    v, g = m.value_and_gradient(x)
    np.testing.assert_allclose(v, m.predict(x), rtol=0, atol=1e-10)
    h = 1e-5
    for j in range(x.shape[1]):
        e = np.zeros(x.shape[1])
        e[j] = h
        fd = (m.predict(x + e) - m.predict(x - e)) / (2 * h)
        np.testing.assert_allclose(g[:, j], fd, rtol=1e-4, atol=1e-6 * max(1.0, np.abs(fd).max()))


def test_declared_finite_differences(fitted, data) -> None:
    X, y = data
    m = fitted["gbt"]
    v, g = m.value_and_gradient(X[:20])
    v2, g2 = learners.finite_difference_gradient(m.predict, X[:20], m.fd_step)
    np.testing.assert_array_equal(v, m.predict(X[:20]))
    np.testing.assert_array_equal(g, g2)
    ts = learn.make_learner("two_stage", classifier="gbt", regressor="gbt", regressor_params={"max_iter": 10},
                            classifier_params={"max_iter": 10}).fit(X[:300], y[:300])
    assert ts.gradient_kind_ == "finite_difference"
    np.testing.assert_array_equal(ts.value_and_gradient(X[:5])[1],
                                  learners.finite_difference_gradient(ts.predict, X[:5], ts.fd_step)[1])


def test_gp_expansion_and_std(fitted, small) -> None:
    X, y = small
    gp = fitted["gp"]
    np.testing.assert_allclose(gp.expansion().value(X), gp.predict(X), atol=1e-10)
    s_train = gp.predict_std(X[:50])
    far = X[:50].copy()
    far[:, 2:5] = -far[:, 2:5]  # the opposite octant: no data there
    assert np.all(s_train > 0) and np.median(gp.predict_std(far)) > 2 * np.median(s_train)
    # the learned noise is the data's (0.005 around a smooth function), not the quality's spread
    assert np.sqrt(gp.kernel_.k2.noise_level) * gp.y_scale_ < 0.05


def test_two_stage_product(fitted, small) -> None:
    X, y = small
    m = fitted["two_stage"]
    p = m.predict_proba_closure(X)
    assert m.low_mean_ == 0.0  # every grasp below threshold scores 0 here
    assert m.gradient_kind_ == "exact"
    np.testing.assert_allclose(m.predict(X), p * m.regressor_.predict(X), atol=1e-12)
    closure = y > 0
    assert p[closure].mean() > 0.8 and p[~closure].mean() < 0.3


@pytest.mark.parametrize("name", ["gp", "gbt", "mlp", "two_stage", "nearest_shape"])
def test_save_load(tmp_path, fitted, data, name) -> None:
    X, _ = data
    m = fitted[name]
    path = learn.save_model(m, tmp_path / f"{name}.joblib")
    back = learn.load_model(path)
    assert type(back) is type(m) and back.get_params() == m.get_params()
    np.testing.assert_array_equal(back.predict(X[:200]), m.predict(X[:200]))
    assert learn.model_info(path)["learner"] == name
    forged = tmp_path / "forged.joblib"  # a header naming another learner than the payload holds
    forged.write_bytes(path.read_bytes().replace(f'"learner": "{name}"'.encode(), b'"learner": "svr"', 1))
    with pytest.raises(ValueError, match="header names learner"):
        learn.load_model(forged)


def test_svr_file_header_unchanged(tmp_path, fitted) -> None:
    path = learn.save_model(fitted["svr"], tmp_path / "svr.joblib")
    assert "learner" not in learn.model_info(path)


def test_train_model_learner(data) -> None:
    X, y = data[0][::4], data[1][::4]  # 400 grasps a shape
    base = learn.train_model(X, y)
    same = learn.train_model(X, y, learner="svr")
    np.testing.assert_array_equal(base.model.predict(X[:500]), same.model.predict(X[:500]))
    assert base.test_metrics == same.test_metrics and "learner" not in base.metadata
    gbt = learn.train_model(X, y, learner="gbt", learner_params={"max_iter": 30})
    assert isinstance(gbt.model, learners.GBTLearner) and gbt.model.max_iter == 30
    assert gbt.metadata["learner"] == "gbt" and gbt.metadata["n_support"] is None
    np.testing.assert_array_equal(gbt.selection.test, base.selection.test)
    assert "learner: gbt" in learn.format_metrics(gbt)
    with pytest.raises(ValueError, match="not both"):
        learn.train_model(X, y, model=learn.GraspQualityModel(), learner="gp")
    with pytest.raises(ValueError, match="learner_params needs learner"):
        learn.train_model(X, y, learner_params={"C": 1.0})
    with pytest.raises(ValueError, match="is not known"):
        learn.train_model(X, y, learner="forest")


def test_cli_train_learner(tmp_path, data, capsys) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    X, y = data
    cols = {f"f{i}": X[:, i] for i in range(9)}
    cols.update({"e1": X[:, 0], "e2": X[:, 1], "eta": np.zeros(len(X)), "omega": np.zeros(len(X)),
                 "roll": np.zeros(len(X)), "spread": np.zeros(len(X)), "quality": y})
    pq.write_table(pa.table(cols), tmp_path / "g.parquet")
    out = tmp_path / "m.joblib"
    assert main(["train", "--data", str(tmp_path / "g.parquet"), "--out", str(out), "--learner", "gbt",
                 "--learner-param", "max_iter=20", "--learner-param", "learning_rate=0.2"]) == 0
    m = learn.load_model(out)
    assert isinstance(m, learners.GBTLearner) and (m.max_iter, m.learning_rate) == (20, 0.2)
    assert "learner: gbt" in capsys.readouterr().out
    assert main(["train", "--data", str(tmp_path / "g.parquet"), "--out", str(out), "--learner", "forest"]) == 2
    assert "'forest' is not known" in capsys.readouterr().err
    assert main(["train", "--data", str(tmp_path / "g.parquet"), "--out", str(out), "--learner", "gbt",
                 "--C", "10"]) == 2
    assert "--learner-param" in capsys.readouterr().err
    assert main(["train", "--data", str(tmp_path / "g.parquet"), "--out", str(out), "--learner", "mlp",
                 "--learner-param", "max_iter"]) == 2
    assert "NAME=VALUE" in capsys.readouterr().err


def test_shape_folds_never_share_a_shape(data) -> None:
    X, _ = data
    folds = model_selection.shape_folds(X[:, :2], 3)
    tested = np.concatenate([f.test for f in folds])
    assert len(folds) == 3 and np.array_equal(np.sort(tested), np.arange(len(X)))  # each row tested once
    for f in folds:
        train_shapes = {tuple(r) for r in X[f.train, :2]}
        test_shapes = {tuple(r) for r in X[f.test, :2]}
        assert train_shapes and test_shapes and not (train_shapes & test_shapes)
        assert len(train_shapes | test_shapes) == 9
    with pytest.raises(ValueError, match="n_splits"):
        model_selection.shape_folds(X[:, :2], 10)


def test_grouped_cv_is_out_of_fold(small) -> None:
    X, y = small
    m = learn.make_learner("gbt", max_iter=20)
    with threadpool_limits(1):
        cv = model_selection.grouped_cv(m, X, y, n_splits=3)
        f0 = model_selection.shape_folds(X[:, :2], 3)[0]
        direct = learn.make_learner("gbt", max_iter=20).fit(X[f0.train], y[f0.train]).predict(X[f0.test])
    np.testing.assert_array_equal(cv["prediction"][f0.test], direct)
    assert cv["metrics"]["n"] == len(y) and len(cv["folds"]) == 3


def test_select_hyperparameters_has_the_papers_candidate(small) -> None:
    X, y = small
    res = model_selection.select_hyperparameters("svr", X, y, grid={"gamma": [0.5, 2.0]}, n_splits=3)
    params = [c["params"] for c in res.candidates]
    assert model_selection.PAPER_SVR in params and len(params) == 3
    assert res.reference_params == model_selection.PAPER_SVR
    assert res.best_metrics["rmse"] == min(c["metrics"]["rmse"] for c in res.candidates)
    assert res.rmse_gain == pytest.approx(res.reference_metrics["rmse"] - res.best_metrics["rmse"])
    with pytest.raises(ValueError, match="gamma"):
        model_selection.select_hyperparameters("svr", X, y, grid={"gamma": [-1.0]})
    with pytest.raises(ValueError, match="non-empty"):
        model_selection.select_hyperparameters("svr", X, y, grid={"gamma": []})


@pytest.mark.parametrize("name", ["gp", "gbt", "mlp"])
def test_plan_grasp_any(fitted, name) -> None:
    from sqgrasp.planner import project_grasp_part

    m = fitted[name]
    g = learners.plan_grasp_any(m, 0.6, 0.5, n_seeds=300)
    assert g.predicted_quality >= g.seed_quality - 1e-12  # the ascent never goes down
    np.testing.assert_allclose(g.features[2:], project_grasp_part(g.features[2:]), atol=1e-12)
    assert g.predicted_quality == pytest.approx(float(m.predict(g.features[None, :])[0]), abs=1e-9)
    if name == "gp":  # planned as the paper plans: seeds are the GP's training rows
        assert g.seed_index < m.n_train_used_


# ----------------------------------------------------------------------------------------------------
# The grasp library (nearest_shape)


def _brute_nearest_shape(Xtr, ytr, x, n_shapes, n_neighbors):
    """The library's prediction for one row x, by loops: the n_shapes nearest shapes (first of equals
    first), on each the mean of the n_neighbors nearest grasps, weighted 1 / distance (0: that shape alone)."""
    shapes = sorted({tuple(r) for r in Xtr[:, :2]})
    d = [float(np.hypot(*(np.array(c) - x[:2]))) for c in shapes]
    order = sorted(range(len(shapes)), key=lambda i: (d[i], i))[:n_shapes]
    vals = []
    for i in order:
        rows = [r for r in range(len(Xtr)) if tuple(Xtr[r, :2]) == shapes[i]]
        g = sorted(rows, key=lambda r: (float(np.linalg.norm(Xtr[r, 2:] - x[2:])), r))[:n_neighbors]
        vals.append(float(np.mean(ytr[g])))
    if d[order[0]] == 0.0:
        return vals[0]
    w = np.array([1.0 / d[i] for i in order])
    return float(np.dot(w, vals) / w.sum())


@pytest.mark.parametrize("n_shapes, n_neighbors", [(1, 1), (2, 1), (3, 1), (3, 4)])
def test_nearest_shape_matches_brute_force(data, n_shapes, n_neighbors) -> None:
    X, y = data
    rng = np.random.default_rng(5)
    rows = rng.choice(len(X), 300, replace=False)
    m = learn.make_learner("nearest_shape", n_shapes=n_shapes, n_neighbors=n_neighbors).fit(X[rows], y[rows])
    q = X[rng.choice(len(X), 40, replace=False)].copy()
    q[:20, :2] += rng.uniform(-0.3, 0.3, (20, 2))  # between the training shapes
    q[:, 2:] += rng.normal(0.0, 0.05, (40, 7))  # off the training grasps
    got = m.predict(q)
    want = [_brute_nearest_shape(X[rows], y[rows], x, n_shapes, n_neighbors) for x in q]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    v, g = m.value_and_gradient(q)
    np.testing.assert_array_equal(v, got)
    assert not g.any()  # piecewise constant in the grasp part


def test_nearest_shape_interpolates_between_shapes() -> None:
    # two shapes, the same single grasp, qualities 0.2 and 0.4: a query a quarter of the way is 0.25
    X = np.array([[0.5, 1.0, 1, 0, 0, 1, 0, 1, 0], [1.5, 1.0, 1, 0, 0, 1, 0, 1, 0]], dtype=float)
    m = learn.make_learner("nearest_shape", n_shapes=2).fit(X, [0.2, 0.4])
    q = X[:1].copy()
    q[0, 0] = 0.75
    assert m.predict(q)[0] == pytest.approx(0.2 * 0.75 / 1.0 + 0.4 * 0.25 / 1.0)  # weights 1/0.25, 1/0.75
    np.testing.assert_array_equal(m.predict(X), [0.2, 0.4])  # on a training shape: that shape alone
    one = learn.make_learner("nearest_shape", n_shapes=1).fit(X, [0.2, 0.4])
    assert one.predict(q)[0] == 0.2
    flat = learn.make_learner("nearest_shape", n_shape=0).fit(X, [0.2, 0.4])  # no shape part: plain 1-NN
    assert len(flat.shapes_) == 1 and flat.predict(q)[0] == 0.2
    with pytest.raises(ValueError, match="shape_part"):
        one.nearest_shapes([0.5, 1.0, 2.0])


def test_nearest_shape_plans_the_best_grasp_of_the_nearest_shape() -> None:
    from sqgrasp.planner import plan_grasps

    proto = sampling.shape_grid_protocol(3, n_per_position=4)
    X = proto.sample().features()
    y = synthetic_quality(X)
    m = learn.make_learner("nearest_shape", n_shapes=1).fit(X, y)
    shape = (0.6, 1.2)  # the grid is 0.1, 1.05, 2.0 a side: the nearest shape is (1.05, 1.05)
    near = min({tuple(r) for r in X[:, :2]}, key=lambda c: np.hypot(c[0] - shape[0], c[1] - shape[1]))
    rows = np.flatnonzero((X[:, 0] == near[0]) & (X[:, 1] == near[1]))
    grasps = plan_grasps(m, *shape, 3)
    best = rows[np.argsort(-y[rows], kind="stable")[:3]]
    np.testing.assert_allclose([g.predicted_quality for g in grasps], y[best], atol=1e-12)
    np.testing.assert_allclose(grasps[0].features[2:], X[best[0], 2:], atol=1e-9)  # a stored grasp, unmoved
    assert grasps[0].features[:2].tolist() == list(shape)


def test_shape_grid_protocol_shares_its_grasps(tmp_path) -> None:
    from sqgrasp.dataset import protocol_from_manifest
    from sqgrasp.generation.config import dataset_config, make_protocol, tester_config
    from sqgrasp.hand import barrett_hand

    assert sampling.shape_grid(3) == [(a, b) for a in (0.1, 1.05, 2.0) for b in (0.1, 1.05, 2.0)]
    assert len(sampling.shape_grid()) == 100
    with pytest.raises(ValueError, match="high"):
        sampling.shape_grid(3, low=1.0, high=0.5)
    with pytest.raises(ValueError, match="distinct"):
        sampling.shape_grid(100, low=1.0, high=1.01)
    proto = sampling.shape_grid_protocol(2, n_per_position=3)
    assert proto.shared_grasps and proto.n_grasps == 4 * 16 * 3
    g = proto.sample()
    per_shape = [(g.roll[g.e1 == a][g.e2[g.e1 == a] == b], g.spread[g.e1 == a][g.e2[g.e1 == a] == b])
                 for a, b in proto.shapes]
    for r, s in per_shape[1:]:
        np.testing.assert_array_equal(r, per_shape[0][0])
        np.testing.assert_array_equal(s, per_shape[0][1])
    unshared = sampling.paper_protocol(shapes=proto.shapes, n_per_position=3).sample()
    assert not np.array_equal(unshared.roll[:48], unshared.roll[48:96])
    assert make_protocol("shape_grid").n_grasps == 40_000
    with pytest.raises(ValueError, match="its own shapes"):
        make_protocol("shape_grid", shapes=[(1.0, 1.0)])
    # the manifest records the flag and gives it back; other protocols' configurations do not change
    cfg = dataset_config(proto, tester_config(), barrett_hand())
    assert cfg["protocol"]["shared_grasps"] is True
    assert "shared_grasps" not in dataset_config(sampling.paper_protocol(), tester_config(), barrett_hand())["protocol"]
    back = protocol_from_manifest({"config": cfg})
    assert back.shared_grasps and back.sample().equals(g)
    with pytest.raises(TypeError, match="shared_grasps"):
        sampling.SamplingProtocol("x", ((1.0, 1.0),), np.zeros((1, 2)), 1, shared_grasps="yes")


def test_plan_takes_a_grasp_library() -> None:
    """sqgrasp.plan(model=library): the learned candidates are the library's own plans (plan_grasps),
    simulated on the object; a library in other features is refused."""
    import sqgrasp
    from sqgrasp.planner import plan_grasps
    from sqgrasp.shapes import Superquadric

    X = sampling.shape_grid_protocol(3, n_per_position=4).sample().features()
    lib = learn.make_learner("nearest_shape").fit(X, synthetic_quality(X))
    got = sqgrasp.plan(Superquadric(0.6, 0.5), strategy="learned", model=lib, candidates=3, threads=1)
    want = plan_grasps(lib, 0.6, 0.5, 3)
    assert [r["predicted_quality"] for r in got.candidates] == pytest.approx([g.predicted_quality for g in want])
    assert got.simulations == 3
    np.testing.assert_allclose(got.point, [g.point for g in want][int(np.argmax(
        [r["simulated_quality"] for r in got.candidates]))], atol=1e-9)
    bad = learn.make_learner("nearest_shape").fit(X[:, :8], synthetic_quality(X))
    with pytest.raises(ValueError, match="9 of sqgrasp.table1.v1"):
        sqgrasp.plan(Superquadric(0.6, 0.5), strategy="learned", model=bad)
