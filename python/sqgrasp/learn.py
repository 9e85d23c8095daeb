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
- `train_model` runs selection, fit and metrics and records the training metadata; it refuses a split
  whose test grasps repeat training grasps. `train_model(..., learner=name)` fits another learner.
- Other learners (`sqgrasp.learners`): `learners()` lists their names ("svr", "gp", "gbt", "mlp",
  "two_stage", "nearest_shape"), `make_learner(name, **params)` makes one; shape-grouped
  cross-validation of their hyper-parameters is in `sqgrasp.model_selection`, active learning in
  `sqgrasp.active`.
- Re-exported here: the selections and metrics of `sqgrasp.selection`, and the model files and training
  tables of `sqgrasp.model_io` (`save_model`, `load_model`: a JSON header checked before anything is
  unpickled; load only files you trust, unpickling runs code).
"""

from __future__ import annotations

import datetime
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.svm import SVR
from sklearn.utils.validation import check_is_fitted

from ._rbf import RBFExpansion
from ._validate import finite_array, integer, real
from .features import FEATURE_LAYOUT, FEATURE_NAMES

try:  # scikit-learn >= 1.6
    from sklearn.utils.validation import validate_data as _sk_validate_data
except ImportError:  # pragma: no cover - older scikit-learn
    _sk_validate_data = None

__all__ = [
    "GraspQualityModel", "MODEL_FORMAT", "MODEL_FORMAT_VERSION", "RBFExpansion", "Selection", "TrainingResult", "dataset_hash",
    "duplicated_across", "format_metrics",
    "kfold", "learners", "make_learner",
    "load_model", "model_info", "read_grasp_table", "regression_metrics", "save_model", "select_all", "select_paper",
    "select_threshold", "shape_groups", "spearman", "train_model",
]

from .model_io import (MODEL_FORMAT, MODEL_FORMAT_VERSION, _version, dataset_hash, load_model, model_info,  # noqa: E402
                       read_grasp_table, save_model)
from .selection import (Selection, _quality, kfold, regression_metrics, select_all, select_paper,  # noqa: E402
                        select_threshold, shape_groups, spearman)


def _validate(estimator: BaseEstimator, X: Any, y: Any = "no_validation", reset: bool = True, **kw: Any) -> Any:
    if _sk_validate_data is not None:
        return _sk_validate_data(estimator, X, y, reset=reset, **kw)
    return estimator._validate_data(X, y, reset=reset, **kw)  # pragma: no cover - scikit-learn < 1.6


# ----------------------------------------------------------------------------------------------------
# The RBF expansion f(X) = sum_t c_t exp(-gamma |(X - offset)/scale - s_t|^2) + b: sqgrasp._rbf (numpy only,
# so planning with a shipped prior imports no scikit-learn), the same class re-exported here

# ----------------------------------------------------------------------------------------------------
# The estimator


class GraspQualityModel(RegressorMixin, BaseEstimator):
    """Grasp quality regression f(X) by epsilon-SVR with the RBF kernel exp(-gamma |X - X'|^2) (eqs. (9)-(10)).

    Parameters: `epsilon` (tube half-width, 0.02), `gamma` (kernel width, the paper's sigma, 0.1), `C` (600),
    `scale_features` (standardise each feature before the kernel; off, as the paper), and SVR's `tol`,
    `cache_size` (MB) and `max_iter` (-1: no limit). Fitted attributes: `svr_`, `n_features_in_`,
    `support_vectors_` (in the input space), `dual_coef_` (n_sv,), `intercept_`, `feature_offset_` and
    `feature_scale_` (0 and 1 without scaling), `n_iter_` (libsvm iterations).
    It is the learner "svr" of `sqgrasp.learners` (gradient_kind "exact").
    """

    gradient_kind: ClassVar[str] = "exact"
    learner_name: ClassVar[str] = "svr"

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
# Training


def duplicated_across(X: Any, train: Any, test: Any) -> int:
    """How many of the rows `test` of X equal (bit for bit) one of the rows `train`."""
    x = np.ascontiguousarray(np.asarray(X, dtype=np.float64) + 0.0)  # + 0.0 folds -0.0 into 0.0
    seen = {x[i].tobytes() for i in np.asarray(train, dtype=np.intp)}
    return sum(x[i].tobytes() in seen for i in np.asarray(test, dtype=np.intp))


@dataclass(eq=False)
class TrainingResult:
    """A trained model, the selection it was trained on, train and test metrics, and the metadata that
    save_model stores with it."""

    model: Any
    selection: Selection
    train_metrics: dict[str, float]
    test_metrics: dict[str, float] | None
    metadata: dict[str, Any]


def train_model(X: Any, y: Any, groups: Any = None, *, selection: str | Selection = "paper", seed: int = 0,
                n_best: int = 150, n_test: int = 15, test_fraction: float = 0.1, threshold: float | None = None,
                model: Any = None, dataset_id: str | None = None,
                allow_duplicates: bool = False, learner: str | None = None,
                learner_params: dict[str, Any] | None = None) -> TrainingResult:
    """Select, fit and score: X (N, 9) features, y (N,) qualities, groups the shape of each row (default:
    X's (e1, e2) columns); selection 'paper' (select_paper with n_best, n_test), 'all' (select_all with
    test_fraction), 'threshold' (select_threshold) or a ready Selection; `model` defaults to
    GraspQualityModel(), or with `learner` (a name of learners()) to make_learner(learner, **learner_params)
    (pass one of model and learner). `dataset_id` (e.g. a dataset manifest hash) defaults to dataset_hash(X, y).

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
    if learner is not None:
        if model is not None:
            raise ValueError(f"pass model or learner, not both: got model = {type(model).__name__} and "
                             f"learner = {learner!r}")
        est = make_learner(learner, **dict(learner_params or {}))
    elif learner_params is not None:
        raise ValueError("learner_params needs learner (a name of learners()), got learner = None")
    else:
        est = GraspQualityModel() if model is None else model
    est.fit(x[sel.train], q[sel.train])
    train_metrics = regression_metrics(q[sel.train], est.predict(x[sel.train]))
    test_metrics = regression_metrics(q[sel.test], est.predict(x[sel.test])) if len(sel.test) else None
    metadata = {
        "dataset": dataset_id if dataset_id is not None else dataset_hash(x, q),
        "n_rows": int(len(x)), "n_train": int(len(sel.train)), "n_test": int(len(sel.test)),
        "selection": dict(sel.description), "hyperparameters": est.get_params(),
        "n_support": getattr(est, "n_support_", None), "train_metrics": train_metrics, "test_metrics": test_metrics,
        "sqgrasp_version": _version(), "feature_layout": FEATURE_LAYOUT, "feature_names": list(FEATURE_NAMES),
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    if not isinstance(est, GraspQualityModel):
        metadata["learner"] = getattr(type(est), "learner_name", type(est).__name__)
    est.training_metadata_ = metadata
    return TrainingResult(est, sel, train_metrics, test_metrics, metadata)


def _describe(metrics: dict[str, float] | None) -> str:
    if metrics is None:
        return "n/a"
    return (f"n={metrics['n']} error std={metrics['error_std']:.4f} rmse={metrics['rmse']:.4f} "
            f"mae={metrics['mae']:.4f} spearman={metrics['spearman']:.3f}")


def format_metrics(result: TrainingResult) -> str:
    """Two lines summarising train and test metrics."""
    return (f"train: {_describe(result.train_metrics)}\n"
            f"test:  {_describe(result.test_metrics)}\n" +
            (f"support vectors: {result.model.n_support_}" if isinstance(result.model, GraspQualityModel) else
             f"learner: {getattr(type(result.model), 'learner_name', type(result.model).__name__)}"))


def learners() -> tuple[str, ...]:
    """Names of the grasp-quality learners make_learner knows: ("svr", "gp", "gbt", "mlp", "two_stage")."""
    from .learners import learner_names

    return learner_names()


def make_learner(name: str, **params: Any) -> Any:
    """A new, unfitted learner by name (see learners() and sqgrasp.learners); "svr" is the paper's
    GraspQualityModel. Unknown names or parameters and bad values raise ValueError / TypeError naming them."""
    from .learners import make_learner as _make

    return _make(name, **params)
