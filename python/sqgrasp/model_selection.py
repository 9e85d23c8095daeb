"""Hyper-parameters by cross-validation grouped by shape (issue 21): no shape is in the training and the
test side of one fold, so the error is the error on shapes the model has never seen.

- `shape_folds(groups, n_splits)`: sklearn GroupKFold over the shapes, as `Selection`s.
- `grouped_cv(model, X, y, groups, n_splits)`: out-of-fold predictions of a learner and their metrics
  (every row predicted by the fold that held its shape out).
- `select_hyperparameters(learner, X, y, groups, grid)`: every candidate of `grid` (for "svr" the paper's
  values are always one candidate) scored by grouped CV; the best by RMSE, and what it gains over the paper's
  (or the default) candidate.
- `DEFAULT_GRIDS`: the candidates tried when no grid is given.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.base import clone

from ._validate import finite_array, integer
from .selection import Selection, _quality, regression_metrics, shape_groups

__all__ = ["CVResult", "DEFAULT_GRIDS", "PAPER_SVR", "grouped_cv", "select_hyperparameters", "shape_folds"]

PAPER_SVR: dict[str, Any] = {"epsilon": 0.02, "gamma": 0.1, "C": 600.0}
"""The paper's SVR settings (§V), always a candidate of the SVR's search."""

DEFAULT_GRIDS: dict[str, dict[str, list[Any]]] = {
    "svr": {"epsilon": [0.01, 0.02], "gamma": [0.1, 0.3, 1.0], "C": [10.0, 100.0, 600.0]},
    "gp": {"noise_level": [0.1]},  # its kernel is fitted by marginal likelihood: one candidate
    "gbt": {"learning_rate": [0.05, 0.1], "max_leaf_nodes": [15, 31], "min_samples_leaf": [10, 30]},
    "mlp": {"hidden_layer_sizes": [(32, 32), (64, 64)], "alpha": [1e-4, 1e-2]},
    "two_stage": {"classifier": ["mlp", "gbt"]},
}
"""Learner name -> parameter name -> values tried (their product) when select_hyperparameters gets no grid."""


def shape_folds(groups: Any, n_splits: int = 3) -> list[Selection]:
    """GroupKFold folds over rows labelled by shape (`groups`: (N,) labels or (N, k) rows, e.g. the (e1, e2)
    columns): fold i tests on the rows of about 1/n_splits of the shapes and trains on the others."""
    from sklearn.model_selection import GroupKFold

    g = np.asarray(groups)
    labels, keys = shape_groups(g, len(g))
    n_splits = integer("n_splits", n_splits, low=2, high=max(2, len(keys)))
    if len(keys) < n_splits:
        raise ValueError(f"n_splits = {n_splits} needs at least that many shapes, got {len(keys)}")
    out = []
    for i, (train, test) in enumerate(GroupKFold(n_splits=n_splits).split(np.zeros((len(labels), 1)), groups=labels)):
        out.append(Selection(np.sort(train).astype(np.intp), np.sort(test).astype(np.intp),
                             {"kind": "group_kfold", "n_splits": n_splits, "fold": i,
                              "test_shapes": sorted(keys[j] for j in np.unique(labels[test]))}))
    return out


def _inputs(X: Any, y: Any, groups: Any) -> tuple[NDArray[np.float64], NDArray[np.float64], Any]:
    x = finite_array("X", X, ndim=2)
    q = _quality(y)
    if len(q) != len(x):
        raise ValueError(f"y must have one quality per row of X ({len(x)}), got {len(q)}")
    return x, q, x[:, :2] if groups is None else groups


def grouped_cv(model: Any, X: Any, y: Any, groups: Any = None, n_splits: int = 3) -> dict[str, Any]:
    """Shape-grouped cross-validation of a learner (unfitted; cloned per fold): the metrics of the pooled
    out-of-fold predictions (regression_metrics), each fold's, the predictions (N,) and the fit time (s).
    `groups` defaults to X's (e1, e2) columns."""
    x, q, g = _inputs(X, y, groups)
    pred = np.empty(len(q))
    folds = []
    fit_s = 0.0
    for sel in shape_folds(g, n_splits):
        est = clone(model)
        t0 = time.perf_counter()
        est.fit(x[sel.train], q[sel.train])
        fit_s += time.perf_counter() - t0
        pred[sel.test] = est.predict(x[sel.test])
        folds.append({"test_shapes": sel.description["test_shapes"],
                      **regression_metrics(q[sel.test], pred[sel.test])})
    return {"metrics": regression_metrics(q, pred), "folds": folds, "prediction": pred, "fit_s": fit_s}


@dataclass(eq=False)
class CVResult:
    """What select_hyperparameters found: the best parameters and their grouped-CV metrics, the reference
    candidate's (the paper's for the SVR, the learner's defaults otherwise), the RMSE gained
    (reference - best, >= 0), and every candidate's parameters and metrics."""

    learner: str
    best_params: dict[str, Any]
    best_metrics: dict[str, float]
    reference_params: dict[str, Any]
    reference_metrics: dict[str, float]
    rmse_gain: float
    candidates: list[dict[str, Any]] = field(default_factory=list)


def _grid(learner: str, grid: Any) -> list[dict[str, Any]]:
    g = DEFAULT_GRIDS.get(learner, {}) if grid is None else grid
    if isinstance(g, dict):
        g = [g]
    if not isinstance(g, (list, tuple)) or not all(isinstance(d, dict) for d in g):
        raise TypeError(f"grid must be a dict of parameter -> list of values, or a list of such dicts, got "
                        f"{type(grid).__name__}")
    out: list[dict[str, Any]] = []
    for d in g:
        for name, values in d.items():
            if not isinstance(values, (list, tuple)) or len(values) == 0:
                raise ValueError(f"grid[{name!r}] = {values!r} is not allowed: a non-empty list of values")
        names = sorted(d)
        for combo in itertools.product(*(d[n] for n in names)):
            out.append(dict(zip(names, combo)))
    return out or [{}]


def select_hyperparameters(learner: str, X: Any, y: Any, groups: Any = None, grid: Any = None,
                           n_splits: int = 3) -> CVResult:
    """Score every candidate of `grid` (dict name -> values, or a list of such dicts; default
    DEFAULT_GRIDS[learner]) by shape-grouped CV (grouped_cv) and pick the lowest pooled RMSE. For "svr" the
    paper's values (PAPER_SVR) are always a candidate and the reference; otherwise the reference is the
    learner's defaults (added as a candidate too). Bad names or values raise before any fit."""
    from .learners import make_learner

    cands = _grid(learner, grid)
    ref = dict(PAPER_SVR) if learner == "svr" else {}
    models = [make_learner(learner, **p) for p in cands]  # refuses bad parameters before any work
    ref_model = make_learner(learner, **ref)
    ref_key = ref_model.get_params()
    if not any(m.get_params() == ref_key for m in models):
        cands.append(ref)
        models.append(ref_model)
    rows = []
    for p, m in zip(cands, models):
        cv = grouped_cv(m, X, y, groups, n_splits)
        rows.append({"params": p, "metrics": cv["metrics"], "fit_s": cv["fit_s"],
                     "reference": m.get_params() == ref_key})
    best = min(rows, key=lambda r: r["metrics"]["rmse"])
    refrow = next(r for r in rows if r["reference"])
    return CVResult(learner, dict(best["params"]), best["metrics"], dict(refrow["params"]), refrow["metrics"],
                    float(refrow["metrics"]["rmse"] - best["metrics"]["rmse"]), rows)
