"""Grasp planning with the learned quality (the paper's §IV.C, eqs. (11)-(12)), and re-simulation.

Given a shape (e1, e2) = X^a, f([X^a X^b]) is an RBF expansion in the grasp part X^b = [U, cos roll,
sin roll, cos spread, sin spread] whose weights are the dual coefficients reweighted by the shape affinity
(eq. (11)). The planner evaluates it at the grasp part of every support vector, seeds a gradient ascent
x_b <- x_b + step * df/dx_b (eq. (12), the paper's 2 gamma folded into the step) with the best, and
repeats until convergence. The ascent is a projected gradient: after every step U goes back onto the unit
sphere within the sampled octant (x, y, z >= 0, i.e. eta, omega in [0, pi/2]), (cos, sin) of roll onto
the unit circle and spread into [0, pi/2]. The step adapts (it grows after an improving step and halves
after a failed one), so f never decreases.

Any learner of `sqgrasp.learn.learners()` plans the same way: a GP through its posterior mean, an RBF
expansion over its training rows (seeded there); nearest_shape from the simulated grasps of the nearest
training shape (its maxima: its gradient is zero); a learner without an expansion (gbt, mlp, two_stage)
from random seeds of the octant with its own value_and_gradient.

`plan_grasps(model, e1, e2, candidates=k)` returns the k best distinct local maxima from different seeds;
`plan_grasp` the single ascent of the paper; `plan_and_test` re-simulates the candidates with the grasp
tester and returns the best simulated one.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ._validate import integer, real
from .features import FEATURE_NAMES, GRASP_SLICE, SHAPE_SLICE, grasp_from_features
from ._rbf import RBFExpansion

__all__ = ["CandidateResult", "PlanTestResult", "PlannedGrasp", "default_tester_factory", "octant_seeds",
           "plan_and_test", "plan_grasp", "plan_grasps", "project_grasp_part"]

HALF_PI = 0.5 * math.pi
_D = len(FEATURE_NAMES)


@dataclass(frozen=True, eq=False)
class PlannedGrasp:
    """A planned grasp on Superquadric(e1, e2): surface point (3,) mm and unit outward normal (3,)
    (approach = -normal), position (eta, omega), roll in [0, 2pi), spread in [0, pi/2], the feature vector
    (9,), the predicted quality f, the seed it started from (index into the support vectors and f there),
    ascent iterations, whether it converged within the cap, and the time (s) of the whole plan_grasps call."""

    e1: float
    e2: float
    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    eta: float
    omega: float
    roll: float
    spread: float
    features: NDArray[np.float64]
    predicted_quality: float
    seed_index: int
    seed_quality: float
    iterations: int
    converged: bool
    time_s: float


def project_grasp_part(xb: Any, octant: bool = True) -> NDArray[np.float64]:
    """Project grasp parts (N, 7) (or (7,)) onto the valid set: U unit (and with octant=True, x, y, z >= 0),
    (cos, sin) of roll unit, spread in [0, pi/2] (the nearest end of that arc when outside)."""
    x = np.array(xb, dtype=np.float64, copy=True)
    single = x.ndim == 1
    x = np.atleast_2d(x)
    if x.ndim != 2 or x.shape[1] != 7:
        raise ValueError(f"xb must have shape (N, 7) or (7,), got {np.shape(xb)}")
    if not np.all(np.isfinite(x)):
        raise ValueError("xb must be finite")
    u = x[:, 0:3]
    if octant:
        neg = np.all(u <= 0.0, axis=1)
        u = np.maximum(u, 0.0)
        if np.any(neg):  # nothing left in the octant: the nearest point is the axis of the largest component
            axis = np.argmax(x[neg, 0:3], axis=1)
            u[neg] = np.eye(3)[axis]
    nu = np.linalg.norm(u, axis=1)
    u = np.where(nu[:, None] > 0, u / np.where(nu > 0, nu, 1.0)[:, None], np.array([0.0, 0.0, 1.0]))
    x[:, 0:3] = u
    r = x[:, 3:5]
    nr = np.linalg.norm(r, axis=1)
    x[:, 3:5] = np.where(nr[:, None] > 0, r / np.where(nr > 0, nr, 1.0)[:, None], np.array([1.0, 0.0]))
    ang = np.arctan2(x[:, 6], x[:, 5])
    ang = np.where(ang > HALF_PI, np.where(ang <= HALF_PI + 0.75 * math.pi, HALF_PI, 0.0), ang)
    ang = np.where(ang < 0.0, np.where(ang >= -0.75 * math.pi, 0.0, HALF_PI), ang)
    x[:, 5] = np.cos(ang)
    x[:, 6] = np.sin(ang)
    return x[0] if single else x


class _LearnerSlice:
    """A learner without an RBF expansion restricted to the grasp part X^b of one shape: value and
    value_and_gradient in X^b (the learner's own gradient, exact or declared finite differences)."""

    def __init__(self, model: Any, e1: float, e2: float) -> None:
        self.model, self.xa = model, np.array([e1, e2])

    def _full(self, xb: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.column_stack([np.broadcast_to(self.xa, (len(xb), 2)), xb])

    def value_and_gradient(self, xb: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        v, g = self.model.value_and_gradient(self._full(np.atleast_2d(xb)))
        return np.asarray(v, dtype=np.float64), np.asarray(g, dtype=np.float64)[:, 2:]

    def value(self, xb: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray(self.model.predict(self._full(np.atleast_2d(xb))), dtype=np.float64)


def octant_seeds(n: int, seed: int = 0) -> NDArray[np.float64]:
    """n grasp parts (U, cos/sin roll, cos/sin spread), U uniform over the octant's directions, roll uniform
    in [0, 2 pi), spread in [0, pi/2], from a stream keyed by `seed`: the seeds of learners that have no
    training rows to seed from."""
    from ._rng import stable_rng

    n = integer("n_seeds", n, low=1)
    rng = stable_rng(integer("seed", seed, low=0), f"plan_grasp_any|n={n}")
    u = np.abs(rng.normal(size=(n, 3)))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    roll = rng.uniform(0.0, 2.0 * math.pi, n)
    spread = rng.uniform(0.0, HALF_PI, n)
    return np.column_stack([u, np.cos(roll), np.sin(roll), np.cos(spread), np.sin(spread)])


def _rbf_of(model: Any) -> RBFExpansion | None:
    """The model's RBF expansion (the paper's SVR, a GP's posterior mean, an expansion itself), None for a
    learner without one; TypeError for what is no learner, ValueError for an unfitted one."""
    if isinstance(model, RBFExpansion):
        return model
    from .learn import GraspQualityModel  # scikit-learn, imported only for a learner
    from .learners import GPLearner, is_learner

    if isinstance(model, GraspQualityModel):
        if not hasattr(model, "svr_"):
            raise ValueError("model is not fitted: call fit or train_model first")
        return model.expansion()
    if not is_learner(model):
        from .learners import learner_names

        raise TypeError(f"model must be a fitted sqgrasp learner (one of {list(learner_names())}, from "
                        f"sqgrasp.learn.train_model or load_model) or an RBFExpansion, got {type(model).__name__}")
    if not hasattr(model, "n_features_in_"):
        raise ValueError(f"model ({type(model).__name__}) is not fitted: call fit or train_model first")
    return model.expansion() if isinstance(model, GPLearner) else None


def _conditioned(model: Any, e1: float, e2: float, n_seeds: int = 2000, seed: int = 0) -> tuple[Any, NDArray[np.float64]]:
    """(f restricted to shape (e1, e2), as a function of X^b; the seeds' grasp parts (M, 7)). A model with an
    RBF expansion is seeded at its centres (the paper's support vectors, a GP's training rows); a learner
    with `planning_seeds` (nearest_shape) at the grasps it names; any other learner at `n_seeds` random
    grasp parts of the octant (octant_seeds)."""
    full = _rbf_of(model)
    if full is None:
        if model.n_features_in_ != _D:
            raise ValueError(f"model takes {model.n_features_in_} features: the planner needs the {_D} of {FEATURE_NAMES}")
        if callable(getattr(model, "planning_seeds", None)):  # a grasp library: its stored grasps
            return _LearnerSlice(model, e1, e2), np.asarray(model.planning_seeds([e1, e2]), dtype=np.float64)
        return _LearnerSlice(model, e1, e2), octant_seeds(n_seeds, seed)
    if full.n_features != _D:
        raise ValueError(f"model takes {full.n_features} features: the planner needs the {_D} of {FEATURE_NAMES}")
    if len(full.coef) == 0:
        raise ValueError("model has no support vectors (f is the constant intercept): nothing to seed the "
                         "ascent with; train on data whose quality varies by more than epsilon")
    cond = full.condition([e1, e2], SHAPE_SLICE)
    return cond, full.raw_centers[:, GRASP_SLICE]


def _ascend(f: Any, x0: NDArray[np.float64], step: float, tol: float, max_iter: int, octant: bool
            ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
    """Projected gradient ascent from every row of x0 at once; per-row adaptive steps."""
    x = project_grasp_part(x0, octant)
    fx, g = f.value_and_gradient(x)
    s = np.full(len(x), step)
    iters = np.zeros(len(x), dtype=np.int64)
    active = np.ones(len(x), dtype=bool)
    min_step = step * 1e-12
    for _ in range(max_iter):
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            break
        iters[idx] += 1
        cand = project_grasp_part(x[idx] + s[idx, None] * g[idx], octant)
        fc, gc = f.value_and_gradient(cand)
        moved = np.linalg.norm(cand - x[idx], axis=1)
        better = fc >= fx[idx]
        acc = idx[better]
        x[acc], g[acc] = cand[better], gc[better]
        fx[acc] = fc[better]
        s[acc] *= 1.5
        s[idx[~better]] *= 0.5
        done = (better & (moved <= tol)) | (~better & (s[idx] < min_step))
        active[idx[done]] = False
    return x, fx, iters, ~active


def _to_grasp(x: NDArray[np.float64], fx: float, e1: float, e2: float, seed_index: int, seed_quality: float,
              iterations: int, converged: bool, elapsed: float, extent: float) -> PlannedGrasp:
    feats = np.concatenate([[e1, e2], x])
    p = grasp_from_features(feats, extent=extent)
    return PlannedGrasp(e1, e2, p.points[0], p.normals[0], float(p.eta[0]), float(p.omega[0]), float(p.roll[0]),
                        float(np.clip(p.spread[0], 0.0, HALF_PI)), feats, float(fx), int(seed_index),
                        float(seed_quality), int(iterations), bool(converged), float(elapsed))


def plan_grasps(model: Any, e1: float, e2: float, candidates: int = 1, *,
                step: float = 0.01, tol: float = 1e-9, max_iter: int | None = None, dedupe_tol: float = 0.05,
                seeds_per_candidate: int = 4, octant: bool = True, extent: float = 180.0, n_seeds: int = 2000,
                seed: int = 0, max_seeds: int | None = None) -> list[PlannedGrasp]:
    """`candidates` distinct local maxima of f([e1, e2, X^b]) (best predicted first): the paper's and the
    best others. `model` is any fitted learner of sqgrasp.learn.learners() (or an RBFExpansion).

    Seeds are the grasp parts of the support vectors (projected onto the valid set), best f first; for a
    GP its training rows (its mean is an RBF expansion over them); for a learner without an expansion
    (gbt, mlp, two_stage) `n_seeds` random grasp parts of the octant from the stream `seed`, ascended with
    the learner's value_and_gradient (finite differences for gbt's trees, where an ascent rarely moves). The
    paper's plan, the single ascent from the best seed, is always one of them (exactly the candidates=1
    result). Ascents then run from the next `seeds_per_candidate * candidates` seeds at a time until
    `candidates` maxima at least `dedupe_tol` apart (Euclidean, in X^b) are found or the seeds run out
    (then fewer are returned); the best `candidates - 1` of them join the paper's. `step` is the first step
    of eq. (12); an ascent stops when a step moves X^b by <= tol, or after max_iter steps (default 2000;
    200 where the gradient is finite differences: on gbt's trees it moves among flat pieces). Ascents start
    from at most `max_seeds` seeds, best first (default: every centre of an RBF expansion, as before; the
    best 64 of a learner's random seeds, where further ones rarely give a new maximum and each costs a
    full ascent).
    """
    e1 = real("e1", e1, low=0.0, high=2.0, low_open=True)
    e2 = real("e2", e2, low=0.0, high=2.0, low_open=True)
    candidates = integer("candidates", candidates, low=1)
    step = real("step", step, low=0.0, low_open=True)
    tol = real("tol", tol, low=0.0, low_open=True)
    if max_iter is not None:
        max_iter = integer("max_iter", max_iter, low=1)
    if max_seeds is not None:
        max_seeds = integer("max_seeds", max_seeds, low=1)
    dedupe_tol = real("dedupe_tol", dedupe_tol, low=0.0)
    seeds_per_candidate = integer("seeds_per_candidate", seeds_per_candidate, low=1)
    extent = real("extent", extent, low=0.0, low_open=True)
    n_seeds = integer("n_seeds", n_seeds, low=1)
    seed = integer("seed", seed, low=0)
    t0 = time.perf_counter()
    f, centers_b = _conditioned(model, e1, e2, n_seeds, seed)
    expansion = isinstance(f, RBFExpansion)
    if max_iter is None:
        fd = not expansion and getattr(model, "gradient_kind_", type(model).gradient_kind) != "exact"
        max_iter = 200 if fd else 2000
    seeds = project_grasp_part(centers_b, octant)
    seed_f = f.value(seeds)
    order = np.argsort(-seed_f, kind="stable")
    if max_seeds is not None or not expansion:
        order = order[:max_seeds or 64]
    # The paper's ascent (from the best seed, alone) is always one of the candidates, computed exactly as
    # with candidates=1: a batched ascent ends a little elsewhere (the kernel sums round differently),
    # and the best of several simulated candidates must never be worse than the paper's plan.
    xs, fs, its, conv = _ascend(f, seeds[order[:1]], step, tol, max_iter, octant)
    paper = (xs[0], float(fs[0]), int(order[0]), int(its[0]), bool(conv[0]))
    found: list[tuple[NDArray[np.float64], float, int, int, bool]] = [paper]
    batch = seeds_per_candidate * candidates
    pos = 1
    while len(found) < candidates and pos < len(order):
        take = order[pos:pos + batch]
        pos += len(take)
        xs, fs, its, conv = _ascend(f, seeds[take], step, tol, max_iter, octant)
        for j in np.argsort(-fs, kind="stable"):
            if any(np.linalg.norm(xs[j] - other[0]) < dedupe_tol for other in found):
                continue
            found.append((xs[j], float(fs[j]), int(take[j]), int(its[j]), bool(conv[j])))
    others = sorted(found[1:], key=lambda r: -r[1])[:candidates - 1]
    found = sorted([paper, *others], key=lambda r: -r[1])
    elapsed = time.perf_counter() - t0
    return [_to_grasp(x, fx, e1, e2, si, float(seed_f[si]), it, cv, elapsed, extent) for x, fx, si, it, cv in found]


def plan_grasp(model: Any, e1: float, e2: float, **kwargs: Any) -> PlannedGrasp:
    """The paper's plan: one ascent from the best seed (plan_grasps with candidates=1; any learner)."""
    kwargs.pop("candidates", None)
    return plan_grasps(model, e1, e2, 1, **kwargs)[0]


# ----------------------------------------------------------------------------------------------------
# Re-simulation


@dataclass(frozen=True, eq=False)
class CandidateResult:
    """One planned grasp with its simulated quality and the tester's status for it (a name such as 'ok'
    with sqgrasp's GraspTester; whatever a custom tester's `status` holds otherwise)."""

    grasp: PlannedGrasp
    simulated_quality: float
    status: Any


@dataclass(frozen=True, eq=False)
class PlanTestResult:
    """plan_and_test's answer: the best simulated candidate (`grasp`), its predicted and simulated quality
    and status, every candidate (best predicted first), and timings in s (plan, tester set-up, simulate,
    total)."""

    grasp: PlannedGrasp
    predicted_quality: float
    simulated_quality: float
    status: Any
    candidates: list[CandidateResult]
    timings: dict[str, float] = field(default_factory=dict)


def default_tester_factory(e1: float, e2: float, extent: float = 180.0) -> Any:
    """sqgrasp.GraspTester(barrett_hand(), Superquadric(e1, e2, extent=extent).mesh(), object_material="metal")."""
    import sqgrasp
    from .shapes import Superquadric

    tester_cls = getattr(sqgrasp, "GraspTester", None)
    hand = getattr(sqgrasp, "barrett_hand", None)
    if tester_cls is None or hand is None:
        raise ImportError("sqgrasp.GraspTester / sqgrasp.barrett_hand are not available in this build: "
                          "pass tester_factory to plan_and_test")
    return tester_cls(hand(), Superquadric(e1, e2, extent=extent).mesh(), object_material="metal")


def _field(result: Any, name: str) -> Any:
    if isinstance(result, dict):
        if name not in result:
            raise ValueError(f"tester result lacks {name!r}: got keys {sorted(result)}")
        return result[name]
    if not hasattr(result, name):
        raise ValueError(f"tester result lacks {name!r}: got a {type(result).__name__}")
    return getattr(result, name)


def plan_and_test(model: Any, e1: float, e2: float, candidates: int = 5,
                  tester_factory: Callable[[float, float], Any] | None = None, **plan_kwargs: Any) -> PlanTestResult:
    """Plan `candidates` distinct grasps (plan_grasps, any fitted learner), simulate each with the grasp tester on the shape's
    mesh and return the best simulated one (ties: the better predicted) with all candidates reported.

    `tester_factory(e1, e2)` builds the tester (default: default_tester_factory); the tester's
    `test_many(points (N, 3), normals (N, 3), rolls (N,), spreads (N,))` (outward normals) must return an
    object or dict with `quality` (N,) and, optionally, `status` (N,). candidates=1 is the paper's plan.
    """
    t0 = time.perf_counter()
    grasps = plan_grasps(model, e1, e2, candidates, **plan_kwargs)
    t1 = time.perf_counter()
    extent = float(plan_kwargs.get("extent", 180.0))
    if tester_factory is None:
        tester = default_tester_factory(grasps[0].e1, grasps[0].e2, extent)
    else:
        if not callable(tester_factory):
            raise TypeError(f"tester_factory must be callable, got {type(tester_factory).__name__}")
        tester = tester_factory(grasps[0].e1, grasps[0].e2)
    t2 = time.perf_counter()
    result = tester.test_many(np.array([g.point for g in grasps]), np.array([g.normal for g in grasps]),
                              np.array([g.roll for g in grasps]), np.array([g.spread for g in grasps]))
    t3 = time.perf_counter()
    quality = np.asarray(_field(result, "quality"), dtype=np.float64).ravel()
    if quality.shape != (len(grasps),):
        raise ValueError(f"tester returned {quality.shape} qualities for {len(grasps)} grasps")
    try:  # names where the tester gives them (a BatchResult), else its codes
        names = getattr(result, "status_names", None)
        status = list(names) if names is not None else list(np.asarray(_field(result, "status")).ravel())
    except ValueError:
        status = [None] * len(grasps)
    if len(status) != len(grasps):
        status = [None] * len(grasps)
    cands = [CandidateResult(g, float(q), s) for g, q, s in zip(grasps, quality, status)]
    sim = np.where(np.isfinite(quality), quality, -np.inf)
    best = int(np.argmax(sim))  # grasps are in predicted order, so ties go to the better predicted
    return PlanTestResult(cands[best].grasp, cands[best].grasp.predicted_quality, cands[best].simulated_quality,
                          cands[best].status, cands,
                          {"plan_s": t1 - t0, "tester_s": t2 - t1, "simulate_s": t3 - t2, "total_s": t3 - t0})
