"""A learned grasp prior for superquadrics the paper never saw (issue 18): any e1, e2 and semi-axes.

The paper's features (sqgrasp.table1.v1: e1, e2, then the grasp part) describe only its 180 mm shapes with
equal semi-axes; a superquadric fitted to a real object has its own axis lengths and size. This module adds
a separate, new layout and what trains a model on it; the paper's layout, SVR and reproduction are left as
they are.

Layout `sqgrasp.axes.v1` (13 columns, AXES_FEATURE_NAMES): the shape part [e1, e2, n1, n2, n3, size] --
the semi-axes normalised by the largest (n_i = a_i / max a, so one of them is 1) and the size max a / 90 mm
(1 at the paper's 180 mm extent) -- then the paper's grasp part [Ux, Uy, Uz, cos roll, sin roll, cos
spread, sin spread], U the unit direction from the centre to the contact point in the shape's own frame.
The inverse maps U back along that ray (Superquadric.ray_point), as the paper's layout does.

Sampling protocol (AxesProtocol, seeded): `n_shapes` shapes with e1, e2 uniform in [0.1, 2], the largest
semi-axis uniform in [30, 110] mm and the other two its share uniform in [0.15, 1] (in a random order of
the three axes), which covers the superquadrics fitted to the real meshes of benchmarks/bench_plan.py
(semi-axes 13-113 mm); on each `grasps_per_shape` grasps at positions uniform in the first octant
(sampling.random_positions; the planner's ascent works in that octant), roll uniform in [0, 2pi) and
spread in [0, pi/2], simulated with the Barrett hand (GraspTester.test_many).

Training (build_axes_model): the GP learner (sqgrasp.learners.GPLearner) on each shape's best `n_best`
grasps and `n_random` others (the others tell the model where grasps fail), kept as its posterior mean's
RBF expansion in an .npz like the paper-layout prior (sqgrasp.planning.load_prior reads both).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._rng import stable_rng
from ._validate import finite_array, integer

__all__ = ["AXES_FEATURE_NAMES", "AXES_LAYOUT", "AXES_SHAPE_COLUMNS", "AxesProtocol", "axes_grasp_features",
           "axes_shape_features", "grasps_from_axes_features", "train_axes_model"]

AXES_LAYOUT = "sqgrasp.axes.v1"
AXES_FEATURE_NAMES: tuple[str, ...] = ("e1", "e2", "n1", "n2", "n3", "size", "Ux", "Uy", "Uz", "cos_roll", "sin_roll",
                                       "cos_spread", "sin_spread")
AXES_SHAPE_COLUMNS = 6
"""The leading columns that describe the shape (the conditioned part of the planner's ascent)."""
SIZE_UNIT_MM = 90.0
"""The size column's unit: the paper's semi-axis (180 mm extent)."""
HALF_PI = 0.5 * math.pi


def _undeformed(shape: Any, name: str = "shape") -> Any:
    from .shapes import Superquadric

    if not isinstance(shape, Superquadric):
        raise TypeError(f"{name} must be a sqgrasp.Superquadric, got {type(shape).__name__}")
    if shape.deformed:
        raise ValueError(f"{name} = {shape!r} is deformed: the {AXES_LAYOUT} layout describes undeformed superquadrics")
    return shape


def axes_shape_features(shape: Any) -> NDArray[np.float64]:
    """The shape part (6,) of the sqgrasp.axes.v1 layout of an undeformed Superquadric: [e1, e2, a / max a,
    max a / 90 mm]."""
    sq = _undeformed(shape)
    a = np.asarray(sq.semi_axes, dtype=np.float64)
    top = float(a.max())
    return np.concatenate([[float(sq.e1), float(sq.e2)], a / top, [top / SIZE_UNIT_MM]])


def axes_grasp_features(shape: Any, points: Any, rolls: Any, spreads: Any) -> NDArray[np.float64]:
    """(N, 13) sqgrasp.axes.v1 features of N grasps on an undeformed, unposed Superquadric: surface points
    (N, 3) mm, rolls and spreads (N,) rad."""
    sq = _undeformed(shape)
    if sq.posed:
        raise ValueError(f"shape = {sq!r} is posed: features are taken in the shape's own frame (pass it unposed)")
    p = finite_array("points", points, shape=(None, 3))
    r = finite_array("rolls", rolls, shape=(len(p),))
    s = finite_array("spreads", spreads, shape=(len(p),))
    norm = np.linalg.norm(p, axis=1)
    if np.any(norm == 0.0):
        raise ValueError(f"points must be away from the centre, got a zero point at index {int(np.argmax(norm == 0))}")
    u = p / norm[:, None]
    head = np.tile(axes_shape_features(sq), (len(p), 1))
    return np.column_stack([head, u, np.cos(r), np.sin(r), np.cos(s), np.sin(s)])


def grasps_from_axes_features(shape: Any, features: Any) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                                   NDArray[np.float64], NDArray[np.float64]]:
    """The grasps (points (N, 3), outward normals (N, 3), rolls (N,), spreads (N,)) of feature rows (N, 13)
    on the unposed copy of the undeformed Superquadric `shape` (its own frame): U along its ray, the angles
    by atan2 (spread clipped to [0, pi/2])."""
    from .shapes import Superquadric

    sq = _undeformed(shape)
    x = finite_array("features", features, shape=(None, len(AXES_FEATURE_NAMES)))
    own = Superquadric(sq.e1, sq.e2, axes=sq.semi_axes)
    points = own.ray_point(x[:, 6:9])
    eta, omega = own.angles(points)
    normals = own.normal(eta, omega)
    rolls = np.remainder(np.arctan2(x[:, 10], x[:, 9]), 2.0 * math.pi)
    spreads = np.clip(np.arctan2(x[:, 12], x[:, 11]), 0.0, HALF_PI)
    return points, normals, rolls, spreads


@dataclass(frozen=True)
class AxesProtocol:
    """The sampling protocol over e1, e2 and semi-axes (see the module docstring); `shapes()` and
    `grasps(i)` are functions of `seed` alone."""

    n_shapes: int = 120
    grasps_per_shape: int = 150
    seed: int = 0
    e_range: tuple[float, float] = (0.1, 2.0)
    max_axis_mm: tuple[float, float] = (30.0, 110.0)
    axis_share: tuple[float, float] = (0.15, 1.0)

    def __post_init__(self) -> None:
        integer("n_shapes", self.n_shapes, low=1, high=100_000)
        integer("grasps_per_shape", self.grasps_per_shape, low=1, high=10_000_000)
        integer("seed", self.seed, low=0)
        for name, (lo, hi), low, high in (("e_range", self.e_range, 0.0, 2.0), ("max_axis_mm", self.max_axis_mm, 0.0, 1e6),
                                          ("axis_share", self.axis_share, 0.0, 1.0)):
            if not (low < lo <= hi <= high):
                raise ValueError(f"{name} = {(lo, hi)!r} is not allowed: {low} < low <= high <= {high}")

    def shapes(self) -> list[Any]:
        """The protocol's unposed superquadrics, in order."""
        from .shapes import Superquadric

        rng = stable_rng(self.seed, f"sqgrasp.shape_prior.shapes|n={self.n_shapes}")
        out = []
        for _ in range(self.n_shapes):
            e1, e2 = rng.uniform(*self.e_range, 2)
            top = rng.uniform(*self.max_axis_mm)
            axes = top * np.concatenate([[1.0], rng.uniform(*self.axis_share, 2)])
            out.append(Superquadric(float(e1), float(e2), axes=axes[rng.permutation(3)]))
        return out

    def grasps(self, i: int, shape: Any) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                                                  NDArray[np.float64]]:
        """Shape i's grasps: (points, normals, rolls, spreads) on `shape` (the protocol's shapes()[i])."""
        from .sampling import random_positions

        i = integer("i", i, low=0, high=self.n_shapes - 1)
        pos = random_positions(self.grasps_per_shape, seed=self.seed * 100_003 + i, octant=True)
        rng = stable_rng(self.seed, f"sqgrasp.shape_prior.grasps|i={i}|n={self.grasps_per_shape}")
        rolls = rng.uniform(0.0, 2.0 * math.pi, self.grasps_per_shape)
        spreads = rng.uniform(0.0, HALF_PI, self.grasps_per_shape)
        return shape.surface_point(pos[:, 0], pos[:, 1]), shape.normal(pos[:, 0], pos[:, 1]), rolls, spreads

    def generate(self, hand: Any = None, threads: int | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                                              NDArray[np.intp]]:
        """The dataset: features X (N, 13), simulated qualities y (N,), and each row's shape index (N,);
        `hand` defaults to the Barrett hand. The same for any thread count."""
        from . import barrett_hand
        from .tester import GraspTester

        hand = barrett_hand() if hand is None else hand
        xs, ys, idx = [], [], []
        for i, sq in enumerate(self.shapes()):
            p, n, r, s = self.grasps(i, sq)
            q = GraspTester(hand, sq).test_many(p, n, r, s, threads=threads).quality
            xs.append(axes_grasp_features(sq, p, r, s))
            ys.append(np.asarray(q, dtype=np.float64))
            idx.append(np.full(len(q), i, dtype=np.intp))
        return np.concatenate(xs), np.concatenate(ys), np.concatenate(idx)


def select_rows(y: Any, groups: Any, n_best: int = 12, n_random: int = 3, seed: int = 0) -> NDArray[np.intp]:
    """Training rows: each group's best `n_best` grasps with quality > 0 (ties to the earlier row) and
    `n_random` of its other grasps drawn from the stream `seed`, sorted."""
    q = finite_array("y", y, ndim=1)
    g = np.asarray(groups)
    if g.shape != q.shape:
        raise ValueError(f"groups must have one entry per quality ({len(q)}), got shape {g.shape}")
    n_best = integer("n_best", n_best, low=0)
    n_random = integer("n_random", n_random, low=0)
    rng = stable_rng(integer("seed", seed, low=0), "sqgrasp.shape_prior.select")
    rows = []
    for k in np.unique(g):
        idx = np.flatnonzero(g == k)
        good = idx[q[idx] > 0.0]
        best = good[np.lexsort((good, -q[good]))][:n_best]
        rest = np.setdiff1d(idx, best)
        rows += [best, rng.choice(rest, size=min(n_random, len(rest)), replace=False)]
    return np.sort(np.concatenate(rows)).astype(np.intp)


def train_axes_model(X: Any, y: Any, groups: Any, n_best: int = 12, n_random: int = 3, seed: int = 0) -> tuple[Any, dict[str, Any]]:
    """Fit the GP learner on select_rows(y, groups, n_best, n_random, seed) of X (N, 13): (its posterior
    mean as an RBFExpansion, a description with the rows used and the held-out error on 10 % of the shapes'
    other grasps, for the file's header)."""
    from .learners import GPLearner
    from .selection import regression_metrics

    x = finite_array("X", X, shape=(None, len(AXES_FEATURE_NAMES)))
    q = finite_array("y", y, shape=(len(x),))
    rows = select_rows(q, groups, n_best, n_random, seed)
    model = GPLearner(random_state=seed).fit(x[rows], q[rows])
    others = np.setdiff1d(np.arange(len(x)), rows)
    held = stable_rng(seed, "sqgrasp.shape_prior.held").choice(others, size=min(len(others), max(1, len(x) // 10)),
                                                               replace=False)
    info = {"n_rows": int(len(x)), "n_train": int(len(rows)), "n_best": n_best, "n_random": n_random,
            "held_out_metrics": regression_metrics(q[held], model.predict(x[held])),
            "train_metrics": regression_metrics(q[rows], model.predict(x[rows]))}
    return model.expansion(), info
