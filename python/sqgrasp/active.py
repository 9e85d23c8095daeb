"""Active learning of grasp quality (issue 21): spend simulations where the model learns most.

Pool-based: a pool of candidate grasps (feature rows) whose qualities are unknown until `simulate(indices)`
returns them. `active_learning` starts from `initial` grasps drawn at random, then repeatedly fits the
learner on everything simulated so far and simulates the `batch` unsimulated grasps with the highest
acquisition, until `budget` grasps are simulated:

- "ucb": GP-UCB, mean + beta * std (the learner needs `predict_std`: "gp");
- "ei": expected improvement over the best quality simulated so far (needs predict_std);
- "std": the most uncertain (needs predict_std);
- "random": the same initial grasps, then the rest in a random order (the baseline at equal simulations).

Everything is deterministic for a seed: the random draws come from streams keyed by (seed, pool size), ties
in the acquisition go to the lower pool index, and the learners' own seeds are fixed. For the GP the kernel's
hyper-parameters are re-learned (marginal likelihood) while at most `kernel_refit_max` grasps are labelled
and kept fixed afterwards (a refit is then one Cholesky factorisation), which keeps a round affordable.

Pools: `dataset_pool(y)` (a simulated dataset: `simulate` reveals its stored qualities, each counted as one
simulation) and `SimulatorPool` (random grasps on given superquadrics, simulated on demand by the tester).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ._rng import stable_rng
from ._validate import finite_array, integer, real

__all__ = ["ActiveResult", "STRATEGIES", "TRAIN_ON", "SimulatorPool", "active_learning", "dataset_pool"]

STRATEGIES = ("ucb", "ei", "std", "random")
"""Acquisition strategies active_learning knows."""

TRAIN_ON = ("all", "positive", "best")
"""Which simulated grasps active_learning fits its learner on."""


@dataclass(eq=False)
class ActiveResult:
    """The grasps simulated, in order (`order`: pool indices; `labels`: their qualities), the curve (one
    dict per round: `n_simulated`, the fit and selection times in s, and whatever `evaluate` returned), the
    model fitted on everything simulated, and the settings."""

    order: NDArray[np.intp]
    labels: NDArray[np.float64]
    curve: list[dict[str, Any]]
    model: Any
    settings: dict[str, Any] = field(default_factory=dict)


def dataset_pool(y: Any) -> Callable[[NDArray[np.intp]], NDArray[np.float64]]:
    """`simulate` for a pool that was simulated already (a dataset): returns the stored qualities y[indices]."""
    q = finite_array("y", y, ndim=1)

    def simulate(idx: NDArray[np.intp]) -> NDArray[np.float64]:
        return q[np.asarray(idx, dtype=np.intp)]

    return simulate


class SimulatorPool:
    """`n_per_shape` random grasps on each superquadric of `shapes` ((e1, e2) pairs), positions uniform over
    the sampled octant (eta, omega in [0, pi/2], as the paper's), roll in [0, 2 pi), spread in [0, pi/2],
    from streams keyed by `seed`. `X` holds their features (N, 9); calling the pool with indices simulates
    those grasps (GraspTester.test_many, `threads`) and returns their epsilon qualities. `n_simulated`
    counts the grasps simulated so far."""

    def __init__(self, shapes: Any, n_per_shape: int = 1600, seed: int = 0, threads: int | None = None,
                 extent: float = 180.0) -> None:
        from .features import features_from_angles
        from .sampling import random_positions

        pairs = [(real("e1", a, low=0.0, high=2.0, low_open=True), real("e2", b, low=0.0, high=2.0, low_open=True))
                 for a, b in shapes]
        if not pairs:
            raise ValueError("shapes is empty: allowed one or more (e1, e2) pairs")
        self.n_per_shape = integer("n_per_shape", n_per_shape, low=1)
        self.seed = integer("seed", seed, low=0)
        self.extent = real("extent", extent, low=0.0, low_open=True)
        self.threads = threads
        self.shapes = pairs
        cols = []
        for k, (a, b) in enumerate(pairs):
            pos = random_positions(self.n_per_shape, seed=self.seed + k, octant=True)
            rng = stable_rng(self.seed, f"SimulatorPool|{a!r},{b!r}|n={self.n_per_shape}")
            roll = rng.uniform(0.0, 2.0 * math.pi, self.n_per_shape)
            spread = rng.uniform(0.0, 0.5 * math.pi, self.n_per_shape)
            cols.append(np.column_stack([np.full(self.n_per_shape, a), np.full(self.n_per_shape, b), pos, roll,
                                         spread]))
        self.params = np.concatenate(cols)  # (N, 6): e1, e2, eta, omega, roll, spread
        self.X = features_from_angles(*self.params.T, extent=self.extent)
        self._testers: dict[tuple[float, float], Any] = {}
        self.n_simulated = 0

    def __len__(self) -> int:
        return len(self.X)

    def _tester(self, shape: tuple[float, float]) -> Any:
        if shape not in self._testers:
            from .hand import barrett_hand
            from .shapes import Superquadric
            from .tester import GraspTester

            self._testers[shape] = GraspTester(barrett_hand(), Superquadric(*shape, extent=self.extent).mesh(),
                                               object_material="metal")
        return self._testers[shape]

    def __call__(self, idx: Any) -> NDArray[np.float64]:
        from .shapes import Superquadric

        idx = np.asarray(idx, dtype=np.intp)
        out = np.empty(len(idx))
        p = self.params[idx]
        for shape in sorted({(float(a), float(b)) for a, b in p[:, :2]}):
            rows = np.flatnonzero((p[:, 0] == shape[0]) & (p[:, 1] == shape[1]))
            sq = Superquadric(*shape, extent=self.extent)
            pts = np.ascontiguousarray(sq.surface_point(p[rows, 2], p[rows, 3]))
            nrm = np.ascontiguousarray(sq.normal(p[rows, 2], p[rows, 3]))
            kw = {} if self.threads is None else {"threads": self.threads}
            r = self._tester(shape).test_many(pts, nrm, np.ascontiguousarray(p[rows, 4]),
                                              np.ascontiguousarray(p[rows, 5]), **kw)
            out[rows] = np.asarray(r.quality, dtype=np.float64)
        self.n_simulated += len(idx)
        return out


def _acquisition(model: Any, X: NDArray[np.float64], strategy: str, beta: float,
                 best: NDArray[np.float64]) -> NDArray[np.float64]:
    """The acquisition of pool rows X; `best` (len(X),) is the best quality simulated on each row's shape."""
    mu = np.asarray(model.predict(X), dtype=np.float64)
    sd = np.maximum(np.asarray(model.predict_std(X), dtype=np.float64), 1e-12)
    if strategy == "ucb":
        return mu + beta * sd
    if strategy == "std":
        return sd
    z = (mu - best) / sd  # expected improvement over the best grasp of the same shape: what a planner gains
    from scipy.stats import norm

    return (mu - best) * norm.cdf(z) + sd * norm.pdf(z)


def _shape_ids(x: NDArray[np.float64]) -> NDArray[np.intp]:
    """A shape label per row, from the (e1, e2) columns."""
    return np.unique(x[:, :2], axis=0, return_inverse=True)[1].ravel().astype(np.intp)


def _training_rows(q: NDArray[np.float64], shape: NDArray[np.intp], train_on: str, n_best: int) -> NDArray[np.intp]:
    """Which of the simulated grasps (qualities q, shape labels) the learner is fitted on."""
    if train_on == "positive" and np.count_nonzero(q > 0.0) >= 2:
        return np.flatnonzero(q > 0.0)
    if train_on == "best":  # the paper's rule on what is simulated: the best n_best of each shape
        keep = [rows[np.lexsort((rows, -q[rows]))[:n_best]] for s in np.unique(shape)
                for rows in [np.flatnonzero(shape == s)]]
        return np.sort(np.concatenate(keep))
    return np.arange(len(q))


def _pick(rest: NDArray[np.intp], a: NDArray[np.float64], x: NDArray[np.float64], k: int, balance: bool,
          diversity: float) -> NDArray[np.intp]:
    """k pool rows of `rest` by acquisition `a` (highest first, ties to the lower index); round-robin over
    the shapes with `balance`; with `diversity` > 0 a row closer than that (Euclidean, in features) to one
    already picked in this batch waits until the others are taken."""
    if balance:  # rank within each shape first, then acquisition
        shape = _shape_ids(x[rest])
        by = np.lexsort((rest, -a, shape))
        rank = np.empty(len(rest), dtype=np.intp)
        starts = np.r_[0, np.flatnonzero(np.diff(shape[by])) + 1]
        for lo, hi in zip(starts, np.r_[starts[1:], len(by)]):
            rank[by[lo:hi]] = np.arange(hi - lo)
        ranked = np.lexsort((rest, -a, rank))
    else:
        ranked = np.lexsort((rest, -a))
    if diversity <= 0.0:
        return rest[ranked[:k]]
    picked: list[int] = []
    waiting: list[int] = []
    d2 = diversity * diversity
    for j in ranked:
        if len(picked) == k:
            break
        if picked and np.min(np.sum((x[rest[picked]] - x[rest[j]]) ** 2, axis=1)) < d2:
            waiting.append(int(j))
        else:
            picked.append(int(j))
    picked += waiting[:k - len(picked)]
    return rest[np.asarray(picked, dtype=np.intp)]


def active_learning(X_pool: Any, simulate: Callable[[NDArray[np.intp]], Any], *, strategy: str = "ucb",
                    learner: str = "gp", learner_params: dict[str, Any] | None = None, initial: int = 300,
                    batch: int = 100, budget: int = 1500, beta: float = 2.0, seed: int = 0,
                    kernel_refit_max: int = 1500, train_on: str = "all", n_best: int = 150,
                    balance_shapes: bool = False, diversity: float = 0.0,
                    evaluate: Callable[[Any, int], dict[str, Any]] | None = None,
                    log: Callable[[str], None] | None = None) -> ActiveResult:
    """Simulate `budget` grasps of the pool X_pool (N, d): `initial` at random, then rounds of `batch` chosen
    by `strategy` (see STRATEGIES; "random" is the baseline), refitting `learner` (a name of
    sqgrasp.learn.learners(), with `learner_params`) after each round. `simulate(indices)` returns the
    qualities of those pool rows. `train_on` "all" fits on every simulated grasp, "positive" on those with
    quality > 0 only (force-closure grasps: a zero says nothing about how good the good grasps are; the
    acquisition then ranks grasps by the quality they would have if they held), "best" on the best `n_best`
    of each shape (X_pool's (e1, e2) columns) simulated so far: the paper's selection rule on what has been
    simulated. `balance_shapes` splits each batch evenly over the shapes: round-robin over the shapes, each
    shape's grasps by acquisition. `diversity` > 0 spreads a batch: a grasp within that distance (Euclidean,
    in the features) of one already picked in the batch is passed over while others remain. "ei" is the
    expected improvement over the best quality simulated on the grasp's own shape. `evaluate(model,
    n_simulated)` (optional) is called after each fit, its dict stored in the curve. Deterministic for a
    seed. See the module docstring."""
    from .learners import make_learner

    x = finite_array("X_pool", X_pool, ndim=2)
    n = len(x)
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy = {strategy!r} is not known: allowed {list(STRATEGIES)}")
    initial = integer("initial", initial, low=2, high=n)
    batch = integer("batch", batch, low=1)
    budget = integer("budget", budget, low=initial, high=n)
    beta = real("beta", beta, low=0.0)
    seed = integer("seed", seed, low=0)
    kernel_refit_max = integer("kernel_refit_max", kernel_refit_max, low=0)
    if train_on not in TRAIN_ON:
        raise ValueError(f"train_on = {train_on!r} is not known: allowed {list(TRAIN_ON)}")
    n_best = integer("n_best", n_best, low=1)
    diversity = real("diversity", diversity, low=0.0)
    if not callable(simulate):
        raise TypeError(f"simulate must be callable (indices -> qualities), got {type(simulate).__name__}")
    params = dict(learner_params or {})
    probe = make_learner(learner, **params)  # refuses a bad learner before any simulation
    if strategy != "random" and not hasattr(probe, "predict_std"):
        raise ValueError(f"strategy = {strategy!r} needs a learner with predict_std (e.g. 'gp'), got learner = "
                         f"{learner!r}; use strategy = 'random' for it")
    perm = stable_rng(seed, f"active_learning|n={n}").permutation(n)
    order = list(perm[:initial])
    labels = list(np.asarray(simulate(np.array(order, dtype=np.intp)), dtype=np.float64))
    if len(labels) != len(order):
        raise ValueError(f"simulate returned {len(labels)} qualities for {len(order)} grasps")
    taken = np.zeros(n, dtype=bool)
    taken[order] = True
    curve: list[dict[str, Any]] = []
    kernel = None
    pool_shape = _shape_ids(x)
    while True:
        idx_all = np.array(order, dtype=np.intp)
        q_all = np.array(labels)
        keep = _training_rows(q_all, pool_shape[idx_all], train_on, n_best)
        idx, q = idx_all[keep], q_all[keep]
        p = dict(params)
        if learner == "gp":
            p.setdefault("max_train", max(len(idx), int(probe.max_train)))
            if kernel is not None and len(idx) > kernel_refit_max:
                p.update(kernel=kernel, optimize=False)
        t0 = time.perf_counter()
        model = make_learner(learner, **p).fit(x[idx], q)
        fit_s = time.perf_counter() - t0
        if learner == "gp" and (kernel is None or len(idx) <= kernel_refit_max):
            kernel = model.kernel_
        n_sim = int(len(idx_all))
        row: dict[str, Any] = {"n_simulated": n_sim, "n_fitted": int(len(idx)), "fit_s": fit_s}
        if evaluate is not None:
            row.update(evaluate(model, n_sim))
        if n_sim >= budget:
            curve.append(row)
            break
        k = min(batch, budget - n_sim)
        rest = np.flatnonzero(~taken)
        t1 = time.perf_counter()
        if strategy == "random":
            pick = perm[n_sim:n_sim + k]  # the pool's fixed random order after the initial draw
        else:
            best = np.zeros(pool_shape.max() + 1)
            np.maximum.at(best, pool_shape[idx_all], q_all)
            a = _acquisition(model, x[rest], strategy, beta, best[pool_shape[rest]])
            pick = _pick(rest, a, x, k, balance_shapes, diversity)
        row["select_s"] = time.perf_counter() - t1
        curve.append(row)
        if log is not None:
            log(f"active {strategy}: {n_sim} simulated, fit {fit_s:.1f} s" +
                "".join(f", {key} {v:.4g}" for key, v in row.items() if key not in ("n_simulated", "n_fitted", "fit_s")
                        and isinstance(v, float)))
        new = np.asarray(simulate(np.asarray(pick, dtype=np.intp)), dtype=np.float64)
        if len(new) != len(pick):
            raise ValueError(f"simulate returned {len(new)} qualities for {len(pick)} grasps")
        order.extend(int(i) for i in pick)
        labels.extend(float(v) for v in new)
        taken[pick] = True
    return ActiveResult(np.array(order, dtype=np.intp), np.array(labels), curve, model,
                        {"strategy": strategy, "learner": learner, "learner_params": params, "initial": initial,
                         "batch": batch, "budget": budget, "beta": beta, "seed": seed,
                         "kernel_refit_max": kernel_refit_max, "train_on": train_on, "n_best": n_best,
                         "balance_shapes": bool(balance_shapes), "diversity": diversity})
