"""Learning: selections, the SVR model (scikit-learn conventions, exact gradient), metrics, model files,
Parquet input and `sqgrasp train`."""

from __future__ import annotations

import warnings

import joblib
import numpy as np
import pytest

from sqgrasp import learn, sampling
from sqgrasp.cli import main
from sqgrasp.learn import GraspQualityModel


def synthetic_quality(X: np.ndarray) -> np.ndarray:
    """A smooth stand-in for simulated quality, depending on shape, position, roll and spread."""
    return (0.25 * np.exp(-3.0 * (X[:, 4] - 0.6) ** 2) * (0.6 + 0.4 * X[:, 8]) * (0.8 + 0.2 * X[:, 5])
            + 0.03 * X[:, 0] - 0.02 * X[:, 1])


@pytest.fixture(scope="module")
def data() -> tuple[sampling.GraspSet, np.ndarray, np.ndarray]:
    g = sampling.paper_protocol(seed=0).sample()
    X = g.features()
    y = synthetic_quality(X) + np.random.default_rng(0).normal(0.0, 0.005, len(X))
    return g, X, y


@pytest.fixture(scope="module")
def trained(data) -> learn.TrainingResult:
    _, X, y = data
    return learn.train_model(X, y, seed=0)


def test_check_estimator() -> None:
    from sklearn.utils.estimator_checks import check_estimator

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SkipTestWarning for the array-API check
        check_estimator(GraspQualityModel())
        check_estimator(GraspQualityModel(scale_features=True, gamma=0.5))


def test_defaults_are_the_papers() -> None:
    p = GraspQualityModel().get_params()
    assert (p["epsilon"], p["gamma"], p["C"], p["scale_features"]) == (0.02, 0.1, 600.0, False)
    m = GraspQualityModel().set_params(C=10.0)
    assert m.C == 10.0


def test_paper_selection_counts_and_determinism(data) -> None:
    g, X, y = data
    sel = learn.select_paper(y, X, seed=3)
    assert len(sel.train) == 9 * 135 and len(sel.test) == 9 * 15
    assert len(np.intersect1d(sel.train, sel.test)) == 0
    for e1, e2 in g.shapes:
        rows = np.flatnonzero((g.e1 == e1) & (g.e2 == e2))
        best = set(rows[np.argsort(-y[rows], kind="stable")[:150]].tolist())
        tr, te = set(sel.train) & set(rows), set(sel.test) & set(rows)
        assert len(tr) == 135 and len(te) == 15 and tr | te == best
    again = learn.select_paper(y, X, seed=3)
    np.testing.assert_array_equal(sel.train, again.train)
    np.testing.assert_array_equal(sel.test, again.test)
    other = learn.select_paper(y, X, seed=4)
    assert not np.array_equal(sel.test, other.test)
    assert np.array_equal(np.sort(np.r_[sel.train, sel.test]), np.sort(np.r_[other.train, other.test]))
    # groups as labels give the same split as (e1, e2) rows
    assert sel.description == {"kind": "paper", "n_best": 150, "n_test": 15, "seed": 3, "n_groups": 9}


def test_other_selections(data) -> None:
    _, X, y = data
    a = learn.select_all(y, 0.2, seed=1)
    assert len(a.test) == round(0.2 * len(y)) and len(a.train) + len(a.test) == len(y)
    t = learn.select_threshold(y, 0.1, 0.1, seed=1)
    assert np.all(y[np.r_[t.train, t.test]] >= 0.1) and len(t.train) + len(t.test) == np.sum(y >= 0.1)
    folds = learn.kfold(100, 5, seed=2)
    assert len(folds) == 5 and all(len(f.test) == 20 and len(f.train) == 80 for f in folds)
    np.testing.assert_array_equal(np.sort(np.concatenate([f.test for f in folds])), np.arange(100))
    with pytest.raises(ValueError, match="fewer than n_best"):
        learn.select_paper(y[:100], X[:100])
    with pytest.raises(ValueError, match="NaN"):
        learn.select_paper(np.r_[np.nan, y[1:]], X)
    with pytest.raises(ValueError, match="empty"):
        learn.select_all([])
    with pytest.raises(ValueError, match="threshold"):
        learn.select_threshold(y, 5.0)
    with pytest.raises(ValueError, match="n_test"):
        learn.select_paper(y, X, n_best=10, n_test=10)


def test_training_metrics(trained) -> None:
    r = trained
    assert r.train_metrics["n"] == 1215 and r.test_metrics["n"] == 135
    assert r.test_metrics["error_std"] < 0.03 and r.test_metrics["spearman"] > 0.7
    assert r.metadata["feature_layout"] == learn.FEATURE_LAYOUT
    assert r.metadata["hyperparameters"]["C"] == 600.0 and r.metadata["selection"]["kind"] == "paper"
    assert r.metadata["dataset"].startswith("sha256:")
    assert r.model.n_support_ == len(r.model.support_vectors_) > 0


def test_metrics_against_scipy() -> None:
    from scipy.stats import spearmanr

    rng = np.random.default_rng(5)
    a = rng.integers(0, 6, 60).astype(float)  # many ties
    b = a + rng.normal(0, 2, 60)
    b[:5] = b[5]
    assert learn.spearman(a, b) == pytest.approx(spearmanr(a, b).statistic, abs=1e-12)
    m = learn.regression_metrics([0.0, 1.0, 2.0], [0.5, 1.0, 2.5])
    assert m["rmse"] == pytest.approx(np.sqrt(0.5 / 3)) and m["error_std"] == pytest.approx(np.std([0.5, 0, 0.5]))
    assert m["mae"] == pytest.approx(1 / 3) and m["spearman"] == pytest.approx(1.0)


@pytest.mark.parametrize("scale", [False, True])
def test_gradient_matches_finite_differences(data, scale: bool) -> None:
    _, X, y = data
    model = GraspQualityModel(scale_features=scale, gamma=0.1 if not scale else 0.05).fit(X[::8], y[::8])
    rng = np.random.default_rng(1)
    Z = X[rng.choice(len(X), 6)] + rng.normal(0, 0.05, (6, 9))
    f, grad = model.value_and_gradient(Z)
    np.testing.assert_allclose(f, model.predict(Z), rtol=0, atol=1e-12)
    h = 1e-5
    fd = np.empty_like(grad)
    for j in range(9):
        e = np.zeros(9)
        e[j] = h
        fd[:, j] = (model.predict(Z + e) - model.predict(Z - e)) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6 * np.abs(grad).max())
    np.testing.assert_array_equal(model.gradient(Z), grad)


def test_expansion_and_conditioning(trained) -> None:
    m = trained.model
    e = m.expansion()
    X = np.random.default_rng(2).normal(0.5, 0.3, (50, 9))
    np.testing.assert_allclose(e.value(X), m.predict(X), atol=1e-12)
    c = e.condition([0.6, 0.5])
    np.testing.assert_allclose(c.value(X[:, 2:]), m.predict(np.column_stack([np.full(50, 0.6), np.full(50, 0.5),
                                                                             X[:, 2:]])), atol=1e-12)
    assert isinstance(e.value(X[0]), float) and e.gradient(X[0]).shape == (9,)


class _Trap:
    """Unpickling it writes a file: proof that a loader ran code from the file."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_load_refuses_a_pickle_before_unpickling_it(tmp_path) -> None:
    trap = tmp_path / "ran.txt"
    bad = tmp_path / "model.joblib"
    joblib.dump({"format": learn.MODEL_FORMAT, "model": _Trap(str(trap))}, bad)
    with pytest.raises(ValueError, match="not a sqgrasp model.*not unpickled"):
        learn.load_model(bad)
    assert not trap.exists()
    joblib.load(bad)  # the trap is real: unpickling it does write the file
    assert trap.exists()


def test_save_load_round_trip(tmp_path, trained, data) -> None:
    _, X, _ = data
    path = learn.save_model(trained.model, tmp_path / "m.joblib")
    back = learn.load_model(path)
    np.testing.assert_array_equal(back.predict(X), trained.model.predict(X))
    assert back.training_metadata_["dataset"] == trained.metadata["dataset"]
    assert back.get_params() == trained.model.get_params()


def test_load_rejects_other_files(tmp_path, trained) -> None:
    junk = tmp_path / "junk.joblib"
    junk.write_bytes(b"not a model at all")
    with pytest.raises(ValueError, match="not a sqgrasp model"):
        learn.load_model(junk)
    other = tmp_path / "other.joblib"
    joblib.dump({"weights": [1, 2, 3]}, other)
    with pytest.raises(ValueError, match="not a sqgrasp model"):
        learn.load_model(other)
    path = learn.save_model(trained.model, tmp_path / "m.joblib")
    info = learn.model_info(path)
    assert info["feature_layout"] == learn.FEATURE_LAYOUT and info["metadata"]["n_train"] == 1215
    head, _, body = path.read_bytes().partition(b"\n{")
    layout = tmp_path / "layout.joblib"
    layout.write_bytes(head + b"\n{" + body.replace(learn.FEATURE_LAYOUT.encode(), b"someone.else.v2", 1))
    with pytest.raises(ValueError, match="feature layout"):
        learn.load_model(layout)
    assert learn.load_model(layout, feature_layout=None).n_features_in_ == 9
    cut = tmp_path / "cut.joblib"
    cut.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(ValueError, match="damaged"):
        learn.load_model(cut)
    with pytest.raises(FileNotFoundError):
        learn.load_model(tmp_path / "missing.joblib")
    with pytest.raises(TypeError, match="GraspQualityModel"):
        learn.save_model(object(), tmp_path / "x.joblib")  # type: ignore[arg-type]


def test_train_model_errors(data) -> None:
    _, X, y = data
    with pytest.raises(ValueError, match="9 columns"):
        learn.train_model(X[:, :8], y)
    with pytest.raises(ValueError, match="one quality per row"):
        learn.train_model(X, y[:-1])
    with pytest.raises(ValueError, match="selection"):
        learn.train_model(X, y, selection="best")
    with pytest.raises(ValueError, match="gamma"):
        learn.train_model(X, y, model=GraspQualityModel(gamma=0.0))


def test_grid_search_compatible(data) -> None:
    from sklearn.model_selection import GridSearchCV

    _, X, y = data
    gs = GridSearchCV(GraspQualityModel(), {"gamma": [0.1, 0.5]}, cv=2).fit(X[::20], y[::20])
    assert gs.best_params_["gamma"] in (0.1, 0.5)


def _write_parquet(path, g: sampling.GraspSet, y: np.ndarray, with_features: bool = False) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = {k: g.columns()[k] for k in ("e1", "e2", "eta", "omega", "roll", "spread")}
    cols["quality"] = y
    if with_features:
        X = g.features()
        cols.update({f"f{i}": X[:, i] for i in range(9)})
    pq.write_table(pa.table(cols), path)


def test_read_grasp_table(tmp_path, data) -> None:
    g, X, y = data
    folder = tmp_path / "ds"
    folder.mkdir()
    half = len(y) // 2
    _write_parquet(folder / "part-000.parquet", g.subset(slice(0, half)), y[:half])
    _write_parquet(folder / "part-001.parquet", g.subset(slice(half, None)), y[half:], with_features=True)
    Xr, yr, digest = learn.read_grasp_table(folder)
    np.testing.assert_allclose(Xr, X, atol=1e-12)
    np.testing.assert_array_equal(yr, y)
    assert digest == learn.read_grasp_table(folder)[2] and digest.startswith("sha256:")
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"e1": [1.0]}), tmp_path / "unlabelled.parquet")
    with pytest.raises(ValueError, match="unlabelled"):
        learn.read_grasp_table(tmp_path / "unlabelled.parquet")
    pq.write_table(pa.table({"quality": pa.array([], pa.float64())}), tmp_path / "empty.parquet")
    with pytest.raises(ValueError, match="empty"):
        learn.read_grasp_table(tmp_path / "empty.parquet")
    pq.write_table(pa.table({"e1": [1.0], "e2": [1.0], "eta": [0.0], "omega": [0.0], "roll": [0.0],
                             "spread": [0.0], "quality": [np.nan]}), tmp_path / "nan.parquet")
    with pytest.raises(ValueError, match="unlabelled"):
        learn.read_grasp_table(tmp_path / "nan.parquet")
    (tmp_path / "none").mkdir()
    with pytest.raises(ValueError, match="no \\*.parquet"):
        learn.read_grasp_table(tmp_path / "none")
    # Files in folders below are not read: a parent folder would mix datasets.
    (tmp_path / "parent").mkdir()
    folder.rename(tmp_path / "parent" / "ds")
    with pytest.raises(ValueError, match="2 in folders below it"):
        learn.read_grasp_table(tmp_path / "parent")


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory):
    """A real dataset folder: 3 grasps at each of the paper's 16 positions on the sphere (16 chunks)."""
    import sqgrasp

    root = tmp_path_factory.mktemp("datasets")
    proto = sampling.paper_protocol(seed=0, shapes=[(1.0, 1.0)], n_per_position=3)
    sqgrasp.generate(proto, root / "a", workers=0, progress=False)
    return root / "a"


def test_read_grasp_table_reads_a_dataset_through_its_manifest(small_dataset, tmp_path) -> None:
    import shutil

    import sqgrasp

    X, q, digest = learn.read_grasp_table(small_dataset)
    table = sqgrasp.load_dataset(small_dataset)
    assert len(q) == table.num_rows == 48
    np.testing.assert_array_equal(q, table.column("quality").to_numpy())
    # An interrupted run (a chunk missing) is refused, as load_dataset refuses it.
    cut = tmp_path / "cut"
    shutil.copytree(small_dataset, cut)
    next((cut / "chunks").glob("*.parquet")).unlink()
    with pytest.raises(ValueError, match="incomplete: 1 of 16 chunks"):
        learn.read_grasp_table(cut)
    # Rows copied in from elsewhere make it mixed.
    mixed = tmp_path / "mixed"
    shutil.copytree(small_dataset, mixed)
    shutil.copy(next((mixed / "chunks").glob("*.parquet")), mixed / "extra.parquet")
    with pytest.raises(ValueError, match="mixed: 1 Parquet file"):
        learn.read_grasp_table(mixed)
    # A folder holding several datasets is not one of them.
    with pytest.raises(ValueError, match="not one dataset: it holds 2 dataset folder"):
        learn.read_grasp_table(tmp_path)


def test_duplicates_across_train_and_test_are_refused(data) -> None:
    _, X, y = data
    X2, y2 = np.concatenate([X, X]), np.concatenate([y, y])  # one dataset read twice
    with pytest.raises(ValueError, match="test grasps repeat a training grasp"):
        learn.train_model(X2, y2, selection="all", seed=0)
    r = learn.train_model(X2[:2000], y2[:2000], selection="all", seed=0, allow_duplicates=True)
    assert r.test_metrics is not None
    sel = learn.select_all(y2, 0.1, seed=0)
    assert learn.duplicated_across(X2, sel.train, sel.test) > 0
    assert learn.duplicated_across(X, np.arange(10), np.arange(10, 20)) == 0
    assert learn.duplicated_across(X, np.arange(10), np.arange(5, 20)) == 5


def test_cli_train(tmp_path, data, capsys) -> None:
    g, X, y = data
    _write_parquet(tmp_path / "data.parquet", g, y)
    out = tmp_path / "model.joblib"
    assert main(["train", "--data", str(tmp_path / "data.parquet"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "test:  n=135" in text and "error std=" in text and "spearman=" in text
    m = learn.load_model(out)
    assert m.training_metadata_["dataset"].startswith("sha256:")
    assert main(["train", "--data", str(tmp_path / "missing"), "--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err
