"""Pluggable grasp-quality learners (issue 21): one protocol, six implementations, a registry.

- `Learner`: the protocol the planner, the benchmarks and `train_model` use: `fit(X, y)`, `predict(X)`,
  `value_and_gradient(X)` -> (f (N,), df/dX (N, d)), a class attribute `gradient_kind` ("exact", or
  "finite_difference" where the model has no usable derivative and central differences are taken), and
  optionally `predict_std(X)` (predictive standard deviation, for active learning).
- Implementations, each a scikit-learn regressor that passes `check_estimator`:
  "svr" `sqgrasp.learn.GraspQualityModel` (the paper's RBF SVR, unchanged; exact gradient),
  "gp" `GPLearner` (Gaussian-process regression, kernel C * RBF(ARD) + white noise, hyper-parameters by
  marginal likelihood; exact gradient of the mean, `predict_std`, and `expansion()` as an RBF expansion so
  the paper's planner `sqgrasp.planner.plan_grasps` runs on it unchanged),
  "gbt" `GBTLearner` (HistGradientBoostingRegressor; piecewise constant, so its gradient is declared
  finite-difference and is zero almost everywhere),
  "mlp" `MLPLearner` (a small tanh MLP on standardised features and targets; exact gradient by
  back-propagation),
  "two_stage" `TwoStageLearner` (for all data, zero-quality grasps included: P(force closure | X) from a
  classifier times E[quality | X, force closure] from any regressor above),
  "nearest_shape" `NearestShapeLearner` (a grasp library: the simulated grasps of the nearest training
  shapes; it plans the best of them, and on a dense grid of shapes those plans are the best of all here).
- `learner_names()`, `make_learner(name, **params)` (bad names or values raise at once, naming them),
  `learner_name(model)`, `plan_grasp_any(model, e1, e2)` (`sqgrasp.planner.plan_grasp`, which plans every
  learner: the paper's ascent for models with an RBF expansion, from random octant seeds otherwise).
"""

from __future__ import annotations

from typing import Any, Callable, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, RegressorMixin, clone
from sklearn.utils.validation import check_is_fitted

from ._rng import stable_rng
from ._validate import integer, real
from .learn import GraspQualityModel, RBFExpansion, _validate

__all__ = ["GBTLearner", "GPLearner", "LEARNERS", "Learner", "MLPLearner", "NearestShapeLearner", "TwoStageLearner",
           "finite_difference_gradient", "learner_name", "learner_names", "make_learner", "plan_grasp_any"]


@runtime_checkable
class Learner(Protocol):
    """What sqgrasp needs of a grasp-quality model. `gradient_kind` is "exact" or "finite_difference";
    `predict_std` (optional) returns the predictive standard deviation (N,)."""

    gradient_kind: ClassVar[str]

    def fit(self, X: Any, y: Any) -> Any:
        """Fit on features X (N, d) and qualities y (N,); return self."""

    def predict(self, X: Any) -> NDArray[np.float64]:
        """Predicted quality (N,)."""

    def value_and_gradient(self, X: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(f(X) (N,), df/dX (N, d))."""


def finite_difference_gradient(predict: Callable[[NDArray[np.float64]], NDArray[np.float64]], X: NDArray[np.float64],
                               step: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(predict(X), central-difference df/dX with step `step`) for X (N, d); 2 d + 1 predictions in one batch."""
    x = np.asarray(X, dtype=np.float64)
    n, d = x.shape
    stack = np.repeat(x[None, :, :], 2 * d + 1, axis=0)
    for j in range(d):
        stack[1 + 2 * j, :, j] += step
        stack[2 + 2 * j, :, j] -= step
    v = np.asarray(predict(stack.reshape(-1, d)), dtype=np.float64).reshape(2 * d + 1, n)
    grad = np.empty((n, d))
    for j in range(d):
        grad[:, j] = (v[1 + 2 * j] - v[2 + 2 * j]) / (2.0 * step)
    return v[0], grad


def _bool(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a bool, got {type(value).__name__} {value!r}")
    return bool(value)


def _seed(name: str, value: Any) -> int:
    return integer(name, value, low=0, high=2**32 - 1)


def _standardise(X: NDArray[np.float64], on: bool) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    if not on:
        return np.zeros(X.shape[1]), np.ones(X.shape[1])
    offset = X.mean(axis=0)
    scale = X.std(axis=0)
    return offset, np.where(scale > 1e-12 * np.maximum(1.0, np.abs(offset)), scale, 1.0)


def _target_scale(y: NDArray[np.float64]) -> tuple[float, float]:
    m = float(y.mean())
    s = float(y.std())
    return m, (s if s > 1e-12 * max(1.0, abs(m)) else 1.0)


class _Base(RegressorMixin, BaseEstimator):
    """Shared plumbing: input checks and value_and_gradient from `_value_and_gradient` on checked input."""

    gradient_kind: ClassVar[str] = "exact"
    learner_name: ClassVar[str] = ""

    def _check_params(self) -> None:  # pragma: no cover - every learner overrides it
        raise NotImplementedError

    def _checked(self, X: Any) -> NDArray[np.float64]:
        check_is_fitted(self, "n_features_in_")
        return _validate(self, X, reset=False, dtype=np.float64)

    def value_and_gradient(self, X: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(f(X) (N,), df/dX (N, d)): exact where `gradient_kind` is "exact", central differences otherwise."""
        return self._value_and_gradient(self._checked(X))

    def gradient(self, X: Any) -> NDArray[np.float64]:
        """df/dX (N, d)."""
        return self.value_and_gradient(X)[1]

    def _value_and_gradient(self, X: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return finite_difference_gradient(self._predict_checked, X, float(getattr(self, "fd_step", 1e-4)))

    def predict(self, X: Any) -> NDArray[np.float64]:
        """Predicted quality (N,)."""
        return self._predict_checked(self._checked(X))

    def _predict_checked(self, X: NDArray[np.float64]) -> NDArray[np.float64]:  # pragma: no cover
        raise NotImplementedError


# ----------------------------------------------------------------------------------------------------
# Gaussian process


class GPLearner(_Base):
    """Gaussian-process regression of quality with the kernel C * exp(-|(X - X')/l|^2 / 2) + white noise
    (one length scale per feature, ARD), on targets standardised to zero mean and unit variance, the kernel's
    hyper-parameters by maximum marginal likelihood (L-BFGS-B from `length_scale`, `constant`,
    `noise_level`, plus `n_restarts_optimizer` random restarts; `optimize=False` keeps them).

    GP training is cubic in the number of grasps: at most `max_train` rows (a random subset, drawn from
    `random_state`) are used. `kernel` (a ConstantKernel * RBF + WhiteKernel, e.g. another fit's `kernel_`)
    replaces the starting kernel; with optimize=False it is used as it is. The mean is an RBF expansion over those rows (`expansion()`); its gradient is
    exact. `predict_std` is the predictive standard deviation of an observation (white noise included).
    Fitted: `gp_` (sklearn GaussianProcessRegressor), `kernel_`, `y_mean_`, `y_scale_`, `n_train_used_`.
    """

    gradient_kind: ClassVar[str] = "exact"
    learner_name: ClassVar[str] = "gp"

    def __init__(self, length_scale: float = 1.0, constant: float = 1.0, noise_level: float = 0.1,
                 optimize: bool = True, n_restarts_optimizer: int = 0, max_train: int = 2000,
                 random_state: int = 0, kernel: Any = None) -> None:
        self.kernel = kernel
        self.length_scale = length_scale
        self.constant = constant
        self.noise_level = noise_level
        self.optimize = optimize
        self.n_restarts_optimizer = n_restarts_optimizer
        self.max_train = max_train
        self.random_state = random_state

    def _check_params(self) -> None:
        real("length_scale", self.length_scale, low=0.0, low_open=True)
        real("constant", self.constant, low=0.0, low_open=True)
        real("noise_level", self.noise_level, low=0.0, low_open=True)
        _bool("optimize", self.optimize)
        integer("n_restarts_optimizer", self.n_restarts_optimizer, low=0)
        integer("max_train", self.max_train, low=1)
        _seed("random_state", self.random_state)
        if self.kernel is not None:
            from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Product, Sum, WhiteKernel

            k = self.kernel
            if not (isinstance(k, Sum) and isinstance(k.k1, Product) and isinstance(k.k1.k1, ConstantKernel)
                    and isinstance(k.k1.k2, RBF) and isinstance(k.k2, WhiteKernel)):
                raise ValueError(f"kernel = {k!r} is not allowed: None, or ConstantKernel * RBF + WhiteKernel "
                                 f"(e.g. a fitted GPLearner's kernel_)")

    def _kernel(self, d: int) -> Any:
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

        if self.kernel is not None:
            return clone(self.kernel)
        return (ConstantKernel(float(self.constant), (1e-3, 1e3))
                * RBF(np.full(d, float(self.length_scale)), (1e-2, 1e3))
                + WhiteKernel(float(self.noise_level), (1e-6, 1e1)))

    def fit(self, X: Any, y: Any) -> GPLearner:
        """Fit on X (N, d), y (N,) (at most max_train rows of them); returns self."""
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor

        self._check_params()
        X, y = _validate(self, X, y, y_numeric=True, dtype=np.float64)
        if len(X) > self.max_train:
            rows = np.sort(stable_rng(int(self.random_state), f"GPLearner|n={len(X)}").choice(
                len(X), int(self.max_train), replace=False))
            X, y = X[rows], y[rows]
        self.y_mean_, self.y_scale_ = _target_scale(y)
        gp = GaussianProcessRegressor(self._kernel(X.shape[1]), alpha=1e-10, normalize_y=False,
                                      optimizer="fmin_l_bfgs_b" if self.optimize else None,
                                      n_restarts_optimizer=int(self.n_restarts_optimizer),
                                      random_state=int(self.random_state), copy_X_train=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)  # a bound reached is not an error here
            gp.fit(X, (y - self.y_mean_) / self.y_scale_)
        self.gp_ = gp
        self.kernel_ = gp.kernel_
        self.n_train_used_ = int(len(X))
        return self

    def _parts(self) -> tuple[float, NDArray[np.float64]]:
        k = self.kernel_.k1  # Product(ConstantKernel, RBF)
        ls = np.broadcast_to(np.asarray(k.k2.length_scale, dtype=np.float64), (self.n_features_in_,))
        return float(k.k1.constant_value), np.array(ls)

    def expansion(self) -> RBFExpansion:
        """The posterior mean as an RBF expansion (gamma 1/2, scale = the length scales), equal to predict up
        to rounding; `sqgrasp.planner.plan_grasps(model.expansion(), e1, e2)` plans with it."""
        check_is_fitted(self, "gp_")
        c, ls = self._parts()
        alpha = np.ravel(self.gp_.alpha_)
        return RBFExpansion(self.gp_.X_train_ / ls, c * alpha * self.y_scale_, self.y_mean_, 0.5,
                            np.zeros(len(ls)), ls)

    def _predict_checked(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(self.gp_.predict(X), dtype=np.float64) * self.y_scale_ + self.y_mean_

    def _value_and_gradient(self, X: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return self.expansion().value_and_gradient(X)

    def predict_std(self, X: Any) -> NDArray[np.float64]:
        """Predictive standard deviation (N,) of a simulated quality at X (the white noise included)."""
        X = self._checked(X)
        return np.asarray(self.gp_.predict(X, return_std=True)[1], dtype=np.float64) * self.y_scale_


# ----------------------------------------------------------------------------------------------------
# Gradient-boosted trees


class GBTLearner(_Base):
    """Gradient-boosted regression trees (sklearn HistGradientBoostingRegressor, squared error, no early
    stopping). Trees are piecewise constant: `value_and_gradient` takes central differences with step
    `fd_step` (declared: gradient_kind = "finite_difference"), which are zero almost everywhere, so a planner
    on it relies on its seeds. Fitted: `model_`."""

    gradient_kind: ClassVar[str] = "finite_difference"
    learner_name: ClassVar[str] = "gbt"

    def __init__(self, learning_rate: float = 0.1, max_iter: int = 300, max_leaf_nodes: int = 31,
                 min_samples_leaf: int = 20, l2_regularization: float = 0.0, fd_step: float = 1e-3,
                 random_state: int = 0) -> None:
        self.learning_rate = learning_rate
        self.max_iter = max_iter
        self.max_leaf_nodes = max_leaf_nodes
        self.min_samples_leaf = min_samples_leaf
        self.l2_regularization = l2_regularization
        self.fd_step = fd_step
        self.random_state = random_state

    def _check_params(self) -> None:
        real("learning_rate", self.learning_rate, low=0.0, low_open=True)
        integer("max_iter", self.max_iter, low=1)
        integer("max_leaf_nodes", self.max_leaf_nodes, low=2)
        integer("min_samples_leaf", self.min_samples_leaf, low=1)
        real("l2_regularization", self.l2_regularization, low=0.0)
        real("fd_step", self.fd_step, low=0.0, low_open=True)
        _seed("random_state", self.random_state)

    def fit(self, X: Any, y: Any) -> GBTLearner:
        """Fit on X (N, d), y (N,); returns self."""
        from sklearn.ensemble import HistGradientBoostingRegressor

        self._check_params()
        X, y = _validate(self, X, y, y_numeric=True, dtype=np.float64)
        self.model_ = HistGradientBoostingRegressor(
            learning_rate=float(self.learning_rate), max_iter=int(self.max_iter), max_leaf_nodes=int(self.max_leaf_nodes),
            min_samples_leaf=int(self.min_samples_leaf), l2_regularization=float(self.l2_regularization),
            early_stopping=False, random_state=int(self.random_state)).fit(X, y)
        self.n_iter_ = int(self.model_.n_iter_)
        return self

    def _predict_checked(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(self.model_.predict(X), dtype=np.float64)


# ----------------------------------------------------------------------------------------------------
# Multi-layer perceptron

_ACT: dict[str, tuple[Callable[[Any], Any], Callable[[Any, Any], Any]]] = {
    # name -> (activation, derivative given (pre-activation, activation))
    "tanh": (np.tanh, lambda z, a: 1.0 - a * a),
    "relu": (lambda z: np.maximum(z, 0.0), lambda z, a: (z > 0.0).astype(np.float64)),
    "logistic": (lambda z: 1.0 / (1.0 + np.exp(-z)), lambda z, a: a * (1.0 - a)),
    "identity": (lambda z: z, lambda z, a: np.ones_like(z)),
}


def _mlp_forward_backward(net: Any, Z: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Output (N,) and d output / d Z (N, d) of a fitted sklearn MLP (one output) at standardised inputs Z."""
    act, dact = _ACT[net.activation]
    a = Z
    layers = []
    for i, (W, b) in enumerate(zip(net.coefs_, net.intercepts_)):
        z = a @ W + b
        last = i == len(net.coefs_) - 1
        f, df = _ACT[net.out_activation_] if last else (act, dact)
        a = f(z)
        layers.append((z, a, df))
    g = np.ones((len(Z), 1))
    for i in range(len(net.coefs_) - 1, -1, -1):
        z, a_i, df = layers[i]
        g = (g * df(z, a_i)) @ net.coefs_[i].T
    return layers[-1][1][:, 0], g


class MLPLearner(_Base):
    """A small multi-layer perceptron (sklearn MLPRegressor, Adam, `activation` tanh by default) on standardised
    features (`scale_features`) and standardised targets. The gradient is exact (back-propagation through the
    fitted weights). Fitted: `net_`, `feature_offset_`, `feature_scale_`, `y_mean_`, `y_scale_`."""

    gradient_kind: ClassVar[str] = "exact"
    learner_name: ClassVar[str] = "mlp"

    def __init__(self, hidden_layer_sizes: tuple[int, ...] = (64, 64), activation: str = "tanh", alpha: float = 1e-4,
                 learning_rate_init: float = 1e-3, max_iter: int = 500, scale_features: bool = True,
                 random_state: int = 0) -> None:
        self.hidden_layer_sizes = hidden_layer_sizes
        self.activation = activation
        self.alpha = alpha
        self.learning_rate_init = learning_rate_init
        self.max_iter = max_iter
        self.scale_features = scale_features
        self.random_state = random_state

    def _check_params(self) -> None:
        h = self.hidden_layer_sizes
        if not isinstance(h, (tuple, list)) or not h or not all(
                isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 1 for v in h):
            raise ValueError(f"hidden_layer_sizes = {h!r} is not allowed: a non-empty tuple of positive integers")
        if self.activation not in _ACT:
            raise ValueError(f"activation = {self.activation!r} is not known: allowed {sorted(_ACT)}")
        real("alpha", self.alpha, low=0.0)
        real("learning_rate_init", self.learning_rate_init, low=0.0, low_open=True)
        integer("max_iter", self.max_iter, low=1)
        _bool("scale_features", self.scale_features)
        _seed("random_state", self.random_state)

    def fit(self, X: Any, y: Any) -> MLPLearner:
        """Fit on X (N, d), y (N,); returns self (a ConvergenceWarning when max_iter ends the training)."""
        from sklearn.neural_network import MLPRegressor

        self._check_params()
        X, y = _validate(self, X, y, y_numeric=True, dtype=np.float64)
        self.feature_offset_, self.feature_scale_ = _standardise(X, bool(self.scale_features))
        self.y_mean_, self.y_scale_ = _target_scale(y)
        self.net_ = MLPRegressor(hidden_layer_sizes=tuple(int(v) for v in self.hidden_layer_sizes), activation=self.activation,
                                 alpha=float(self.alpha), learning_rate_init=float(self.learning_rate_init),
                                 max_iter=int(self.max_iter), random_state=int(self.random_state))
        self.net_.fit((X - self.feature_offset_) / self.feature_scale_, (y - self.y_mean_) / self.y_scale_)
        self.n_iter_ = int(self.net_.n_iter_)
        return self

    def _predict_checked(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        z = (X - self.feature_offset_) / self.feature_scale_
        return np.asarray(self.net_.predict(z), dtype=np.float64).reshape(-1) * self.y_scale_ + self.y_mean_

    def _value_and_gradient(self, X: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        out, g = _mlp_forward_backward(self.net_, (X - self.feature_offset_) / self.feature_scale_)
        return out * self.y_scale_ + self.y_mean_, g * (self.y_scale_ / self.feature_scale_)


# ----------------------------------------------------------------------------------------------------
# Two stages: P(force closure) x E[quality | force closure]

_CLASSIFIERS = ("mlp", "gbt")


class TwoStageLearner(_Base):
    """f(X) = p(X) g(X) + (1 - p(X)) m0, for training on every grasp, zero-quality ones included: p(X) =
    P(quality > threshold | X), g the quality of the grasps above threshold, m0 the mean quality of the others
    (0 for simulated qualities, where a grasp that is not force closure scores 0, so f = p g):
    a classifier of force closure (`classifier` "mlp": sklearn MLPClassifier, smooth, exact gradient; "gbt":
    HistGradientBoostingClassifier, finite differences; `classifier_params` override the defaults, e.g.
    {"max_iter": 200}) times a regressor (`regressor`, any name of
    `learner_names()` but "two_stage", with `regressor_params`) fitted on the grasps above `threshold` only.
    With one class only in y the probability is that class's (1 or 0). gradient_kind is "exact" for an mlp
    classifier over a regressor with an exact gradient (the product rule), finite differences otherwise
    (`fd_step`); the class says "exact" (its default), a fitted model's `gradient_kind_` says which it uses.
    Fitted: `classifier_` (None with one class), `p_constant_`, `low_mean_`, `regressor_`, `gradient_kind_`."""

    gradient_kind: ClassVar[str] = "exact"
    learner_name: ClassVar[str] = "two_stage"

    def __init__(self, regressor: str = "svr", regressor_params: dict[str, Any] | None = None,
                 classifier: str = "mlp", classifier_params: dict[str, Any] | None = None, threshold: float = 0.0,
                 fd_step: float = 1e-4, random_state: int = 0) -> None:
        self.regressor = regressor
        self.regressor_params = regressor_params
        self.classifier = classifier
        self.classifier_params = classifier_params
        self.threshold = threshold
        self.fd_step = fd_step
        self.random_state = random_state

    def _check_params(self) -> None:
        if self.regressor not in LEARNERS or self.regressor == "two_stage":
            raise ValueError(f"regressor = {self.regressor!r} is not allowed: one of "
                             f"{[n for n in LEARNERS if n != 'two_stage']}")
        if self.regressor_params is not None and not isinstance(self.regressor_params, dict):
            raise TypeError(f"regressor_params must be a dict or None, got {type(self.regressor_params).__name__}")
        if self.classifier_params is not None and not isinstance(self.classifier_params, dict):
            raise TypeError(f"classifier_params must be a dict or None, got {type(self.classifier_params).__name__}")
        if self.classifier not in _CLASSIFIERS:
            raise ValueError(f"classifier = {self.classifier!r} is not known: allowed {list(_CLASSIFIERS)}")
        real("threshold", self.threshold)
        real("fd_step", self.fd_step, low=0.0, low_open=True)
        _seed("random_state", self.random_state)
        _make(self.regressor, dict(self.regressor_params or {}))

    def fit(self, X: Any, y: Any) -> TwoStageLearner:
        """Fit the classifier on (X, y > threshold) and the regressor on the rows above threshold; returns self."""
        self._check_params()
        X, y = _validate(self, X, y, y_numeric=True, dtype=np.float64)
        label = y > float(self.threshold)
        self.classifier_ = None
        self.p_constant_ = float(label.mean())
        self.low_mean_ = float(y[~label].mean()) if np.any(~label) else 0.0
        self.feature_offset_, self.feature_scale_ = _standardise(X, True)
        if 0 < label.sum() < len(label):
            if self.classifier == "mlp":
                from sklearn.neural_network import MLPClassifier

                kw = {"hidden_layer_sizes": (32, 32), "activation": "tanh", "alpha": 1e-3, "max_iter": 500,
                      "random_state": int(self.random_state), **(self.classifier_params or {})}
                clf = MLPClassifier(**kw)
            else:
                from sklearn.ensemble import HistGradientBoostingClassifier

                kw = {"max_iter": 200, "early_stopping": False, "random_state": int(self.random_state),
                      **(self.classifier_params or {})}
                clf = HistGradientBoostingClassifier(**kw)
            self.classifier_ = clf.fit((X - self.feature_offset_) / self.feature_scale_, label)
        rows = label if label.sum() >= 2 else np.ones(len(y), dtype=bool)
        self.regressor_ = _make(self.regressor, dict(self.regressor_params or {})).fit(X[rows], y[rows])
        self.gradient_kind_ = "exact" if self._exact() else "finite_difference"
        return self

    def predict_proba_closure(self, X: Any) -> NDArray[np.float64]:
        """P(quality > threshold | X) (N,)."""
        return self._proba(self._checked(X))

    def _proba(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.classifier_ is None:
            return np.full(len(X), self.p_constant_)
        z = (X - self.feature_offset_) / self.feature_scale_
        return np.asarray(self.classifier_.predict_proba(z)[:, 1], dtype=np.float64)

    def _predict_checked(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        p = self._proba(X)
        return p * np.asarray(self.regressor_.predict(X), dtype=np.float64) + (1.0 - p) * self.low_mean_

    def _exact(self) -> bool:
        return (self.classifier == "mlp" or self.classifier_ is None) and \
            getattr(type(self.regressor_), "gradient_kind", "exact") == "exact"

    def _value_and_gradient(self, X: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if not self._exact():
            return finite_difference_gradient(self._predict_checked, X, float(self.fd_step))
        r, dr = self.regressor_.value_and_gradient(X)
        m0 = self.low_mean_
        if self.classifier_ is None:
            p = self.p_constant_
            return p * r + (1.0 - p) * m0, p * dr
        p, dp = _mlp_forward_backward(self.classifier_, (X - self.feature_offset_) / self.feature_scale_)
        dp = dp / self.feature_scale_
        return p * r + (1.0 - p) * m0, dp * (r - m0)[:, None] + p[:, None] * dr


# ----------------------------------------------------------------------------------------------------
# Nearest simulated shape (a grasp library)


class NearestShapeLearner(_Base):
    """A grasp library: the quality of a grasp on a shape is read off the simulated grasps of the nearest
    training shapes. The first `n_shape` features are the shape part (the paper's e1, e2). A query takes the
    `n_shapes` (default 3: it planned better than 1 on four of five held-out sets) training shapes nearest to
    its shape part (Euclidean; of equally near ones the first in sorted order) and on each the mean quality
    of its `n_neighbors` training grasps nearest to the query's grasp part (Euclidean); the shapes' values
    are averaged with weights 1 / distance (Shepard's interpolation; a shape at distance 0 alone). Nothing is smoothed across grasps: planning on a shape
    ascends from (and, the gradient being zero, stays at) the simulated grasps of its nearest training shape
    (`planning_seeds`), so a planned grasp was simulated on a shape next to the one asked about, never
    extrapolated. That is why it plans well where smooth regressors fail: quality has cliffs (a grasp one
    step from a good one scores 0) and a smooth model's maxima sit on them; a library's do not. It needs
    dense shape coverage, best with the same grasps on every shape, so that n_shapes > 1 compares like with
    like (`sqgrasp.sampling.shape_grid_protocol`).

    The prediction is piecewise constant in the grasp part: its gradient there is zero wherever it is
    defined (away from the cells' boundaries), and `value_and_gradient` returns zero for the whole
    gradient, so the planner's ascent stays on the stored grasps. Fitted: `shapes_` (S, n_shape) the sorted
    distinct training shapes, `shape_rows_` the training rows of each, `X_`, `y_`."""

    gradient_kind: ClassVar[str] = "exact"
    learner_name: ClassVar[str] = "nearest_shape"

    def __init__(self, n_shape: int = 2, n_shapes: int = 3, n_neighbors: int = 1) -> None:
        self.n_shape = n_shape
        self.n_shapes = n_shapes
        self.n_neighbors = n_neighbors

    def _check_params(self) -> None:
        integer("n_shape", self.n_shape, low=0)
        integer("n_shapes", self.n_shapes, low=1)
        integer("n_neighbors", self.n_neighbors, low=1)

    def fit(self, X: Any, y: Any) -> NearestShapeLearner:
        """Store X (N, d), y (N,) grouped by shape; returns self."""
        from scipy.spatial import cKDTree

        self._check_params()
        X, y = _validate(self, X, y, y_numeric=True, dtype=np.float64)
        self.n_shape_ = min(int(self.n_shape), X.shape[1])
        self.shapes_, labels = np.unique(X[:, :self.n_shape_], axis=0, return_inverse=True)
        labels = np.ravel(labels)
        self.shape_rows_ = [np.flatnonzero(labels == k) for k in range(len(self.shapes_))]
        self.X_, self.y_ = X.copy(), y.astype(np.float64, copy=True)
        self._trees = ([cKDTree(X[rows, self.n_shape_:]) for rows in self.shape_rows_]
                       if X.shape[1] > self.n_shape_ else None)
        return self

    def nearest_shapes(self, shape_part: Any, k: int | None = None) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
        """(indices into `shapes_` (M, k), distances (M, k)) of the k (default n_shapes, at most all)
        training shapes nearest to each row of shape_part (M, n_shape), nearest first."""
        check_is_fitted(self, "shapes_")
        k = min(int(self.n_shapes) if k is None else integer("k", k, low=1), len(self.shapes_))
        a = np.asarray(shape_part, dtype=np.float64)
        a = a[None, :] if a.ndim == 1 else a
        if a.ndim != 2 or a.shape[1] != self.n_shape_:
            raise ValueError(f"shape_part must have shape (M, {self.n_shape_}) (the n_shape columns), got {np.shape(shape_part)}")
        idx = np.empty((len(a), k), dtype=np.intp)
        dist = np.empty((len(a), k))
        for lo in range(0, len(a), 4096):  # bounded memory for large queries
            d = np.sqrt(((a[lo:lo + 4096, None, :] - self.shapes_[None, :, :]) ** 2).sum(axis=2))
            order = np.argsort(d, axis=1, kind="stable")[:, :k]  # equally near: the first shape first
            idx[lo:lo + 4096] = order
            dist[lo:lo + 4096] = np.take_along_axis(d, order, axis=1)
        return idx, dist

    def _on_shape(self, k: int, Xb: NDArray[np.float64]) -> NDArray[np.float64]:
        """Mean quality of shape k's n_neighbors training grasps nearest to each grasp part of Xb."""
        rows = self.shape_rows_[k]
        m = min(int(self.n_neighbors), len(rows))
        if self._trees is None:  # no grasp part: every row of the shape is as near
            return np.full(len(Xb), self.y_[rows[:m]].mean())
        _, j = self._trees[k].query(Xb, k=m)
        return self.y_[rows[np.asarray(j).reshape(len(Xb), m)]].mean(axis=1)

    def _predict_checked(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        idx, dist = self.nearest_shapes(X[:, :self.n_shape_])
        exact = dist[:, :1] <= 0.0
        w = np.where(exact, (np.arange(idx.shape[1]) == 0)[None, :].astype(np.float64),
                     1.0 / np.maximum(dist, np.finfo(np.float64).tiny))
        w /= w.sum(axis=1, keepdims=True)
        out = np.zeros(len(X))
        for c in range(idx.shape[1]):
            for k in np.unique(idx[:, c]):
                q = np.flatnonzero(idx[:, c] == k)
                out[q] += w[q, c] * self._on_shape(int(k), X[q, self.n_shape_:])
        return out

    def _value_and_gradient(self, X: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return self._predict_checked(X), np.zeros_like(X)

    def planning_seeds(self, shape_part: Any) -> NDArray[np.float64]:
        """The grasp parts (M, d - n_shape) of the nearest training shape's simulated grasps: where the
        planner starts (and, the gradient being zero, ends)."""
        k = int(self.nearest_shapes(np.atleast_2d(np.asarray(shape_part, dtype=np.float64)), 1)[0][0, 0])
        return self.X_[self.shape_rows_[k], self.n_shape_:].copy()


# ----------------------------------------------------------------------------------------------------
# Registry

LEARNERS: dict[str, type] = {"svr": GraspQualityModel, "gp": GPLearner, "gbt": GBTLearner, "mlp": MLPLearner,
                             "two_stage": TwoStageLearner, "nearest_shape": NearestShapeLearner}
"""Learner name -> its class."""


def learner_names() -> tuple[str, ...]:
    """The names `make_learner` knows: ("svr", "gp", "gbt", "mlp", "two_stage", "nearest_shape")."""
    return tuple(LEARNERS)


def _make(name: str, params: dict[str, Any]) -> Any:
    if not isinstance(name, str):
        raise TypeError(f"learner must be a name (str), got {type(name).__name__} {name!r}")
    if name not in LEARNERS:
        raise ValueError(f"learner = {name!r} is not known: allowed {list(LEARNERS)}")
    cls = LEARNERS[name]
    allowed = sorted(cls().get_params())
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ValueError(f"learner {name!r} has no parameter(s) {unknown}: allowed {allowed}")
    model = cls(**params)
    model._check_params()  # bad values are refused here, naming the parameter, not at fit
    return model


def make_learner(name: str, **params: Any) -> Any:
    """A new, unfitted learner `name` (one of learner_names()) with `params`; unknown names, unknown
    parameters and bad values raise ValueError or TypeError naming them. make_learner("svr") is the
    paper's GraspQualityModel()."""
    return _make(name, params)


def learner_name(model: Any) -> str:
    """The registry name of a learner instance ("svr", "gp", ...); TypeError for anything else."""
    for name, cls in LEARNERS.items():
        if isinstance(model, cls):
            return name
    raise TypeError(f"model must be a sqgrasp learner ({', '.join(c.__name__ for c in LEARNERS.values())}), got "
                    f"{type(model).__name__}")


def is_learner(model: Any) -> bool:
    """Whether `model` is an instance of one of the registered learner classes."""
    return isinstance(model, tuple(LEARNERS.values()))


# ----------------------------------------------------------------------------------------------------
# Planning with any learner


def plan_grasp_any(model: Any, e1: float, e2: float, *, n_seeds: int = 2000, seed: int = 0, step: float = 0.01,
                   tol: float = 1e-9, max_iter: int = 2000, extent: float = 180.0) -> Any:
    """One planned grasp (a `sqgrasp.planner.PlannedGrasp`) for Superquadric(e1, e2) with any fitted learner:
    `sqgrasp.planner.plan_grasp`, which plans every learner (svr and gp exactly as the paper, seeded at the
    support vectors / training rows; the others from `n_seeds` random seeds of the octant, stream `seed`)."""
    from .planner import plan_grasp

    if not is_learner(model):
        raise TypeError(f"model must be a sqgrasp learner, got {type(model).__name__}")
    return plan_grasp(model, e1, e2, n_seeds=n_seeds, seed=seed, step=step, tol=tol, max_iter=max_iter,
                      extent=extent)


def clone_learner(model: Any) -> Any:
    """An unfitted copy with the same parameters (sklearn.base.clone)."""
    return clone(model)
