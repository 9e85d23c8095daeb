"""Learning grasp quality (the paper's §IV and §V): selections of training and test grasps, the RBF
support vector regressor f(X) of eq. (10) with its exact gradient, metrics, and model files.

- Selections: `select_paper` (per shape the best 150 grasps by quality, 135 drawn at random for training
  and 15 for testing), `select_all`, `select_threshold` and `kfold`.
- `GraspQualityModel`: a scikit-learn regressor wrapping sklearn.svm.SVR with the kernel
  k(X, X') = exp(-gamma |X - X'|^2) of eq. (9) and the paper's epsilon = 0.02, gamma = 0.1, C = 600, on the
  raw features (standardisation optional). `expansion()` gives f as an explicit `RBFExpansion` (support
  vectors, dual coefficients, intercept) with value and gradient; `condition()` fixes the shape part X^a
  as in eq. (11).
- `regression_metrics`: error mean and standard deviation (the paper's measure: 0.0412 on its test set
  against the simulator's own noise of 0.0192), RMSE, MAE, Spearman rank correlation.
- `train_model` runs selection, fit and metrics and records the training metadata; `save_model` and
  `load_model` write and read it: a JSON header, checked before anything is unpickled, then the joblib
  payload (load only files you trust: unpickling runs code); `model_info` reads the header alone.
- `read_grasp_table` reads a dataset folder (through its manifest), a Parquet file or a folder of them
  for `sqgrasp train`; `train_model` refuses a split whose test grasps repeat training grasps.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.svm import SVR
from sklearn.utils.validation import check_is_fitted

from ._rng import stable_rng
from ._validate import finite_array, integer, real
from .features import FEATURE_LAYOUT, FEATURE_NAMES

try:  # scikit-learn >= 1.6
    from sklearn.utils.validation import validate_data as _sk_validate_data
except ImportError:  # pragma: no cover - older scikit-learn
    _sk_validate_data = None

__all__ = [
    "GraspQualityModel", "MODEL_FORMAT", "RBFExpansion", "Selection", "TrainingResult", "dataset_hash",
    "duplicated_across", "format_metrics",
    "kfold",
    "load_model", "model_info", "read_grasp_table", "regression_metrics", "save_model", "select_all", "select_paper",
    "select_threshold", "shape_groups", "spearman", "train_model",
]

MODEL_FORMAT = "sqgrasp.GraspQualityModel"
"""The marker save_model writes and load_model checks."""
MODEL_FORMAT_VERSION = 1


def _validate(estimator: BaseEstimator, X: Any, y: Any = "no_validation", reset: bool = True, **kw: Any) -> Any:
    if _sk_validate_data is not None:
        return _sk_validate_data(estimator, X, y, reset=reset, **kw)
    return estimator._validate_data(X, y, reset=reset, **kw)  # pragma: no cover - scikit-learn < 1.6


# ----------------------------------------------------------------------------------------------------
# The RBF expansion f(X) = sum_t c_t exp(-gamma |(X - offset)/scale - s_t|^2) + b


@dataclass(frozen=True, eq=False)
class RBFExpansion:
    """f(X) = sum_t coef[t] exp(-gamma |(X - offset)/scale - centers[t]|^2) + intercept (eq. (10); offset 0 and
    scale 1 unless the features are standardised). centers (n, d), coef (n,), offset and scale (d,)."""

    centers: NDArray[np.float64]
    coef: NDArray[np.float64]
    intercept: float
    gamma: float
    offset: NDArray[np.float64]
    scale: NDArray[np.float64]

    def __post_init__(self) -> None:
        c = finite_array("centers", self.centers, ndim=2)
        n, d = c.shape
        object.__setattr__(self, "centers", c)
        object.__setattr__(self, "coef", finite_array("coef", self.coef, shape=(n,)))
        object.__setattr__(self, "intercept", real("intercept", self.intercept))
        object.__setattr__(self, "gamma", real("gamma", self.gamma, low=0.0, low_open=True))
        object.__setattr__(self, "offset", finite_array("offset", self.offset, shape=(d,)))
        s = finite_array("scale", self.scale, shape=(d,))
        if np.any(s <= 0):
            raise ValueError(f"scale must be positive, got {s!r}")
        object.__setattr__(self, "scale", s)

    @staticmethod
    def from_centers(centers: Any, coef: Any, intercept: float = 0.0, gamma: float = 0.1) -> RBFExpansion:
        """An expansion on raw features (offset 0, scale 1)."""
        c = finite_array("centers", centers, ndim=2)
        d = c.shape[1]
        return RBFExpansion(c, coef, intercept, gamma, np.zeros(d), np.ones(d))

    @property
    def n_features(self) -> int:
        """Input dimension d."""
        return self.centers.shape[1]

    @property
    def raw_centers(self) -> NDArray[np.float64]:
        """The centres in the input space: centers * scale + offset."""
        return self.centers * self.scale + self.offset

    def _input(self, X: Any) -> tuple[NDArray[np.float64], bool]:
        x = finite_array("X", X)
        single = x.ndim == 1
        x = np.atleast_2d(x)
        if x.ndim != 2 or x.shape[1] != self.n_features:
            raise ValueError(f"X must have shape (N, {self.n_features}) or ({self.n_features},), got {np.shape(X)}")
        return x, single

    def value_and_gradient(self, X: Any, gradient: bool = True) -> tuple[Any, Any]:
        """f(X) (N,) and, with gradient=True, df/dX (N, d) exactly (or a scalar and (d,) for one X)."""
        x, single = self._input(X)
        z = (x - self.offset) / self.scale
        n = len(z)
        value = np.empty(n)
        grad = np.empty((n, self.n_features)) if gradient else None
        block = max(1, int(4_000_000 // max(1, self.centers.size)))
        for lo in range(0, n, block):
            diff = self.centers[None, :, :] - z[lo:lo + block, None, :]  # (b, n_sv, d)
            w = self.coef * np.exp(-self.gamma * np.einsum("bsd,bsd->bs", diff, diff))  # (b, n_sv)
            value[lo:lo + block] = w.sum(axis=1) + self.intercept
            if grad is not None:
                grad[lo:lo + block] = 2.0 * self.gamma * np.einsum("bs,bsd->bd", w, diff) / self.scale
        if single:
            return float(value[0]), (None if grad is None else grad[0])
        return value, grad

    def value(self, X: Any) -> Any:
        """f(X): (N,) for (N, d) input, a float for (d,)."""
        return self.value_and_gradient(X, gradient=False)[0]

    def gradient(self, X: Any) -> Any:
        """df/dX: (N, d) for (N, d) input, (d,) for (d,)."""
        return self.value_and_gradient(X)[1]

    def condition(self, xa: Any, dims: slice = slice(0, 2)) -> RBFExpansion:
        """Fix the input columns `dims` (a leading or trailing contiguous slice) at `xa`: the expansion in the
        other columns, each coefficient reweighted by exp(-gamma |x^a_t - X^a|^2) as in eq. (11)."""
        idx = np.arange(self.n_features)[dims]
        if len(idx) == 0 or len(idx) == self.n_features:
            raise ValueError(f"dims = {dims!r} must select some but not all of the {self.n_features} columns")
        a = finite_array("xa", xa, shape=(len(idx),))
        rest = np.setdiff1d(np.arange(self.n_features), idx)
        za = (a - self.offset[idx]) / self.scale[idx]
        diff = self.centers[:, idx] - za
        coef = self.coef * np.exp(-self.gamma * np.einsum("sd,sd->s", diff, diff))
        return RBFExpansion(self.centers[:, rest], coef, self.intercept, self.gamma, self.offset[rest],
                            self.scale[rest])


# ----------------------------------------------------------------------------------------------------
# The estimator


class GraspQualityModel(RegressorMixin, BaseEstimator):
    """Grasp quality regression f(X) by epsilon-SVR with the RBF kernel exp(-gamma |X - X'|^2) (eqs. (9)-(10)).

    Parameters: `epsilon` (tube half-width, 0.02), `gamma` (kernel width, the paper's sigma, 0.1), `C` (600),
    `scale_features` (standardise each feature before the kernel; off, as the paper), and SVR's `tol`,
    `cache_size` (MB) and `max_iter` (-1: no limit). Fitted attributes: `svr_`, `n_features_in_`,
    `support_vectors_` (in the input space), `dual_coef_` (n_sv,), `intercept_`, `feature_offset_` and
    `feature_scale_` (0 and 1 without scaling), `n_iter_` (libsvm iterations).
    """

    def __init__(self, epsilon: float = 0.02, gamma: float = 0.1, C: float = 600.0, scale_features: bool = False,
                 tol: float = 1e-3, cache_size: float = 200.0, max_iter: int = -1) -> None:
        self.epsilon = epsilon
        self.gamma = gamma
        self.C = C
        self.scale_features = scale_features
        self.tol = tol
        self.cache_size = cache_size
        self.max_iter = max_iter

    def _check_params(self) -> None:
        real("epsilon", self.epsilon, low=0.0)
        real("gamma", self.gamma, low=0.0, low_open=True)
        real("C", self.C, low=0.0, low_open=True)
        real("tol", self.tol, low=0.0, low_open=True)
        real("cache_size", self.cache_size, low=0.0, low_open=True)
        integer("max_iter", self.max_iter, low=-1)
        if not isinstance(self.scale_features, (bool, np.bool_)):
            raise TypeError(f"scale_features must be a bool, got {type(self.scale_features).__name__} "
                            f"{self.scale_features!r}")

    def fit(self, X: Any, y: Any) -> GraspQualityModel:
        """Fit on features X (N, d) and qualities y (N,); returns self. (No sample weights: libsvm's
        weights rescale C per sample and are not equivalent to repeating samples.)"""
        self._check_params()
        X, y = _validate(self, X, y, y_numeric=True, dtype=np.float64)
        if self.scale_features:
            offset = X.mean(axis=0)
            scale = X.std(axis=0)
            scale = np.where(scale > 1e-12 * np.maximum(1.0, np.abs(offset)), scale, 1.0)
        else:
            offset = np.zeros(X.shape[1])
            scale = np.ones(X.shape[1])
        self.feature_offset_ = offset
        self.feature_scale_ = scale
        self.svr_ = SVR(kernel="rbf", gamma=float(self.gamma), C=float(self.C), epsilon=float(self.epsilon),
                        tol=float(self.tol), cache_size=float(self.cache_size), max_iter=int(self.max_iter))
        self.svr_.fit((X - offset) / scale, y)
        self.dual_coef_ = np.asarray(self.svr_.dual_coef_, dtype=np.float64).ravel().copy()
        self.intercept_ = float(np.ravel(self.svr_.intercept_)[0])
        self.support_vectors_ = np.asarray(self.svr_.support_vectors_) * scale + offset
        self.n_iter_ = int(np.ravel(self.svr_.n_iter_)[0])
        return self

    def predict(self, X: Any) -> NDArray[np.float64]:
        """Predicted quality f(X), (N,)."""
        check_is_fitted(self, "svr_")
        X = _validate(self, X, reset=False, dtype=np.float64)
        return self.svr_.predict((X - self.feature_offset_) / self.feature_scale_)

    def expansion(self) -> RBFExpansion:
        """f as an explicit RBF expansion over the support vectors (equal to predict up to rounding)."""
        check_is_fitted(self, "svr_")
        return RBFExpansion(np.asarray(self.svr_.support_vectors_, dtype=np.float64), self.dual_coef_,
                            self.intercept_, float(self.gamma), self.feature_offset_, self.feature_scale_)

    def gradient(self, X: Any) -> NDArray[np.float64]:
        """Exact df/dX (N, d) from the support vectors, dual coefficients and kernel."""
        check_is_fitted(self, "svr_")
        X = _validate(self, X, reset=False, dtype=np.float64)
        return self.expansion().value_and_gradient(X)[1]

    def value_and_gradient(self, X: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(f(X) (N,), df/dX (N, d)) from the expansion."""
        check_is_fitted(self, "svr_")
        X = _validate(self, X, reset=False, dtype=np.float64)
        return self.expansion().value_and_gradient(X)

    @property
    def n_support_(self) -> int:
        """Number of support vectors."""
        check_is_fitted(self, "svr_")
        return int(len(self.dual_coef_))


# ----------------------------------------------------------------------------------------------------
# Selections


@dataclass(frozen=True, eq=False)
class Selection:
    """Row indices (sorted) of the training and test sets and a JSON-able description of how they were chosen."""

    train: NDArray[np.intp]
    test: NDArray[np.intp]
    description: dict[str, Any] = field(default_factory=dict)


def _quality(quality: Any) -> NDArray[np.float64]:
    q = np.asarray(quality, dtype=np.float64) if not isinstance(quality, np.ndarray) else quality.astype(np.float64)
    if q.ndim != 1:
        raise ValueError(f"quality must be 1-D, got shape {q.shape}")
    if len(q) == 0:
        raise ValueError("quality is empty: the dataset holds no grasps")
    if np.any(np.isnan(q)):
        raise ValueError(f"quality holds {int(np.isnan(q).sum())} NaN value(s) (unlabelled grasps), first at index "
                         f"{int(np.argmax(np.isnan(q)))}")
    return finite_array("quality", q)


def shape_groups(groups: Any, n: int) -> tuple[NDArray[np.intp], list[str]]:
    """Group labels as integers 0..G-1 plus a stable string key per group. `groups` is (N,) labels or
    (N, k) rows (e.g. (e1, e2), or a feature matrix whose first two columns are used)."""
    g = np.asarray(groups)
    if len(g) != n:
        raise ValueError(f"groups must have one entry per grasp ({n}), got {len(g)}")
    if g.ndim == 2:
        g = g[:, :2] if g.shape[1] > 2 else g
        uniq, inv = np.unique(g, axis=0, return_inverse=True)
        keys = ["(" + ",".join(repr(float(v)) for v in row) + ")" for row in uniq]
    elif g.ndim == 1:
        uniq, inv = np.unique(g, return_inverse=True)
        keys = [repr(v.item() if hasattr(v, "item") else v) for v in uniq]
    else:
        raise ValueError(f"groups must be 1-D labels or 2-D rows, got shape {g.shape}")
    return inv.ravel().astype(np.intp), keys


def select_paper(quality: Any, groups: Any, n_best: int = 150, n_test: int = 15, seed: int = 0) -> Selection:
    """The paper's selection (§V): per group (shape), sort by quality (stable, best first), keep the best
    `n_best`, and put `n_test` of them drawn at random in the test set and the rest in the training set.
    Each group's draw comes from its own stream keyed by (seed, group key)."""
    q = _quality(quality)
    n_best = integer("n_best", n_best, low=2)
    n_test = integer("n_test", n_test, low=0, high=n_best - 1)
    seed = integer("seed", seed, low=0)
    labels, keys = shape_groups(groups, len(q))
    train, test = [], []
    for gi, key in enumerate(keys):
        rows = np.flatnonzero(labels == gi)
        if len(rows) < n_best:
            raise ValueError(f"group {key} has {len(rows)} grasps, fewer than n_best = {n_best}: lower n_best")
        best = rows[np.argsort(-q[rows], kind="stable")[:n_best]]
        perm = stable_rng(seed, f"select_paper|{key}").permutation(n_best)
        test.append(best[perm[:n_test]])
        train.append(best[perm[n_test:]])
    return Selection(np.sort(np.concatenate(train)), np.sort(np.concatenate(test)),
                     {"kind": "paper", "n_best": n_best, "n_test": n_test, "seed": seed, "n_groups": len(keys)})


def _split(rows: NDArray[np.intp], test_fraction: float, seed: int, key: str) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    n_test = int(round(test_fraction * len(rows)))
    if test_fraction > 0 and len(rows) > 1:
        n_test = min(max(n_test, 1), len(rows) - 1)
    perm = stable_rng(seed, key).permutation(len(rows))
    return np.sort(rows[perm[n_test:]]), np.sort(rows[perm[:n_test]])


def select_all(quality: Any, test_fraction: float = 0.1, seed: int = 0) -> Selection:
    """Every labelled grasp, `test_fraction` of them at random in the test set."""
    q = _quality(quality)
    test_fraction = real("test_fraction", test_fraction, low=0.0, high=1.0, high_open=True)
    seed = integer("seed", seed, low=0)
    train, test = _split(np.arange(len(q)), test_fraction, seed, "select_all")
    return Selection(train, test, {"kind": "all", "test_fraction": test_fraction, "seed": seed})


def select_threshold(quality: Any, threshold: float, test_fraction: float = 0.1, seed: int = 0) -> Selection:
    """Grasps with quality >= threshold, `test_fraction` of them at random in the test set."""
    q = _quality(quality)
    threshold = real("threshold", threshold)
    test_fraction = real("test_fraction", test_fraction, low=0.0, high=1.0, high_open=True)
    seed = integer("seed", seed, low=0)
    rows = np.flatnonzero(q >= threshold)
    if len(rows) == 0:
        raise ValueError(f"threshold = {threshold!r} keeps no grasp: the best quality is {float(q.max())!r}")
    train, test = _split(rows, test_fraction, seed, "select_threshold")
    return Selection(train, test, {"kind": "threshold", "threshold": threshold, "test_fraction": test_fraction,
                                   "seed": seed})


def kfold(n: int, k: int = 5, seed: int = 0) -> list[Selection]:
    """k folds over n rows in a random order: fold i tests on its n/k rows and trains on the rest."""
    n = integer("n", n, low=2)
    k = integer("k", k, low=2, high=n)
    seed = integer("seed", seed, low=0)
    perm = stable_rng(seed, f"kfold|n={n}").permutation(n)
    folds = np.array_split(perm, k)
    out = []
    for i, f in enumerate(folds):
        rest = np.concatenate([folds[j] for j in range(k) if j != i])
        out.append(Selection(np.sort(rest), np.sort(f), {"kind": "kfold", "k": k, "fold": i, "seed": seed}))
    return out


# ----------------------------------------------------------------------------------------------------
# Metrics


def _rank(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Ranks 1..n, ties sharing their average rank (as scipy.stats.rankdata)."""
    order = np.argsort(x, kind="stable")
    xs = x[order]
    first = np.r_[True, xs[1:] != xs[:-1]]
    starts = np.flatnonzero(first)
    ends = np.r_[starts[1:], len(x)]
    avg = (starts + ends + 1) / 2.0  # mean of ranks start+1..end
    ranks = np.empty(len(x))
    ranks[order] = np.repeat(avg, ends - starts)
    return ranks


def spearman(a: Any, b: Any) -> float:
    """Spearman's rank correlation of two equal-length 1-D arrays (NaN when either is constant)."""
    x = finite_array("a", a, ndim=1)
    y = finite_array("b", b, ndim=1)
    if len(x) != len(y):
        raise ValueError(f"a and b must have equal lengths, got {len(x)} and {len(y)}")
    if len(x) < 2:
        return float("nan")
    rx, ry = _rank(x), _rank(y)
    rx -= rx.mean()
    ry -= ry.mean()
    den = float(np.sqrt((rx * rx).sum() * (ry * ry).sum()))
    return float((rx * ry).sum() / den) if den > 0 else float("nan")


def regression_metrics(y_true: Any, y_pred: Any) -> dict[str, float]:
    """n, error_mean and error_std (of y_pred - y_true; population std, ddof = 0), rmse, mae, spearman."""
    t = finite_array("y_true", y_true, ndim=1)
    p = finite_array("y_pred", y_pred, ndim=1)
    if len(t) != len(p):
        raise ValueError(f"y_true and y_pred must have equal lengths, got {len(t)} and {len(p)}")
    if len(t) == 0:
        raise ValueError("y_true is empty: no grasps to score")
    err = p - t
    return {"n": int(len(t)), "error_mean": float(err.mean()), "error_std": float(err.std()),
            "rmse": float(np.sqrt(np.mean(err * err))), "mae": float(np.mean(np.abs(err))),
            "spearman": spearman(t, p)}


# ----------------------------------------------------------------------------------------------------
# Training, files


def dataset_hash(*arrays: Any) -> str:
    """'sha256:<hex>' of the arrays' dtypes, shapes and bytes, in order."""
    h = hashlib.sha256()
    for a in arrays:
        arr = np.ascontiguousarray(a)
        h.update(f"{arr.dtype.str}{arr.shape}".encode())
        h.update(arr.tobytes())
    return "sha256:" + h.hexdigest()


def duplicated_across(X: Any, train: Any, test: Any) -> int:
    """How many of the rows `test` of X equal (bit for bit) one of the rows `train`."""
    x = np.ascontiguousarray(np.asarray(X, dtype=np.float64) + 0.0)  # + 0.0 folds -0.0 into 0.0
    seen = {x[i].tobytes() for i in np.asarray(train, dtype=np.intp)}
    return sum(x[i].tobytes() in seen for i in np.asarray(test, dtype=np.intp))


@dataclass(eq=False)
class TrainingResult:
    """A trained model, the selection it was trained on, train and test metrics, and the metadata that
    save_model stores with it."""

    model: GraspQualityModel
    selection: Selection
    train_metrics: dict[str, float]
    test_metrics: dict[str, float] | None
    metadata: dict[str, Any]


def _version() -> str:
    from . import __version__

    return __version__


def train_model(X: Any, y: Any, groups: Any = None, *, selection: str | Selection = "paper", seed: int = 0,
                n_best: int = 150, n_test: int = 15, test_fraction: float = 0.1, threshold: float | None = None,
                model: GraspQualityModel | None = None, dataset_id: str | None = None,
                allow_duplicates: bool = False) -> TrainingResult:
    """Select, fit and score: X (N, 9) features, y (N,) qualities, groups the shape of each row (default:
    X's (e1, e2) columns); selection 'paper' (select_paper with n_best, n_test), 'all' (select_all with
    test_fraction), 'threshold' (select_threshold) or a ready Selection; `model` defaults to
    GraspQualityModel(). `dataset_id` (e.g. a dataset manifest hash) defaults to dataset_hash(X, y).

    A test grasp whose features equal a training grasp's would make the test error meaningless (it is
    what a dataset read twice gives), so such a split raises ValueError unless allow_duplicates=True."""
    x = finite_array("X", X, ndim=2)
    if x.shape[1] != len(FEATURE_NAMES):
        raise ValueError(f"X must have {len(FEATURE_NAMES)} columns {FEATURE_NAMES}, got shape {x.shape}")
    if len(x) == 0:
        raise ValueError("X is empty: the dataset holds no grasps")
    q = _quality(y)
    if len(q) != len(x):
        raise ValueError(f"y must have one quality per row of X ({len(x)}), got {len(q)}")
    if isinstance(selection, Selection):
        sel = selection
    elif selection == "paper":
        sel = select_paper(q, x[:, :2] if groups is None else groups, n_best, n_test, seed)
    elif selection == "all":
        sel = select_all(q, test_fraction, seed)
    elif selection == "threshold":
        if threshold is None:
            raise ValueError("selection = 'threshold' needs threshold, got None")
        sel = select_threshold(q, threshold, test_fraction, seed)
    else:
        raise ValueError(f"selection = {selection!r} is not known: allowed 'paper', 'all', 'threshold' or a Selection")
    if len(sel.train) == 0:
        raise ValueError("the selection leaves no training grasps")
    if not allow_duplicates:
        shared = duplicated_across(x, sel.train, sel.test)
        if shared:
            raise ValueError(f"{shared} of {len(sel.test)} test grasps repeat a training grasp's features (the data "
                             f"holds repeated rows, e.g. one dataset read twice): the test error would not measure "
                             f"generalisation; remove the duplicates or pass allow_duplicates=True")
    est = GraspQualityModel() if model is None else model
    est.fit(x[sel.train], q[sel.train])
    train_metrics = regression_metrics(q[sel.train], est.predict(x[sel.train]))
    test_metrics = regression_metrics(q[sel.test], est.predict(x[sel.test])) if len(sel.test) else None
    metadata = {
        "dataset": dataset_id if dataset_id is not None else dataset_hash(x, q),
        "n_rows": int(len(x)), "n_train": int(len(sel.train)), "n_test": int(len(sel.test)),
        "selection": dict(sel.description), "hyperparameters": est.get_params(),
        "n_support": est.n_support_, "train_metrics": train_metrics, "test_metrics": test_metrics,
        "sqgrasp_version": _version(), "feature_layout": FEATURE_LAYOUT, "feature_names": list(FEATURE_NAMES),
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    est.training_metadata_ = metadata
    return TrainingResult(est, sel, train_metrics, test_metrics, metadata)


# A model file is a short text header, then the joblib (pickle) payload. Unpickling runs code, so the
# header is read and checked first: a file that is not a sqgrasp model, or whose payload was cut or
# changed (its SHA-256 is in the header), is refused before any of it is unpickled. The header also
# lets `model_info` show what a file holds without unpickling it.
_MAGIC = b"sqgrasp-model\n"


def _json_safe(obj: Any) -> Any:
    return json.loads(json.dumps(obj, default=lambda v: v.item() if hasattr(v, "item") else str(v)))


def save_model(model: GraspQualityModel, path: str | os.PathLike[str], metadata: dict[str, Any] | None = None) -> Path:
    """Write a fitted model with its metadata (default: its training_metadata_, if any) to `path`: a
    JSON header (format, feature layout, metadata, the payload's SHA-256), then the model (joblib)."""
    if not isinstance(model, GraspQualityModel):
        raise TypeError(f"model must be a GraspQualityModel, got {type(model).__name__}")
    check_is_fitted(model, "svr_")
    import io

    import joblib

    meta = dict(getattr(model, "training_metadata_", {}) if metadata is None else metadata)
    meta.setdefault("hyperparameters", model.get_params())
    meta.setdefault("sqgrasp_version", _version())
    layout = meta.setdefault("feature_layout", FEATURE_LAYOUT if model.n_features_in_ == len(FEATURE_NAMES) else None)
    payload = {"format": MODEL_FORMAT, "format_version": MODEL_FORMAT_VERSION, "feature_layout": layout,
               "feature_names": list(FEATURE_NAMES) if layout == FEATURE_LAYOUT else None,
               "metadata": meta, "model": model}
    buf = io.BytesIO()
    joblib.dump(payload, buf)
    body = buf.getvalue()
    header = {"format": MODEL_FORMAT, "format_version": MODEL_FORMAT_VERSION, "feature_layout": layout,
              "payload_sha256": hashlib.sha256(body).hexdigest(), "payload_bytes": len(body),
              "metadata": _json_safe(meta)}
    out = Path(path)
    from .dataset import write_atomic

    write_atomic(out, _MAGIC + json.dumps(header, sort_keys=True).encode("utf-8") + b"\n" + body, sync_dir=False)
    return out


def _read_header(p: Path) -> tuple[dict[str, Any], bytes]:
    if not p.is_file():
        raise FileNotFoundError(f"model file {str(p)!r} does not exist")
    data = p.read_bytes()
    if not data.startswith(_MAGIC):
        raise ValueError(f"model file {str(p)!r} is not a sqgrasp model (it does not start with the sqgrasp-model "
                         f"header); it was not unpickled")
    end = data.find(b"\n", len(_MAGIC))
    try:
        header = json.loads(data[len(_MAGIC):end].decode("utf-8")) if end > 0 else None
    except ValueError:
        header = None
    if not isinstance(header, dict) or header.get("format") != MODEL_FORMAT:
        raise ValueError(f"model file {str(p)!r} has a damaged header; it was not unpickled")
    if header.get("format_version") != MODEL_FORMAT_VERSION:
        raise ValueError(f"model file {str(p)!r} has format version {header.get('format_version')!r}: allowed "
                         f"{MODEL_FORMAT_VERSION}")
    body = data[end + 1:]
    if len(body) != header.get("payload_bytes") or hashlib.sha256(body).hexdigest() != header.get("payload_sha256"):
        raise ValueError(f"model file {str(p)!r} is damaged: its payload ({len(body)} bytes) does not match the "
                         f"header's size and SHA-256; it was not unpickled")
    return header, body


def model_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """What a model file holds (format, feature layout, training metadata), read from its header without
    unpickling anything."""
    return _read_header(Path(path))[0]


def load_model(path: str | os.PathLike[str], feature_layout: str | None = FEATURE_LAYOUT) -> GraspQualityModel:
    """Read a model written by save_model; its metadata is in `model.training_metadata_`.

    Model files are pickles, and unpickling runs code: load only files you trust. The header is checked
    first (sqgrasp marker, format version, feature layout, the payload's size and SHA-256), so a file
    that is not a sqgrasp model, or was cut or altered after it was written, is refused before anything
    is unpickled. Raises FileNotFoundError for a missing file and ValueError for a file that is not a
    sqgrasp model, or whose feature layout is not `feature_layout` (None accepts any)."""
    import io

    import joblib

    p = Path(path)
    header, body = _read_header(p)
    if feature_layout is not None and header.get("feature_layout") != feature_layout:
        raise ValueError(f"model file {str(p)!r} has feature layout {header.get('feature_layout')!r}: allowed "
                         f"{feature_layout!r}")
    try:
        payload = joblib.load(io.BytesIO(body))
    except Exception as exc:  # pickled from classes this installation lacks, say
        raise ValueError(f"model file {str(p)!r} is not a sqgrasp model: cannot read it ({type(exc).__name__}: {exc})") from None
    if not isinstance(payload, dict) or payload.get("format") != MODEL_FORMAT:
        raise ValueError(f"model file {str(p)!r} is not a sqgrasp model (no {MODEL_FORMAT!r} marker)")
    model = payload.get("model")
    if not isinstance(model, GraspQualityModel):
        raise ValueError(f"model file {str(p)!r} holds a {type(model).__name__}, not a GraspQualityModel")
    layout = payload.get("feature_layout")
    if layout == FEATURE_LAYOUT and getattr(model, "n_features_in_", None) != len(FEATURE_NAMES):
        raise ValueError(f"model file {str(p)!r} claims layout {layout!r} but its model takes "
                         f"{getattr(model, 'n_features_in_', None)} features, not {len(FEATURE_NAMES)}")
    model.training_metadata_ = dict(payload.get("metadata") or {})
    return model


_TABLE_COLUMNS = ("e1", "e2", "eta", "omega", "roll", "spread")


def _grasp_files(p: Path) -> list[Path]:
    """The Parquet files of a folder that is not a sqgrasp dataset: its own *.parquet, never a folder
    below it (a parent of several datasets would mix them, and their duplicated rows would land on
    both sides of a train/test split)."""
    from .dataset import MANIFEST

    nested = sorted(str(m.parent.relative_to(p)) for m in p.rglob(MANIFEST) if m.parent != p)
    if nested:
        listed = ", ".join(nested[:5]) + (", ..." if len(nested) > 5 else "")
        raise ValueError(f"data = {str(p)!r} is not one dataset: it holds {len(nested)} dataset folder(s) ({listed}); "
                         f"pass one of them")
    files = sorted(f for f in p.glob("*.parquet") if f.is_file())
    if not files:
        deeper = sum(1 for f in p.rglob("*.parquet") if f.is_file())
        raise ValueError(f"data folder {str(p)!r} holds no *.parquet file" +
                         (f" ({deeper} in folders below it: pass the folder that holds them)" if deeper else ""))
    return files


def _dataset_table(p: Path) -> Any:
    """A sqgrasp dataset folder read through its manifest: every chunk finished and verified, and no
    Parquet file the manifest does not list (rows copied in from another dataset)."""
    from .dataset import CHUNK_DIR, load_dataset, read_manifest

    manifest = read_manifest(p)
    table = load_dataset(p)  # refuses an unfinished or damaged dataset, naming the chunks
    listed = {f"{c}.parquet" for c in manifest["chunks"]}
    strays = sorted(str(f.relative_to(p)) for f in p.rglob("*.parquet")
                    if f.is_file() and not (f.parent == p / CHUNK_DIR and f.name in listed))
    if strays:
        shown = ", ".join(strays[:5]) + (", ..." if len(strays) > 5 else "")
        raise ValueError(f"dataset {str(p)!r} is mixed: {len(strays)} Parquet file(s) its manifest does not list "
                         f"({shown}); move them out or train on one dataset at a time")
    return table


def read_grasp_table(path: str | os.PathLike[str], extent: float = 180.0) -> tuple[NDArray[np.float64], NDArray[np.float64], str]:
    """Read grasp rows for training: a sqgrasp dataset folder (holding manifest.json; read with
    `load_dataset`, so an unfinished, damaged or mixed dataset is refused with the reason), a single
    Parquet file, or a folder of Parquet files (its own, not those of folders below it). Columns e1, e2,
    eta, omega, roll, spread and quality, plus optionally the features f0..f8 (otherwise computed from the
    angles). Returns (X (N, 9), quality (N,), 'sha256:...' of the rows read)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .dataset import MANIFEST
    from .features import features_from_angles

    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"data must be a path (str or os.PathLike), got {type(path).__name__}")
    p = Path(path)
    if p.is_dir() and (p / MANIFEST).exists():
        table = _dataset_table(p)
    else:
        if p.is_dir():
            files = _grasp_files(p)
        elif p.is_file():
            files = [p]
        else:
            raise FileNotFoundError(f"data path {str(p)!r} does not exist")
        tables = []
        for f in files:
            try:
                tables.append(pq.read_table(f))
            except (pa.ArrowException, OSError) as exc:
                raise ValueError(f"data file {str(f)!r} is not a readable Parquet file: {exc}") from None
        try:
            table = pa.concat_tables(tables, promote_options="default") if len(tables) > 1 else tables[0]
        except pa.ArrowException as exc:
            raise ValueError(f"data files under {str(p)!r} have incompatible columns: {exc}") from None
    names = set(table.column_names)
    if "quality" not in names:
        raise ValueError(f"dataset {str(p)!r} is unlabelled: no 'quality' column (columns: {sorted(names)})")
    if table.num_rows == 0:
        raise ValueError(f"dataset {str(p)!r} is empty: no rows")

    def col(name: str) -> NDArray[np.float64]:
        c = table.column(name)
        if c.null_count:
            raise ValueError(f"dataset {str(p)!r} has {c.null_count} missing value(s) in column {name!r}")
        return np.asarray(c.to_numpy(), dtype=np.float64)

    q = col("quality")
    if np.any(np.isnan(q)):
        raise ValueError(f"dataset {str(p)!r} has {int(np.isnan(q).sum())} unlabelled (NaN quality) row(s)")
    fcols = [f"f{i}" for i in range(len(FEATURE_NAMES))]
    n = table.num_rows
    X = np.full((n, len(FEATURE_NAMES)), np.nan)
    if all(c in names for c in fcols):  # stored features, where every f column is there
        for i, c in enumerate(fcols):
            X[:, i] = np.asarray(table.column(c).to_numpy(zero_copy_only=False), dtype=np.float64)
    todo = np.any(np.isnan(X), axis=1)
    if np.any(todo):
        missing = [c for c in _TABLE_COLUMNS if c not in names]
        if missing:
            raise ValueError(f"dataset {str(p)!r} lacks column(s) {missing} (and the features f0..f8)")
        cols = [col(c)[todo] for c in _TABLE_COLUMNS]
        X[todo] = features_from_angles(*cols, extent=extent)
    X = finite_array("features", X, shape=(None, len(FEATURE_NAMES)))
    q = finite_array("quality", q)
    return X, q, dataset_hash(X, q)


def _describe(metrics: dict[str, float] | None) -> str:
    if metrics is None:
        return "n/a"
    return (f"n={metrics['n']} error std={metrics['error_std']:.4f} rmse={metrics['rmse']:.4f} "
            f"mae={metrics['mae']:.4f} spearman={metrics['spearman']:.3f}")


def format_metrics(result: TrainingResult) -> str:
    """Two lines summarising train and test metrics."""
    return (f"train: {_describe(result.train_metrics)}\n"
            f"test:  {_describe(result.test_metrics)}\n"
            f"support vectors: {result.model.n_support_}")
