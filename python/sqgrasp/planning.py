"""Plan the best grasp of any object in one call (issue 18): `plan(object, strategy=..., budget=...)`.

Strategies, each spending at most `budget` simulations on the object:

- "random": grasps uniform on the surface, the best kept (sqgrasp.search.random_grasps).
- "search": the simulator-in-the-loop cross-entropy search (sqgrasp.search.search_grasps).
- "learned": the paper's planner (sqgrasp.planner.plan_grasp: the ascent of eqs. (11)-(12) from the best
  support vector) and the next best-predicted distinct training grasps, `candidates` in all, on the
  object's superquadric -- the object itself, or the superquadric fitted to it (sqgrasp.fit.superquadric on
  points sampled from the mesh, or on the cloud) -- transferred to the object and simulated; the best kept.
  A mesh with the shipped priors is not fitted: the geometry prior (sqgrasp.geometry_prior) ranks grasps
  on the mesh itself from its surface in the hand's frame and its best 2 x `candidates` are simulated.
- "learned+search" (default): the learned candidates seed the search.

The shipped prior (sqgrasp/data/planner_prior_gp_table1_v1.npz, 53 KB compressed, no pickle; rebuilt by
`python -m sqgrasp.planning --build-default-model`) is the GP learner (sqgrasp.learners) trained on the
paper's dataset and selection (seed 0), kept as the RBF expansion of its posterior mean, in the paper's
features (sqgrasp.table1.v1: e1, e2 at one 180 mm size). The GP rather than the paper's SVR because its
candidates simulate far better (README, "Planning any object"). plan uses it for superquadrics with equal
semi-axes (the paper's shapes, at any extent and pose). Superquadrics with unequal semi-axes -- every
fitted one -- get the second shipped prior, sqgrasp/data/planner_prior_gp_axes_v1.npz (rebuilt by
`python -m sqgrasp.planning --build-default-model --layout axes`): the GP on sqgrasp.shape_prior's
sampling protocol over e1, e2 and semi-axes, in the layout sqgrasp.axes.v1 (the shape's normalised axes
and size), planned in the shape's own frame and posed. A paper-layout model passed as `model=` plans an
unequal-axes shape as Superquadric(e1, e2) at 180 mm, each grasp carried over by its surface parameters
(eta, omega), with the palm's roll reference turned by the shape's pose (`transfer_roll`).

Transfer to a mesh, both simulated as seeds: "keep" keeps the palm pose (the superquadric's point and
normal; the tester approaches along it until the mesh is touched); "project" moves the contact point to
the mesh along the superquadric's normal (the first hit of that line from outside) and approaches along
the mesh's face normal there.
"""

from __future__ import annotations

import math
import os
import time
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import finite_array, integer
from .search import GraspCandidates, SearchResult, SurfacePool, random_grasps, search_grasps, surface_pool

__all__ = ["AXES_MODEL_PATH", "DEFAULT_MODEL_PATH", "LAYOUTS", "build_axes_model", "PlannedObjectGrasp", "STRATEGIES", "TRANSFERS", "build_default_model",
           "default_model", "learned_candidates", "learned_seeds", "load_prior", "palm_y", "plan", "prepare_object", "prior_seeds",
           "transfer_roll", "transfer_to_mesh"]

STRATEGIES: tuple[str, ...] = ("random", "search", "learned", "learned+search")
TRANSFERS: tuple[str, ...] = ("keep", "project")
DEFAULT_MODEL_PATH = Path(__file__).resolve().parent / "data" / "planner_prior_gp_table1_v1.npz"
AXES_MODEL_PATH = Path(__file__).resolve().parent / "data" / "planner_prior_gp_axes_v1.npz"
"""The prior for superquadrics of any semi-axes (sqgrasp.shape_prior's layout sqgrasp.axes.v1)."""
LAYOUTS: dict[str, int] = {"sqgrasp.table1.v1": 9, "sqgrasp.axes.v1": 13}
"""The feature layouts a prior file may hold -> their number of columns."""
_FIT_POINTS = 2000
HALF_PI = 0.5 * math.pi
_MAX_ASCENT = 40
"""Steps of the prior's ascent: measured on the paper's three shapes and nine random (e1, e2), the
predicted quality after 40 steps is within 0.001 of that after 300 and the simulated one within 0.013;
each step costs ~1.4 ms (the ascent ran its full 300 on a third of them)."""


# ----------------------------------------------------------------------------------------------------
# Roll across frames (docs/conventions.md: roll 0 puts palm +y along object +Z projected onto the plane
# normal to the approach, object +X at a pole; roll turns right-handed about the approach)


def _roll_reference(approach: NDArray[np.float64]) -> NDArray[np.float64]:
    z = approach
    y0 = np.array([0.0, 0.0, 1.0]) - z[:, 2:3] * z
    pole = np.linalg.norm(y0, axis=1) < 1e-9  # the core's test (grasp_tester.cpp)
    y0[pole] = np.array([1.0, 0.0, 0.0]) - z[pole, 0:1] * z[pole]
    return y0 / np.linalg.norm(y0, axis=1)[:, None]


def palm_y(normals: Any, rolls: Any) -> NDArray[np.float64]:
    """The palm's +y axis (N, 3) of grasps with outward `normals` (N, 3) and `rolls` (N,), in their frame."""
    z = -np.atleast_2d(np.asarray(normals, dtype=np.float64))
    r = np.atleast_1d(np.asarray(rolls, dtype=np.float64))
    y0 = _roll_reference(z)
    return np.cos(r)[:, None] * y0 + np.sin(r)[:, None] * np.cross(z, y0)


def transfer_roll(normals: Any, rolls: Any, rotation: Any, new_normals: Any) -> NDArray[np.float64]:
    """Rolls (N,) in [0, 2pi) at world-frame `new_normals` (N, 3) whose palm +y is closest to that of the
    grasps (`normals`, `rolls`) of another frame, turned into the world by `rotation` (3x3): the palm's +y
    is turned, projected onto the plane normal to the new approach, and measured there."""
    rot = finite_array("rotation", rotation, shape=(3, 3))
    y = palm_y(normals, rolls) @ rot.T
    z = -np.atleast_2d(np.asarray(new_normals, dtype=np.float64))
    y = y - np.einsum("ij,ij->i", y, z)[:, None] * z
    y0 = _roll_reference(z)
    return np.remainder(np.arctan2(np.einsum("ij,ij->i", np.cross(z, y0), y), np.einsum("ij,ij->i", y0, y)),
                        2.0 * math.pi)


# ----------------------------------------------------------------------------------------------------
# The learned prior


PRIOR_FORMAT = "sqgrasp.rbf_prior"
PRIOR_FORMAT_VERSION = 1


def build_default_model(path: str | os.PathLike[str] = DEFAULT_MODEL_PATH, workers: int | None = None,
                        data: str | os.PathLike[str] | None = None) -> Path:
    """Rebuild the shipped prior: the paper's dataset (sqgrasp.generate("paper"), seed 0, 14,400 grasps,
    into `data` or a temporary folder), the paper's selection (best 150 a shape, 135 train) and the GP
    learner (sqgrasp.learners, learn.train_model(learner="gp")), kept as its posterior mean's RBF expansion
    in an .npz (no pickle; the GP object itself is 12 MB, its expansion 100 KB) at `path`. Run as
    `python -m sqgrasp.planning --build-default-model`."""
    import tempfile

    from .generation import generate
    from .learn import read_grasp_table, train_model

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "paper" if data is None else Path(data)
        generate("paper", folder, workers=workers, progress=False)
        X, y, _ = read_grasp_table(folder)
    result = train_model(X, y, selection="paper", seed=0, learner="gp")
    rbf = result.model.expansion()
    header = {"format": PRIOR_FORMAT, "format_version": PRIOR_FORMAT_VERSION, "feature_layout": "sqgrasp.table1.v1",
              "learner": "gp", "selection": "paper (seed 0)", "source": "python -m sqgrasp.planning --build-default-model",
              "dataset": result.metadata.get("dataset"), "n_train": result.metadata.get("n_train"),
              "test_metrics": result.test_metrics}
    return _write_prior(path, header, rbf)


def build_axes_model(path: str | os.PathLike[str] = AXES_MODEL_PATH, n_shapes: int = 120, grasps_per_shape: int = 150,
                     n_best: int = 12, n_random: int = 3, seed: int = 0, threads: int | None = None) -> Path:
    """Rebuild the shipped prior for any semi-axes: the dataset of sqgrasp.shape_prior.AxesProtocol(n_shapes,
    grasps_per_shape, seed) simulated with the Barrett hand (18,000 grasps by default), the GP learner on each
    shape's best `n_best` and `n_random` other grasps (1,800 rows at most), kept as its posterior mean's RBF
    expansion in an .npz (no pickle) at `path`, layout sqgrasp.axes.v1; the same arrays for any thread
    count. 3 min on the 2-vCPU VM (the GP's fit most of it). Run as
    `python -m sqgrasp.planning --build-default-model --layout axes`. The defaults were chosen on the
    best-of-5 simulated quality of the candidates on the 30 bench_plan meshes and 16 held-out protocol
    shapes: 120 shapes x 150 grasps (12 best + 3 others a shape) gave mean 0.169 / 0.154, 60 x 300
    (25 + 5) 0.150 / 0.134, 60 x 300 with the best 30 only 0.109 / 0.120."""

    from .shape_prior import AXES_LAYOUT, AxesProtocol, train_axes_model

    protocol = AxesProtocol(n_shapes=n_shapes, grasps_per_shape=grasps_per_shape, seed=seed)
    X, y, groups = protocol.generate(threads=threads)
    rbf, info = train_axes_model(X, y, groups, n_best=n_best, n_random=n_random, seed=seed)
    header = {"format": PRIOR_FORMAT, "format_version": PRIOR_FORMAT_VERSION, "feature_layout": AXES_LAYOUT,
              "learner": "gp", "source": "python -m sqgrasp.planning --build-default-model --layout axes",
              "protocol": {"n_shapes": n_shapes, "grasps_per_shape": grasps_per_shape, "seed": seed,
                           "e_range": protocol.e_range, "max_axis_mm": protocol.max_axis_mm,
                           "axis_share": protocol.axis_share}, **info}
    return _write_prior(path, header, rbf)


def _write_prior(path: str | os.PathLike[str], header: dict[str, Any], rbf: Any) -> Path:
    import json

    path = Path(path)
    with open(path, "wb") as fh:  # a file object: numpy would add ".npz" to a path without it
        np.savez_compressed(fh, header=np.array(json.dumps(header, sort_keys=True, default=float)),
                            centers=rbf.centers, coef=rbf.coef, intercept=np.array(rbf.intercept),
                            gamma=np.array(rbf.gamma), offset=rbf.offset, scale=rbf.scale)
    return path


def load_prior(path: str | os.PathLike[str]) -> tuple[Any, dict[str, Any]]:
    """The RBF expansion (sqgrasp.learn.RBFExpansion) and header of a prior file build_default_model wrote;
    read without unpickling. A file of another format or layout raises ValueError."""
    import json

    from ._rbf import RBFExpansion

    with np.load(path, allow_pickle=False) as z:
        try:
            header = json.loads(str(z["header"]))
            arrays = {k: z[k] for k in ("centers", "coef", "intercept", "gamma", "offset", "scale")}
        except (KeyError, ValueError) as exc:
            raise ValueError(f"{path} is not a sqgrasp prior file: {exc}") from None
    if header.get("format") != PRIOR_FORMAT or header.get("format_version") != PRIOR_FORMAT_VERSION:
        raise ValueError(f"{path} is not a {PRIOR_FORMAT} v{PRIOR_FORMAT_VERSION} file: header {header!r}")
    layout = header.get("feature_layout")
    if layout not in LAYOUTS:
        raise ValueError(f"{path} has feature_layout {layout!r}: allowed {', '.join(map(repr, LAYOUTS))}")
    if arrays["centers"].ndim != 2 or arrays["centers"].shape[1] != LAYOUTS[layout]:
        raise ValueError(f"{path} holds centers of shape {arrays['centers'].shape} for layout {layout!r}: allowed "
                         f"(n, {LAYOUTS[layout]})")
    rbf = RBFExpansion(arrays["centers"], arrays["coef"], float(arrays["intercept"]), float(arrays["gamma"]),
                       arrays["offset"], arrays["scale"])
    return rbf, header


_DEFAULT: dict[str, Any] = {}


def default_model(layout: str = "sqgrasp.table1.v1") -> Any:
    """A shipped prior (an RBFExpansion, loaded once): for layout sqgrasp.table1.v1 (the default) the GP's
    posterior mean on the paper's data; for sqgrasp.axes.v1 the GP's on the AxesProtocol data (any
    semi-axes; sqgrasp.shape_prior)."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout = {layout!r} is not a prior layout: allowed {', '.join(map(repr, LAYOUTS))}")
    if layout not in _DEFAULT:
        path, flag = (DEFAULT_MODEL_PATH, "") if layout == "sqgrasp.table1.v1" else (AXES_MODEL_PATH, " --layout axes")
        if not path.exists():
            raise FileNotFoundError(f"the default planner prior {path} is missing: rebuild it with "
                                    f"`python -m sqgrasp.planning --build-default-model{flag}`, or pass model=")
        _DEFAULT[layout] = load_prior(path)[0]
    return _DEFAULT[layout]


def _expansion(model: Any) -> Any:
    """The model's quality as an RBF expansion (the SVR's and the GP's mean are one; see sqgrasp.learn)."""
    from ._rbf import RBFExpansion

    if isinstance(model, RBFExpansion):
        return model
    if not callable(getattr(model, "expansion", None)):
        raise TypeError(f"model must be an RBF-expansion model (the svr or gp learner, or an RBFExpansion), got "
                        f"{type(model).__name__}")
    return model.expansion()


_SEED_TABLES: weakref.WeakKeyDictionary[Any, tuple[NDArray[np.float64], NDArray[np.float64] | None]] = \
    weakref.WeakKeyDictionary()
_SEED_TABLE_MAX = 2048
"""Expansions with at most this many centres keep their seeds' grasp-part kernel (n x n doubles, 32 MB at
most) between calls; larger ones compute it each call."""


def _seed_table(rbf: Any, n_shape: int) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """The seeds of an expansion whose first n_shape columns are the shape part: its centres' grasp parts,
    projected onto the valid set (M, 7), and exp(-gamma |z^b_j - c^b_t|^2) between them and the centres
    (M, n), which no shape changes. Kept per expansion (weakly): computing it was most of a plan's prior time."""
    from .planner import project_grasp_part

    cached = _SEED_TABLES.get(rbf)
    if cached is not None:
        return cached
    xb = project_grasp_part(rbf.raw_centers[:, n_shape:])
    table = (xb, _grasp_kernel(rbf, xb, n_shape))
    if len(xb) <= _SEED_TABLE_MAX:
        _SEED_TABLES[rbf] = table
    return table


def _grasp_kernel(rbf: Any, xb: NDArray[np.float64], n_shape: int) -> NDArray[np.float64]:
    zb = (xb - rbf.offset[n_shape:]) / rbf.scale[n_shape:]
    cb = rbf.centers[:, n_shape:]
    d2 = np.maximum((zb * zb).sum(1)[:, None] + (cb * cb).sum(1)[None, :] - 2.0 * zb @ cb.T, 0.0)
    return np.exp(-rbf.gamma * d2)


def _seed_values(rbf: Any, shape_features: NDArray[np.float64], n_shape: int
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(the seeds' grasp parts (M, 7), f at [shape_features, each seed's grasp part] (M,)): the kernel is a
    product of a shape factor and a grasp factor, so f at every seed is one matrix-vector product."""
    xb, kb = _seed_table(rbf, n_shape)
    za = (shape_features - rbf.offset[:n_shape]) / rbf.scale[:n_shape]
    diff = rbf.centers[:, :n_shape] - za
    w = rbf.coef * np.exp(-rbf.gamma * np.einsum("sd,sd->s", diff, diff))
    return xb, (kb if kb is not None else _grasp_kernel(rbf, xb, n_shape)) @ w + rbf.intercept


def _candidate_features(rbf: Any, shape_features: NDArray[np.float64], k: int
                        ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The prior's k grasps for one shape as feature rows (k, n_shape + 7) and their predicted qualities:
    the paper's plan (the projected ascent of eqs. (11)-(12) from the best seed, as sqgrasp.planner.plan_grasp,
    at most _MAX_ASCENT steps), then the best-predicted distinct seeds (grasp parts >= 0.05 apart)."""
    from .planner import _ascend

    n_shape = len(shape_features)
    xb, f = _seed_values(rbf, shape_features, n_shape)
    order = np.argsort(-f, kind="stable")
    cond = rbf.condition(shape_features, slice(0, n_shape))
    # the planner's adaptive step grows without bound where f is flat (small e1, e2), so the ascent's
    # norms overflow on the way to a finite, projected answer: the warning says nothing to the caller
    with np.errstate(over="ignore", invalid="ignore"):
        x, fx, _, _ = _ascend(cond, xb[order[:1]], 0.01, 1e-9, _MAX_ASCENT, True)
    parts, predicted = [x[0]], [float(fx[0])]
    for j in order:
        if len(parts) == k:
            break
        if all(np.linalg.norm(xb[j] - other) >= 0.05 for other in parts):
            parts.append(xb[j])
            predicted.append(float(f[j]))
    feats = np.column_stack([np.tile(shape_features, (len(parts), 1)), np.array(parts)])
    return feats, np.array(predicted, dtype=np.float64)


def learned_candidates(model: Any, shape: Any, candidates: int = 5) -> tuple[GraspCandidates, NDArray[np.float64]]:
    """The learned prior's `candidates` grasps on the Superquadric `shape` (world frame) and their predicted
    qualities: the paper's plan (the ascent of sqgrasp.planner.plan_grasp from the best support vector, at
    most _MAX_ASCENT steps), then the best-predicted distinct support-vector grasps for this shape (grasp
    parts at least 0.05 apart, as plan_grasps dedupes), without their own ascents: plan_grasps's further
    ascents took 0.5 to 60 s a shape (measured), a budget the search spends better. Equal semi-axes:
    planned at the shape's extent, then posed; otherwise planned on Superquadric(e1, e2) at 180 mm and
    carried over by (eta, omega). A grasp library (learner nearest_shape) gives its own plans instead
    (sqgrasp.plan_grasps: the best grasps simulated on the nearest training shapes)."""
    from .shapes import Superquadric

    if not isinstance(shape, Superquadric):
        raise TypeError(f"shape must be a sqgrasp.Superquadric, got {type(shape).__name__}")
    k = integer("candidates", candidates, low=1, high=1000)
    if _plans_itself(model):
        return _learner_candidates(model, shape, k)
    rbf = _expansion(model)
    if rbf.n_features == LAYOUTS["sqgrasp.axes.v1"]:
        return _axes_candidates(rbf, shape, k)
    if rbf.n_features != LAYOUTS["sqgrasp.table1.v1"]:
        raise ValueError(f"model takes {rbf.n_features} features: allowed 9 (sqgrasp.table1.v1) or 13 "
                         "(sqgrasp.axes.v1)")
    feats, predicted = _candidate_features(rbf, np.array([float(shape.e1), float(shape.e2)]), k)
    return _posed_candidates(shape, feats, predicted)


def _plans_itself(model: Any) -> bool:
    """A learner without an RBF expansion whose own planner names its grasps (the grasp library,
    nearest_shape): its plan_grasps gives the candidates."""
    return callable(getattr(model, "planning_seeds", None)) and not callable(getattr(model, "expansion", None))


def _learner_candidates(model: Any, shape: Any, k: int) -> tuple[GraspCandidates, NDArray[np.float64]]:
    """learned_candidates for such a learner (in the paper's features): sqgrasp.plan_grasps's k distinct
    maxima on Superquadric(e1, e2), posed as the expansion's."""
    from .planner import plan_grasps

    n = getattr(model, "n_features_in_", None)
    if n != LAYOUTS["sqgrasp.table1.v1"]:
        raise ValueError(f"model takes {n} features: a learner planning itself must take the 9 of sqgrasp.table1.v1")
    grasps = plan_grasps(model, float(shape.e1), float(shape.e2), k)
    feats = np.array([g.features for g in grasps])
    return _posed_candidates(shape, feats, np.array([g.predicted_quality for g in grasps], dtype=np.float64))


def _posed_candidates(shape: Any, feats: NDArray[np.float64], predicted: NDArray[np.float64]
                      ) -> tuple[GraspCandidates, NDArray[np.float64]]:
    """Paper-layout feature rows on Superquadric(e1, e2) as grasps on `shape`: at the shape's extent, then
    posed (equal semi-axes), or planned at 180 mm and carried over by (eta, omega)."""
    from .features import grasp_from_features

    equal = shape.feature_layout is not None
    extent = float(shape.extent) if equal else 180.0
    g = grasp_from_features(feats, extent=extent)
    if equal:
        pose = shape.pose
        points, normals = g.points @ pose[:3, :3].T + pose[:3, 3], g.normals @ pose[:3, :3].T
    else:
        points, normals = shape.surface_point(g.eta, g.omega), shape.normal(g.eta, g.omega)
    # an unposed paper shape keeps the planner's rolls bit for bit (its grasps are the paper's)
    rolls = transfer_roll(g.normals, g.roll, shape.pose[:3, :3], normals) if shape.posed or not equal else g.roll
    spreads = np.clip(g.spread, 0.0, HALF_PI)
    return GraspCandidates(points, normals, rolls, spreads), predicted


def _axes_candidates(rbf: Any, shape: Any, k: int) -> tuple[GraspCandidates, NDArray[np.float64]]:
    """learned_candidates for a sqgrasp.axes.v1 prior: planned in the shape's own frame at its own semi-axes,
    then posed (points, normals and the palm's roll reference turned by the pose)."""
    from .shape_prior import AXES_SHAPE_COLUMNS, axes_shape_features, grasps_from_axes_features

    sf = axes_shape_features(shape)  # its AXES_SHAPE_COLUMNS columns are the ascent's conditioned part
    feats, predicted = _candidate_features(rbf, sf[:AXES_SHAPE_COLUMNS], k)
    p, n, r, s = grasps_from_axes_features(shape, feats)
    if shape.posed:
        rot, t = shape.pose[:3, :3], shape.pose[:3, 3]
        world_n = n @ rot.T
        r, p, n = transfer_roll(n, r, rot, world_n), p @ rot.T + t, world_n
    return GraspCandidates(p, n, r, s), predicted


def _prior_for(shape: Any) -> Any:
    """The shipped prior for the superquadric the learned prior plans on: the paper-layout GP for equal
    semi-axes (the paper's shapes, at any extent and pose; as before), the any-axes GP otherwise."""
    return default_model("sqgrasp.table1.v1" if shape.feature_layout is not None else "sqgrasp.axes.v1")


def _first_hits(vertices: NDArray[np.float64], faces: NDArray[np.int64], origins: NDArray[np.float64],
                directions: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Each ray's first hit on the triangles (Moller-Trumbore, one ray at a time over all faces): the point
    (M, 3) and the face (M,), -1 where the ray misses."""
    tri = vertices[faces]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    points = np.zeros_like(origins)
    hit_face = np.full(len(origins), -1, dtype=np.intp)
    for i, (o, d) in enumerate(zip(origins, directions)):
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        ok = np.abs(det) > 1e-12 * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = o - tri[:, 0]
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        w = (q @ d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        hit = ok & (u >= 0.0) & (w >= 0.0) & (u + w <= 1.0) & (t > 0.0)
        if np.any(hit):
            j = int(np.flatnonzero(hit)[np.argmin(t[hit])])
            hit_face[i], points[i] = j, o + t[j] * d
    return points, hit_face


def transfer_to_mesh(cands: GraspCandidates, mesh: Any, mode: str = "keep") -> GraspCandidates:
    """Grasps planned on a superquadric as grasps on the mesh (a sqgrasp Mesh or any GraspObject): "keep" the
    palm pose (the grasps as they are), or "project" each contact point along its normal onto the mesh
    (the first hit from outside) with the mesh's face normal there, turned to face the side the line comes
    from, and the roll carried over (a line that misses keeps its grasp)."""
    if mode not in TRANSFERS:
        raise ValueError(f"mode = {mode!r} is not a transfer: allowed {', '.join(TRANSFERS)}")
    if mode == "keep" or len(cands) == 0:
        return cands
    from .objects import GraspObject

    m = mesh.mesh() if isinstance(mesh, GraspObject) else mesh
    v, f = np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)
    size = float(np.linalg.norm(np.ptp(v, axis=0)))
    origins = cands.points + 2.0 * size * cands.normals  # outside the mesh's bounding box
    hits, face = _first_hits(v, f, origins, -cands.normals)
    points, normals = cands.points.copy(), cands.normals.copy()
    for i in np.flatnonzero(face >= 0):
        tri = v[f[face[i]]]
        n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        n /= np.linalg.norm(n)
        points[i], normals[i] = hits[i], n if float(n @ cands.normals[i]) >= 0.0 else -n
    rolls = transfer_roll(cands.normals, cands.rolls, np.eye(3), normals)
    return GraspCandidates(points, normals, rolls, cands.spreads.copy())


# ----------------------------------------------------------------------------------------------------
# One call


@dataclass(frozen=True, eq=False)
class PlannedObjectGrasp:
    """plan's answer: the grasp (point, normal, roll, spread; world frame, mm, rad), its simulated
    quality and status, the model's predicted quality when the grasp is one of the learned candidates
    (None otherwise), the simulations spent, `result` (the GraspResult: the grasp replayed once more
    with the tester, not counted), `fit` (the SuperquadricFit when one was made), the superquadric the
    learned prior planned on (`prior_shape`), the learned candidates with their predicted and simulated
    qualities and transfer modes (`candidates`), `search` (the SearchResult; its history is the quality
    against simulations spent) and timings (s)."""

    strategy: str
    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    roll: float
    spread: float
    simulated_quality: float
    predicted_quality: float | None
    status: str
    simulations: int
    result: Any
    fit: Any
    prior_shape: Any
    candidates: list[dict[str, Any]]
    search: SearchResult | None
    tester: Any = field(repr=False)
    timings: dict[str, float] = field(default_factory=dict)


def prepare_object(obj: Any, fit_seed: int = 0, need_prior: bool = True) -> tuple[Any, Any, Any]:
    """What plan works on: (the object simulated, the superquadric the learned prior plans on or None, the
    SuperquadricFit or None). A cloud is fitted and its superquadric simulated; a mesh (or any other
    GraspObject) is simulated itself and, when the prior is needed, fitted on 2,000 points sampled from its
    surface (seeded by fit_seed): the object's own sample_surface where it has one (a MeshObject; a
    CompositeObject's samples its union's outer surface only, none of a part's faces inside another part),
    else its mesh's faces by area."""
    from . import fit as fitting
    from .mesh import Mesh
    from .objects import GraspObject, MeshObject
    from .points import PointCloud
    from .shapes import Superquadric

    if isinstance(obj, PointCloud) or (isinstance(obj, np.ndarray) and obj.ndim == 2):
        f = fitting.superquadric(obj, seed=fit_seed)
        return f.shape, f.shape, f  # a cloud is no solid: its fitted superquadric is simulated
    if isinstance(obj, Mesh):
        obj = MeshObject(obj)
    if isinstance(obj, Superquadric):
        return obj, obj, None
    if isinstance(obj, GraspObject):
        if not need_prior:
            return obj, None, None
        points, _ = _surface_sampler(obj).sample_surface(_FIT_POINTS, seed=fit_seed)
        f = fitting.superquadric(points, seed=fit_seed)
        return obj, f.shape, f
    raise TypeError(f"object must be a Superquadric, a MeshObject (sqgrasp.load_mesh), a Mesh or a point cloud "
                    f"(sqgrasp.load_points, or an (N, 3) array in mm), got {type(obj).__name__}")


def _surface_sampler(obj: Any) -> Any:
    """What samples `obj`'s surface by area: the object itself when it has sample_surface, else a
    MeshObject of its mesh."""
    from .objects import MeshObject

    return obj if callable(getattr(obj, "sample_surface", None)) else MeshObject(obj.mesh())


def learned_seeds(model: Any, target: Any, shape: Any, k: int = 5, budget: int = 10_000_000
                  ) -> tuple[GraspCandidates, list[dict[str, Any]]]:
    """The learned prior's grasps on `target`: the `k` candidates on `shape` (learned_candidates), on a
    mesh once per transfer mode (keep, then project), at most `budget` of them; with one row per grasp
    (predicted_quality, transfer)."""
    cands, predicted = learned_candidates(model, shape, k)
    if target is shape:
        seeds, rows = cands, [{"predicted_quality": float(p), "transfer": None} for p in predicted]
    else:
        seeds, rows = GraspCandidates.of((np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0))), []
        for mode in TRANSFERS:
            seeds = seeds.concat(transfer_to_mesh(cands, target, mode))
            rows += [{"predicted_quality": float(p), "transfer": mode} for p in predicted]
    n = min(budget, len(seeds))
    return GraspCandidates(seeds.points[:n], seeds.normals[:n], seeds.rolls[:n], seeds.spreads[:n]), rows[:n]


def prior_seeds(model: Any, target: Any, shape: Any, k: int = 5, budget: int = 10_000_000, *, tester: Any = None,
                pool: SurfacePool | None = None, seed: int = 0) -> tuple[GraspCandidates, list[dict[str, Any]], Any]:
    """What the learned prior gives plan's search: the grasps it seeds it with (at most `budget`), one row
    per grasp (predicted_quality, transfer, prior) and the search's screen (None: unscreened). With no
    superquadric to plan on (`shape` None: a mesh with the shipped priors) the geometry prior's best 2 * `k`
    of the mesh itself and its screen (sqgrasp.geometry_prior; `tester` and its surface `pool` needed);
    else learned_seeds of `model` (None: the shipped prior for `shape`), unscreened."""
    if shape is not None:
        seeds, rows = learned_seeds(_prior_for(shape) if model is None else model, target, shape, k, budget)
        return seeds, [{**row, "prior": "superquadric"} for row in rows], None
    from .geometry_prior import default_geometry_prior, geometry_candidates

    if tester is None or pool is None:
        raise ValueError("the geometry prior needs the tester and its surface pool (tester=, pool=)")
    prior = default_geometry_prior()
    seeds, predicted = geometry_candidates(prior, tester, pool, min(2 * k, budget), seed=seed)
    rows = [{"predicted_quality": float(p), "transfer": None, "prior": "geometry"} for p in predicted]
    return seeds, rows, prior.screen(tester, pool)


def plan(object: Any, hand: Any = None, *, strategy: str = "learned+search", budget: int = 200, seed: int = 0,
         model: Any = None, candidates: int = 5, threads: int | None = None) -> PlannedObjectGrasp:
    """The best grasp of `object` (a Superquadric, a MeshObject, a Mesh or any GraspObject, or a point cloud: a PointCloud or
    (N, 3) points in mm, fitted first) for `budget` simulations with `strategy` (one of STRATEGIES; see
    the module). `hand` defaults to sqgrasp.barrett_hand(); `model` (the svr or gp learner, an
    RBFExpansion, or a grasp library (learner nearest_shape), in the paper's features) to the shipped prior
    (default_model()); `candidates` learned grasps (on a mesh: each simulated once per transfer, or twice as
    many of the geometry prior's when `model` is None); `threads` for test_many (None: all cores).
    Deterministic for a seed and the same for any thread count.

    The shipped prior is learned for the Barrett hand: with another hand and no `model`, "learned+search"
    plans as "search" (the returned strategy says so) and "learned" is refused."""
    from . import barrett_hand
    from .tester import GraspTester

    t0 = time.perf_counter()
    if not isinstance(strategy, str) or strategy not in STRATEGIES:
        raise ValueError(f"strategy = {strategy!r} is not a strategy: allowed {', '.join(STRATEGIES)}")
    budget = integer("budget", budget, low=1, high=10_000_000)
    seed = integer("seed", seed, low=0)
    k = integer("candidates", candidates, low=1, high=1000)
    hand = barrett_hand() if hand is None else hand
    if model is None and strategy.startswith("learned") and hand.name != "barrett":
        if strategy == "learned":
            raise ValueError(f"strategy = 'learned' needs a model for the {hand.name!r} hand: the shipped prior is "
                             "learned for the Barrett hand (pass model=..., or use 'search')")
        strategy = "search"
    learned = strategy.startswith("learned")
    # a mesh with the shipped priors is ranked by the geometry prior on the mesh itself: no fit
    target, shape, fit = prepare_object(object, seed, learned and model is not None)
    tester = GraspTester(hand, target)
    pool = surface_pool(tester, seed=seed) if strategy != "learned" or shape is None else None
    t1 = time.perf_counter()
    rows: list[dict[str, Any]] = []
    seeds = screen = None
    if learned:
        seeds, rows, screen = prior_seeds(model, target, shape, k, budget, tester=tester, pool=pool, seed=seed)
    t2 = time.perf_counter()
    if strategy == "random":
        found = random_grasps(tester, budget, seed, threads=threads, pool=pool)
    elif strategy == "learned":
        found = search_grasps(tester, len(seeds), seed, seeds, threads=threads, pool=_seeds_only(seeds))
    else:  # the geometry prior, when it chose the seeds, also screens the search's generations
        found = search_grasps(tester, budget, seed, seeds, threads=threads, pool=pool, screen=screen)
    t3 = time.perf_counter()
    for i, row in enumerate(rows):
        row["simulated_quality"] = float(found.evaluated.quality[i])
    best = int(np.argmax(found.evaluated.quality))
    predicted = rows[best]["predicted_quality"] if learned and best < len(rows) else None
    result = tester.test(found.point, found.normal, found.roll, found.spread)
    t4 = time.perf_counter()
    return PlannedObjectGrasp(strategy, found.point, found.normal, found.roll, found.spread, found.quality, predicted,
                              found.status, found.simulations, result, fit, shape, rows,
                              None if strategy == "learned" else found, tester,
                              {"setup_s": t1 - t0, "prior_s": t2 - t1, "simulate_s": t3 - t2, "replay_s": t4 - t3,
                               "total_s": t4 - t0})


def _seeds_only(seeds: GraspCandidates) -> Any:
    # "learned" simulates its seeds only (budget = the seeds): the search never draws from a pool, so a
    # one-point stand-in saves sampling the surface
    from .search import SurfacePool

    return SurfacePool(seeds.points[:1].copy(), seeds.normals[:1].copy(), 1.0)


def _main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m sqgrasp.planning", description=__doc__.splitlines()[0])
    p.add_argument("--build-default-model", action="store_true",
                   help=f"rebuild {DEFAULT_MODEL_PATH.name} (--layout table1) or {AXES_MODEL_PATH.name} (--layout axes)")
    p.add_argument("--layout", choices=("table1", "axes"), default="table1",
                   help="table1: the paper's features and data (default); axes: any semi-axes (sqgrasp.shape_prior)")
    p.add_argument("--out", default=None, help="where to write it (default: the shipped file of the layout)")
    p.add_argument("--workers", type=int, default=None, help="table1: dataset worker processes (default: every core)")
    p.add_argument("--data", default=None, help="table1: keep the paper dataset in this folder (a rerun resumes it)")
    p.add_argument("--shapes", type=int, default=120, help="axes: shapes of the sampling protocol")
    p.add_argument("--grasps", type=int, default=150, help="axes: grasps a shape")
    p.add_argument("--threads", type=int, default=None, help="axes: simulation threads (default: every core)")
    args = p.parse_args(argv)
    if not args.build_default_model:
        p.print_help()
        return 2
    if args.layout == "axes":
        path = build_axes_model(AXES_MODEL_PATH if args.out is None else args.out, n_shapes=args.shapes,
                                grasps_per_shape=args.grasps, threads=args.threads)
    else:
        path = build_default_model(DEFAULT_MODEL_PATH if args.out is None else args.out, workers=args.workers,
                                   data=args.data)
    print(f"wrote {path} ({path.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
