"""Which grasps train and which test (the paper's §V) and how a prediction is scored.

- Selections: `select_paper` (per shape the best 150 grasps by quality, 135 drawn at random for training
  and 15 for testing), `select_all`, `select_threshold` and `kfold`, each a `Selection` of row indices.
- `regression_metrics`: error mean and standard deviation (the paper's measure: 0.0412 on its test set
  against the simulator's own noise of 0.0192), RMSE, MAE, Spearman rank correlation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._rng import stable_rng
from ._validate import finite_array, integer, real

__all__ = ["Selection", "kfold", "regression_metrics", "select_all", "select_paper", "select_threshold",
           "shape_groups", "spearman"]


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


