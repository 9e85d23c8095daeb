"""The geometry prior: grasp quality predicted from the object's own surface as the hand would see it, for
planning on meshes without a fitted superquadric (issue 18).

Why: the superquadric prior plans on a fit and loses in the transfer to the mesh (bench_plan: its grasps
reach 0.187 on the fit, 0.118-0.152 on the mesh), and bench_plan_prior measured that a prior whose best
grasp reaches ~0.88 of the optimum lets learned+search at 200 simulations reach the planning goal (0.987 of
it) where the fitted prior's 0.65 reaches 0.939. This prior looks at the mesh itself.

Features (layout sqgrasp.handframe.v1, `hand_frame_features`): 512 points of the object's surface in the
palm's frame of a candidate grasp (origin at the grasp's surface point, +z the approach, +y the roll's palm
axis, sqgrasp.planning.palm_y; the hand does not move): the share of them in each cell of a 4 x 8 x 6 grid
(x, y in +-110 mm, finer along y, the axis the thumb closes along; z from -50 mm, what stands out around the
contact, to 190 mm deep), the object's centre in the frame (where the wrench space's torques are measured
from), the points' mean, spread and x-y covariance inside the grid, the share inside, the standoff (the
nearest point to the palm plane within +-45 mm of the approach axis: what the palm meets first), cos and sin
of the spread and the object's largest extent. Millimetres throughout: the hand's size is fixed.

Model: gradient-boosted regression trees (scikit-learn's HistGradientBoostingRegressor, 300 trees of 31
leaves, learning rate 0.1) on the simulated epsilon of random grasps, kept as flat node arrays in an .npz
(no pickle) and evaluated by the C++ core (sqgrasp._core.TreeEnsemble), so planning imports no
scikit-learn. Trained by `python -m sqgrasp.geometry_prior --build` on objects that none of the benchmarks
or tests plan on: pybullet_data's random_urdfs 010-129 and 80 superquadrics of sqgrasp.shape_prior's
AxesProtocol (seed 11), 3,000 random grasps each (600,000 simulations).

Use, both in sqgrasp.plan on a mesh: `geometry_candidates` ranks `n_candidates` grasps drawn uniformly on
the surface by the prediction and keeps the best `k`, each at least 10 % of the object's extent or 0.6 rad
of roll from the ones kept: the search's seeds. `GeometryPrior.screen` is the search's screen: each
generation is drawn four times over and the best-predicted quarter simulated.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._rng import stable_rng
from ._validate import integer
from .search import GraspCandidates, SurfacePool

__all__ = ["GEOMETRY_PRIOR_PATH", "HANDFRAME_LAYOUT", "GeometryPrior", "build_geometry_prior", "default_geometry_prior",
           "geometry_candidates", "hand_frame_features", "load_geometry_prior"]

HANDFRAME_LAYOUT = "sqgrasp.handframe.v1"
GEOMETRY_PRIOR_PATH = Path(__file__).resolve().parent / "data" / "planner_prior_trees_handframe_v1.npz"
PRIOR_FORMAT = "sqgrasp.tree_prior"
PRIOR_FORMAT_VERSION = 1
CLOUD_POINTS = 512
"""Surface points the features see (in a trial on bench_plan's meshes 1,024 ranked about as well, at twice
the time)."""
N_FEATURES = 4 * 8 * 6 + 15
"""The grid's cells and 15 more (sqgrasp::HandFrameGrid's defaults)."""
N_CANDIDATES = 4000
"""Candidates ranked per plan (one trial on bench_plan's meshes: the best of the 5 best-predicted reached 0.75
of the optimum on the median mesh from 4,000 candidates, 0.65 from 2,000)."""


def _cloud(pool: SurfacePool) -> NDArray[np.float64]:
    """The CLOUD_POINTS pool points the features see: the same for a pool whatever the caller's seed."""
    rng = stable_rng(0, "sqgrasp.geometry_prior.cloud")
    n = len(pool.points)
    return pool.points[rng.choice(n, CLOUD_POINTS, replace=False)] if n > CLOUD_POINTS else pool.points


def hand_frame_features(cloud: Any, center: Any, extent: float, grasps: GraspCandidates) -> NDArray[np.float64]:
    """The sqgrasp.handframe.v1 features (N, N_FEATURES) of `grasps` on an object whose surface is `cloud`
    (K, 3) mm, centre `center` (3,) mm and largest extent `extent` mm (see the module docstring; computed by
    the C++ core, sqgrasp::hand_frame_features)."""
    from ._core import hand_frame_features as core

    return np.asarray(core(np.ascontiguousarray(cloud, dtype=np.float64), np.asarray(center, dtype=np.float64),
                           float(extent), grasps.points, grasps.normals, grasps.rolls, grasps.spreads))


class GeometryPrior:
    """A loaded geometry prior: `predict(features)` (the C++ tree sum) and its file's `header`."""

    def __init__(self, trees: Any, header: dict[str, Any]) -> None:
        self.trees = trees
        self.header = header

    def predict(self, features: Any) -> NDArray[np.float64]:
        """Predicted epsilon (N,) of feature rows (N, N_FEATURES)."""
        return np.asarray(self.trees.predict(np.ascontiguousarray(features, dtype=np.float64)))

    def screen(self, tester: Any, pool: SurfacePool) -> Any:
        """The predicted epsilon of grasps on `tester`'s object (whose surface is `pool`) as a callable
        GraspCandidates -> (N,): the `screen` of sqgrasp.search_grasps."""
        cloud, center = _cloud(pool), np.asarray(tester.object_center, dtype=np.float64)
        return lambda grasps: self.predict(hand_frame_features(cloud, center, pool.extent, grasps))


def load_geometry_prior(path: str | os.PathLike[str] = GEOMETRY_PRIOR_PATH) -> GeometryPrior:
    """The geometry prior of a file build_geometry_prior wrote, read without unpickling; another format,
    version or layout raises ValueError."""
    from ._core import TreeEnsemble

    keys = ("feature", "threshold", "left", "right", "value", "roots", "baseline")
    with np.load(path, allow_pickle=False) as z:
        try:
            header = json.loads(str(z["header"]))
            arrays = {k: z[k] for k in keys}
        except (KeyError, ValueError) as exc:
            raise ValueError(f"{path} is not a sqgrasp geometry prior file: {exc}") from None
    if header.get("format") != PRIOR_FORMAT or header.get("format_version") != PRIOR_FORMAT_VERSION:
        raise ValueError(f"{path} is not a {PRIOR_FORMAT} v{PRIOR_FORMAT_VERSION} file: header {header!r}")
    if header.get("feature_layout") != HANDFRAME_LAYOUT or header.get("n_features") != N_FEATURES:
        raise ValueError(f"{path} has feature_layout {header.get('feature_layout')!r} with {header.get('n_features')} "
                         f"features: allowed {HANDFRAME_LAYOUT!r} with {N_FEATURES}")
    shapes = {k: a.shape for k, a in arrays.items()}
    if arrays["baseline"].ndim != 0 or any(a.ndim != 1 for k, a in arrays.items() if k != "baseline"):
        raise ValueError(f"{path} holds arrays of shapes {shapes}: allowed one dimension each, baseline a scalar")
    try:
        trees = TreeEnsemble(arrays["feature"], arrays["threshold"], arrays["left"], arrays["right"], arrays["value"],
                             arrays["roots"], float(arrays["baseline"]), N_FEATURES)
    except ValueError as exc:
        raise ValueError(f"{path} holds no valid trees: {exc}") from None
    return GeometryPrior(trees, header)


_DEFAULT: list[GeometryPrior] = []


def default_geometry_prior() -> GeometryPrior:
    """The shipped geometry prior (loaded once)."""
    if not _DEFAULT:
        if not GEOMETRY_PRIOR_PATH.exists():
            raise FileNotFoundError(f"the geometry prior {GEOMETRY_PRIOR_PATH} is missing: rebuild it with "
                                    "`python -m sqgrasp.geometry_prior --build`")
        _DEFAULT.append(load_geometry_prior(GEOMETRY_PRIOR_PATH))
    return _DEFAULT[0]


def geometry_candidates(prior: GeometryPrior, tester: Any, pool: SurfacePool, k: int = 5, *,
                        n_candidates: int = N_CANDIDATES, seed: int = 0) -> tuple[GraspCandidates, NDArray[np.float64]]:
    """The `k` best-predicted of `n_candidates` grasps uniform on `pool` (the tester's object's surface;
    roll in [0, 2pi), spread in [0, pi/2]), each at least 10 % of the object's extent or 0.6 rad of roll from
    those kept before it; with their predicted qualities. Deterministic for a seed."""
    k = integer("k", k, low=1, high=10_000)
    n_candidates = integer("n_candidates", n_candidates, low=k, high=1_000_000)
    seed = integer("seed", seed, low=0)
    rng = stable_rng(seed, "sqgrasp.geometry_prior.candidates")
    idx = rng.integers(0, len(pool.points), n_candidates)
    g = GraspCandidates(pool.points[idx], pool.normals[idx], rng.uniform(0.0, 2.0 * math.pi, n_candidates),
                        rng.uniform(0.0, 0.5 * math.pi, n_candidates))
    predicted = prior.screen(tester, pool)(g)
    kept: list[int] = []
    for i in np.argsort(-predicted, kind="stable"):
        far = np.linalg.norm(g.points[kept] - g.points[i], axis=1) > 0.1 * pool.extent
        turned = np.abs(np.angle(np.exp(1j * (g.rolls[kept] - g.rolls[i])))) > 0.6
        if np.all(far | turned):
            kept.append(int(i))
            if len(kept) == k:
                break
    c = np.asarray(kept, dtype=np.intp)
    return GraspCandidates(g.points[c], g.normals[c], g.rolls[c], g.spreads[c]), predicted[c]


# ----------------------------------------------------------------------------------------------------
# Building the shipped prior

TRAINING_URDFS = range(10, 130)
"""pybullet_data's random_urdfs the prior learns from: none of bench_plan's (000-009) or the tests'."""
TRAINING_SUPERQUADRICS = 80
TRAINING_GRASPS = 3000
TREE_PARAMS = {"max_iter": 300, "learning_rate": 0.1, "max_leaf_nodes": 31, "early_stopping": False, "random_state": 0}


def _training_objects(urdfs: range = TRAINING_URDFS, superquadrics: int = TRAINING_SUPERQUADRICS
                      ) -> list[tuple[str, Any, int]]:
    """(name, a function making the object, seed of its random grasps) of the training set, in order."""
    import pybullet_data

    from .loading import load_mesh
    from .shape_prior import AxesProtocol

    root = Path(pybullet_data.getDataPath()) / "random_urdfs"
    out: list[tuple[str, Any, int]] = []
    for i in urdfs:
        out.append((f"random_urdfs/{i:03d}", lambda i=i: load_mesh(root / f"{i:03d}" / f"{i:03d}.urdf"), 7 + i))
    shapes = AxesProtocol(n_shapes=superquadrics, grasps_per_shape=1, seed=11).shapes() if superquadrics else []
    for i, shape in enumerate(shapes):
        out.append((f"axes_protocol_11/{i:03d}", lambda shape=shape: shape, 500 + i))
    return out


def _object_rows(make: Any, grasp_seed: int, grasps: int, hand: Any, threads: int | None,
                 cached: Path | None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Features and simulated qualities of one training object's random grasps; the grasps and qualities
    are kept in `cached` (an .npz) when given and read back from it when it exists."""
    from .search import random_grasps, surface_pool
    from .tester import GraspTester

    tester = GraspTester(hand, make())
    pool = surface_pool(tester, seed=0)
    if cached is not None and cached.exists():
        with np.load(cached, allow_pickle=False) as z:
            ev = GraspCandidates(z["points"], z["normals"], z["rolls"], z["spreads"], z["quality"])
    else:
        ev = random_grasps(tester, grasps, seed=grasp_seed, threads=threads, pool=pool).evaluated
        if cached is not None:
            tmp = cached.with_suffix(".tmp.npz")
            np.savez(tmp, points=ev.points, normals=ev.normals, rolls=ev.rolls, spreads=ev.spreads, quality=ev.quality)
            os.replace(tmp, cached)  # a killed run leaves no half-written object behind
    assert ev.quality is not None
    return hand_frame_features(_cloud(pool), tester.object_center, pool.extent, ev), np.asarray(ev.quality)


def build_geometry_prior(path: str | os.PathLike[str] = GEOMETRY_PRIOR_PATH, *, data: str | os.PathLike[str] | None = None,
                         threads: int | None = None, progress: bool = True, urdfs: range = TRAINING_URDFS,
                         superquadrics: int = TRAINING_SUPERQUADRICS, grasps: int = TRAINING_GRASPS) -> Path:
    """Rebuild the shipped geometry prior (see the module docstring for the training set and model) at
    `path`: `grasps` random grasps on each of pybullet_data's random_urdfs `urdfs` and `superquadrics`
    AxesProtocol shapes (the defaults are the shipped file's: 600,000 simulations with the Barrett hand,
    ~10 min on the 2-vCPU VM, then the trees, ~2 min). Each object's grasps and qualities are kept in
    `data` (a folder) when given, so a rerun resumes. Needs pybullet (its pybullet_data objects; the `test`
    extra) and scikit-learn. Run as `python -m sqgrasp.geometry_prior --build`."""
    import sklearn
    from sklearn.ensemble import HistGradientBoostingRegressor

    from . import barrett_hand

    hand = barrett_hand()
    folder = None if data is None else Path(data)
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
    xs, ys = [], []
    urdfs = range(integer("urdfs start", urdfs.start, low=0), integer("urdfs stop", urdfs.stop, low=0, high=1000))
    superquadrics = integer("superquadrics", superquadrics, low=0)
    grasps = integer("grasps", grasps, low=1)
    objects = _training_objects(urdfs, superquadrics)
    if not objects:
        raise ValueError("build_geometry_prior needs at least one training object (urdfs or superquadrics)")
    for j, (name, make, grasp_seed) in enumerate(objects):
        cached = None if folder is None else folder / (name.replace("/", "_") + ".npz")
        x, y = _object_rows(make, grasp_seed, grasps, hand, threads, cached)
        xs.append(x)
        ys.append(y)
        if progress:
            print(f"[{j + 1}/{len(objects)}] {name}: best {y.max():.3f}", flush=True)
    X, y = np.vstack(xs), np.concatenate(ys)
    model = HistGradientBoostingRegressor(**TREE_PARAMS).fit(X, y)
    arrays = _tree_arrays(model)
    header = {"format": PRIOR_FORMAT, "format_version": PRIOR_FORMAT_VERSION, "feature_layout": HANDFRAME_LAYOUT,
              "n_features": N_FEATURES, "learner": "HistGradientBoostingRegressor", "params": TREE_PARAMS,
              "scikit_learn": sklearn.__version__, "source": "python -m sqgrasp.geometry_prior --build",
              "training": {"random_urdfs": [urdfs.start, urdfs.stop - 1],
                           "axes_protocol": {"n_shapes": superquadrics, "seed": 11},
                           "grasps_per_object": grasps, "rows": int(len(y)),
                           "r2_train": float(model.score(X, y))}}
    path = Path(path)
    with open(path, "wb") as fh:  # a file object: numpy would add ".npz" to a path without it
        np.savez_compressed(fh, header=np.array(json.dumps(header, sort_keys=True)), **arrays)
    return path


def _tree_arrays(model: Any) -> dict[str, NDArray[Any]]:
    """A fitted HistGradientBoostingRegressor's trees as TreeEnsemble's flat arrays (its node records are
    scikit-learn's private `_predictors`; read at build time only)."""
    parts: dict[str, list[NDArray[Any]]] = {k: [] for k in ("feature", "threshold", "left", "right", "value")}
    roots, offset = [], 0
    for (tree,) in model._predictors:
        nodes = tree.nodes
        leaf = nodes["is_leaf"].astype(bool)
        roots.append(offset)
        parts["feature"].append(np.where(leaf, -1, nodes["feature_idx"]).astype(np.int32))
        parts["threshold"].append(nodes["num_threshold"].astype(np.float64))
        parts["left"].append(np.where(leaf, 0, nodes["left"] + offset).astype(np.int32))
        parts["right"].append(np.where(leaf, 0, nodes["right"] + offset).astype(np.int32))
        parts["value"].append(np.where(leaf, nodes["value"], 0.0).astype(np.float64))
        offset += len(nodes)
    out = {k: np.concatenate(v) for k, v in parts.items()}
    out["roots"] = np.asarray(roots, dtype=np.int32)
    out["baseline"] = np.array(float(np.ravel(model._baseline_prediction)[0]))
    return out


def _main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m sqgrasp.geometry_prior", description=__doc__.splitlines()[0])
    p.add_argument("--build", action="store_true", help=f"rebuild {GEOMETRY_PRIOR_PATH.name}")
    p.add_argument("--out", default=None, help="where to write it (default: the shipped file)")
    p.add_argument("--data", default=None, help="keep each training object's rows in this folder (a rerun resumes)")
    p.add_argument("--threads", type=int, default=None, help="simulation threads (default: every core)")
    args = p.parse_args(argv)
    if not args.build:
        p.print_help()
        return 2
    path = build_geometry_prior(GEOMETRY_PRIOR_PATH if args.out is None else args.out, data=args.data,
                                threads=args.threads)
    print(f"wrote {path} ({path.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
