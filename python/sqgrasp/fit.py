"""Superquadric recovery: one superquadric fitted to a point cloud, robust to noise, outliers and partial
views (issue 17).

`superquadric(points)` calls the C++ core's `sqgrasp::fit` (cpp/include/sqgrasp/fit.hpp): an EMS-style
probabilistic fit (Liu et al., CVPR 2022, from its published description) -- a Gaussian about the surface
for inliers and a uniform density over the cloud's bounding box for outliers, EM with a bounded
Levenberg-Marquardt M-step on the radial distance, and switching among equivalent parameterisations to
leave local optima. It fits in normalised units (centroid, principal axes, RMS radius), so the result does
not depend on the cloud's frame, scale or point order. Everything returned is in mm.

`superquadrics(points)` decomposes a cloud into several superquadrics whose union (F = min f_i, a
sqgrasp.composite.CompositeObject) is the object, by hierarchical splitting (as hierarchical EMS does):
fit one, split the worst-fitted part in two and refit the halves, keep the split only when the Bayesian
information criterion of the whole cloud falls, merge two touching parts when that lowers it (undoing a
greedy split gone wrong). Splitting was chosen over a volumetric method (Marching-Primitives) because a
cloud, often one view of an object, has no inside to compute a signed distance field from, and because
each step reuses the one-superquadric fit of the core, so its robustness to outliers carries over. The
criterion scores the distance of every point to the union's surface (not to its own part), so a part that
swallows another's points pays for it; sigma has a floor (a fraction of the cloud's size) so that a
noise-free cloud is not split to chase rounding.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import finite_array, integer, length_factor, real
from .composite import CompositeObject, outside_others, surface_quadrature
from .points import PointCloud
from .shapes import Superquadric
from .fit_io import load_fit as load_fit, save_fit as save_fit  # fit files: sqgrasp/fit_io.py

__all__ = ["MultiSuperquadricFit", "SuperquadricFit", "superquadric", "superquadrics"]

# deformations= -> (taper, bend) of the core's fit
_DEFORMATIONS = {None: (False, False), "taper": (True, False), "bend": (False, True), "taper+bend": (True, True)}


@dataclass(frozen=True, eq=False)
class SuperquadricFit:
    """One fitted superquadric and how well the cloud supports it."""

    shape: Superquadric
    """The superquadric (semi-axes in mm, `pose` its own frame -> the cloud's frame)."""
    inliers: NDArray[np.bool_]
    """(N,) True where the point's posterior inlier probability exceeds 0.5, in input order."""
    inlier_probability: NDArray[np.float64]
    """(N,) posterior probability that each point lies on the surface (the E-step's weights)."""
    residual: float
    """RMS radial distance (mm) from the inliers to the surface, along the ray from its centre."""
    iterations: int
    """Levenberg-Marquardt steps in all, every EM iteration and every switching candidate included."""
    em_iterations: int
    """EM iterations of the kept solution."""
    switches: int
    """Switches to another parameterisation that improved the likelihood and were kept."""
    sigma: float
    """Standard deviation (mm) of the inlier Gaussian at the end."""

    def __repr__(self) -> str:
        return (f"SuperquadricFit({self.shape!r}, {int(self.inliers.sum())}/{len(self.inliers)} inliers, "
                f"residual {self.residual:.4g} mm, {self.iterations} iterations)")


def superquadric(points: Any, normals: Any = None, *, outlier_ratio: float = 0.1, seed: int = 0,
                 units: str = "mm", max_em_iterations: int = 20, em_tolerance: float = 1e-3,
                 max_switches: int = 2, max_lm_iterations: int = 10,
                 max_search_points: int = 500, deformations: str | None = None) -> SuperquadricFit:
    """Fit one superquadric (pose, semi-axes, 0 < e1, e2 <= 2) to `points` (N, 3) or a `PointCloud`.

    `units` ("mm", "cm", "m") is the points' unit; the result is in mm. `outlier_ratio` is the prior
    fraction of outliers (EMS's default 0.1; 0 for a plain least-squares fit of the radial distance).
    `normals` (N, 3) are checked but not used: the radial residual needs none (kept so a cloud's normals
    can be passed as they come). The search (EM from the principal axes, then switching among equivalent
    parameterisations) runs on at most `max_search_points` points (0: all), a subset that `seed` picks as
    a function of the point set (not of its frame, scale or order); the solution is then refined by EM on
    all points. Deterministic for a seed. `deformations` ("taper", "bend" or "taper+bend"; None: none)
    also fits Solina & Bajcsy's tapering and/or bending (`Superquadric(taper=, bend=)`), starting from the
    undeformed solution; slower (a numeric Jacobian). Raises ValueError naming the parameter on bad input: fewer than 10 points,
    a non-finite value, all points equal, or points on a plane or a line.
    """
    p = _points(points, normals)
    factor = length_factor(units)
    ratio = real("outlier_ratio", outlier_ratio, low=0.0, high=1.0, high_open=True)
    seed = integer("seed", seed, low=0, high=2**64 - 1)
    max_em = integer("max_em_iterations", max_em_iterations, low=1, high=100000)
    tol = real("em_tolerance", em_tolerance, low=0.0, high=1.0, low_open=True, high_open=True)
    switches = integer("max_switches", max_switches, low=0, high=100)
    max_lm = integer("max_lm_iterations", max_lm_iterations, low=1, high=100000)
    search = integer("max_search_points", max_search_points, low=0)
    if deformations is not None and not isinstance(deformations, str):
        raise TypeError(f"deformations must be None or a str, got {type(deformations).__name__} {deformations!r}")
    if deformations not in _DEFORMATIONS:
        raise ValueError(f"deformations = {deformations!r} is not allowed: allowed None, 'taper', 'bend', 'taper+bend'")
    taper, bend = _DEFORMATIONS[deformations]
    mm = np.ascontiguousarray(p * factor, dtype=np.float64)
    try:
        r = _core.fit_superquadric(mm, ratio, max_em, tol, switches, max_lm, search, seed, taper, bend)
    except ValueError as exc:
        # The core's messages say "fit: points ..."; name the parameter as Python callers know it.
        raise ValueError(str(exc).replace("fit: ", "", 1)) from None
    core = r.shape
    kx, ky, k, alpha = core.deformation
    shape = Superquadric(core.e1, core.e2, axes=np.asarray(core.semi_axes), pose=np.asarray(core.pose),
                         taper=(kx, ky), bend=(k, alpha))
    prob = np.asarray(r.inlier_probability, dtype=np.float64)
    return SuperquadricFit(shape=shape, inliers=prob > 0.5, inlier_probability=prob, residual=float(r.residual),
                           iterations=int(r.iterations), em_iterations=int(r.em_iterations),
                           switches=int(r.switches), sigma=float(r.sigma))


def _points(points: Any, normals: Any) -> NDArray[np.float64]:
    """The (N, 3) points of an array or a PointCloud, checked (at least 10, finite; normals shaped)."""
    if isinstance(points, PointCloud):
        if normals is None:
            normals = points.normals
        p = points.points
    else:
        p = finite_array("points", points, shape=(None, 3))
    if len(p) < 10:
        raise ValueError(f"points must hold at least 10 points (a superquadric has 11 parameters), got {len(p)}")
    if normals is not None:
        finite_array("normals", normals, shape=(len(p), 3))
    return p


# ---------------------------------------------------------------------------------------------------------
# Several superquadrics: hierarchical splitting with a model-selection rule.

_PARAMS_PER_PART = 11  # centre 3, rotation 3, semi-axes 3, e1, e2
_SURFACE_SAMPLES = 2000  # samples of a fitted part's surface for point-to-surface distances


@dataclass(frozen=True, eq=False)
class MultiSuperquadricFit:
    """Several superquadrics fitted to one cloud, their union the object."""

    parts: tuple[SuperquadricFit, ...]
    """Each part's fit, largest part (most points) first; its `inliers` and `inlier_probability` are over the
    points it was fitted to (those labelled with it then; `labels` is the final word)."""
    labels: NDArray[np.int64]
    """(N,) the part each input point lies on (the nearest part's surface), -1 for an outlier."""
    object: CompositeObject
    """The union of the parts' shapes (sqgrasp.composite.CompositeObject), what the tester takes."""
    residual: float
    """RMS distance (mm) from the inlier points to the union's surface."""
    sigma: float
    """Standard deviation (mm) of the inlier Gaussian about the union's surface (at least the noise floor)."""
    criterion: float
    """The model-selection score of the kept decomposition (BIC; lower is better)."""
    history: tuple[tuple[int, float, bool], ...]
    """Every split tried, in order: (parts after it, its criterion, whether it was kept)."""

    @property
    def shapes(self) -> tuple[Superquadric, ...]:
        """The parts' superquadrics (posed, mm)."""
        return tuple(p.shape for p in self.parts)

    def __repr__(self) -> str:
        return (f"MultiSuperquadricFit({len(self.parts)} parts, {int((self.labels >= 0).sum())}/{len(self.labels)} "
                f"inliers, residual {self.residual:.4g} mm)")


def superquadrics(points: Any, normals: Any = None, *, max_parts: int = 8, outlier_ratio: float = 0.1, seed: int = 0,
                  units: str = "mm", noise_floor: float = 5e-3, min_part_fraction: float = 0.02,
                  refine_rounds: int = 1, max_search_points: int = 500) -> MultiSuperquadricFit:
    """Decompose `points` (N, 3) or a `PointCloud` into at most `max_parts` superquadrics whose union
    (F = min f_i) is the object, by hierarchical splitting.

    Start from one superquadric (`superquadric`); then repeatedly take the worst-fitted part and try to
    split its points in two: across each of its points' three principal planes, and its poorly fitted
    points (beyond 2.5 sigma, or the worst 30 %) or the largest connected piece of them against the rest,
    each split refined `refine_rounds` times (fit both halves, give every point to the nearer surface);
    the two best are fitted in full. A split is kept only when it pays for itself: the
    Bayesian information criterion of the whole cloud, -2 log L + 11 K log N, must fall, L the likelihood
    of a Gaussian (sigma) about the union's surface mixed with outliers uniform over the cloud's
    principal-axes box, inlier points spread over the union's outer area. When no split pays (or at
    `max_parts`), merging two touching parts into one is tried and kept when it lowers the criterion.
    Each kept split or merge is followed by global passes (every point to its nearest part, each part
    refitted) while they lower it. A part that no split improves is not tried again while it holds the
    same points; the search stops when neither a split nor a merge pays (at most 4 max_parts steps).

    `noise_floor`: sigma is at least this fraction of the cloud's RMS radius, so a noise-free cloud is not
    split to chase rounding. `min_part_fraction`: a part holds at least this fraction of the points (and
    at least 10). `normals`, `outlier_ratio`, `seed`, `units` and `max_search_points` as in `superquadric`,
    which fits every part (normals are checked, not used). Everything is computed from distances and principal axes of the points, so the
    result does not depend on the cloud's frame, scale or order; deterministic for a seed. Raises
    ValueError naming the parameter on bad input (as `superquadric`, and max_parts < 1).
    """
    p = _points(points, normals)
    factor = length_factor(units)
    k_max = integer("max_parts", max_parts, low=1, high=64)
    ratio = real("outlier_ratio", outlier_ratio, low=0.0, high=1.0, high_open=True)
    seed = integer("seed", seed, low=0, high=2**64 - 1)
    floor = real("noise_floor", noise_floor, low=0.0, high=1.0, low_open=True)
    fraction = real("min_part_fraction", min_part_fraction, low=0.0, high=0.5)
    rounds = integer("refine_rounds", refine_rounds, low=0, high=100)
    search = integer("max_search_points", max_search_points, low=0)
    mm = np.ascontiguousarray(p * factor, dtype=np.float64)
    problem = _Problem(mm, ratio, seed, search, floor, max(10, int(np.ceil(fraction * len(mm)))))
    state = problem.state([problem.fit(np.arange(len(mm)))])
    history: list[tuple[int, float, bool]] = []
    refused: set[bytes] = set()
    for _ in range(4 * k_max):  # each pass keeps a split or a merge, or ends the search; bounded anyway
        step = _split_step(problem, state, refused, rounds, history) if len(state.parts) < k_max else None
        if step is None:
            step = problem.best_merge(state, history)
        if step is None:
            break
        state = problem.polish(step)
    return problem.result(state, tuple(history))


def _split_step(problem: _Problem, state: _State, refused: set[bytes], rounds: int,
                history: list[tuple[int, float, bool]]) -> _State | None:
    """The first split that pays for itself, trying the worst-fitted parts first (None: none does)."""
    for k in state.worst_first():
        key = state.fingerprint(k)
        if key in refused:
            continue
        candidate = problem.best_split(state, k, rounds)
        kept = candidate is not None and candidate.cost < state.cost
        history.append((len(state.parts) + 1, np.inf if candidate is None else candidate.cost, kept))
        if kept:
            return candidate
        refused.add(key)
    return None


@dataclass
class _Surface:
    """A fitted part's surface as dense samples, for signed point-to-surface distances (negative inside)."""

    fit: SuperquadricFit
    samples: Any = None
    normals: Any = None
    tree: Any = None
    spacing: float = 0.0
    quadrature: Any = None  # (exact surface points, areas) for the union's outer area

    def __post_init__(self) -> None:
        from scipy.spatial import cKDTree

        from .cloud_sampling import sample_superquadric

        shape = self.fit.shape
        c = sample_superquadric(shape, _SURFACE_SAMPLES, seed=0, resolution=32)
        self.samples, self.normals, self.tree = c.points, c.normals, cKDTree(c.points)
        _, exact, weights = surface_quadrature(shape, shape.mesh(12))
        self.quadrature = (exact, weights)
        self.spacing = float(np.sqrt(weights.sum() / _SURFACE_SAMPLES))

    def signed(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Signed distances (mm) of points q (M, 3): point-to-plane at the nearest sample, but never less
        than the distance to that sample less the sample spacing (the plane underestimates off a corner)."""
        shape = self.fit.shape
        dist, idx = self.tree.query(q)
        plane = np.abs(np.einsum("ij,ij->i", q - self.samples[idx], self.normals[idx]))
        f = shape.inside_outside(q)
        with np.errstate(divide="ignore", over="ignore"):
            # the distance to the surface point on the ray from the centre: exact zero on the surface, and
            # never below the true distance, so it tightens the sampled estimate near the surface
            radial = np.linalg.norm(q - shape.pose[:3, 3], axis=1) * np.abs(1.0 - f ** (-shape.e1 / 2.0))
        mag = np.minimum(np.maximum(plane, dist - self.spacing), radial)
        return np.where(f < 1.0, -mag, mag)


@dataclass
class _State:
    """One decomposition: its parts, every point's signed distance to every part, and its score."""

    parts: list[_Surface]
    distances: NDArray[np.float64]  # (K, N) signed
    labels: NDArray[np.int64]  # nearest part's surface
    union: NDArray[np.float64]  # |min_k signed|: distance to the union's surface
    cost: float
    sigma: float
    outlier: NDArray[np.float64]  # posterior outlier probability

    def worst_first(self) -> list[int]:
        """Part indices, the largest mean squared misfit (in sigma) first."""
        misfit = np.minimum((self.union / self.sigma) ** 2, 25.0)
        score = [float(misfit[self.labels == k].mean()) if np.any(self.labels == k) else 0.0
                 for k in range(len(self.parts))]
        return sorted(range(len(self.parts)), key=lambda k: -score[k])

    def fingerprint(self, k: int) -> bytes:
        """Which points part k holds (a refused split is not retried while they stay the same)."""
        return np.packbits(self.labels == k).tobytes()


class _Problem:
    """The cloud and the options of one `superquadrics` call."""

    def __init__(self, mm: NDArray[np.float64], ratio: float, seed: int, search: int, floor: float,
                 min_points: int) -> None:
        self.mm, self.ratio, self.seed, self.search, self.min_points = mm, ratio, seed, search, min_points
        centred = mm - mm.mean(axis=0)
        scale = float(np.sqrt(np.mean(np.sum(centred**2, axis=1))))
        self.floor = floor * scale
        _, axes = np.linalg.eigh(centred.T @ centred)
        proj = centred @ axes  # the principal-axes box: its volume does not depend on the cloud's frame
        self.volume = float(np.prod(np.maximum(np.ptp(proj, axis=0), 1e-12 * scale)))
        from scipy.spatial import cKDTree

        # the median distance from a point to its nearest neighbour: the scale of "connected"
        self.spacing = float(np.median(cKDTree(mm).query(mm, k=2)[0][:, 1]))

    def fit(self, idx: NDArray[np.int64], quick: bool = False) -> _Surface:
        """The part fitted to points idx; `quick` without switching (a quarter of the time), to compare
        candidate splits, whose winner is then fitted in full."""
        return _Surface(superquadric(self.mm[idx], outlier_ratio=self.ratio, seed=self.seed,
                                     max_search_points=self.search, max_switches=0 if quick else 2))

    def state(self, parts: list[_Surface], distances: NDArray[np.float64] | None = None) -> _State:
        """Score a decomposition: EM for sigma (floored) and the outlier weight on the union distances."""
        if distances is None:
            distances = np.stack([s.signed(self.mm) for s in parts])
        union = np.abs(distances.min(axis=0))
        labels = np.argmin(np.abs(distances), axis=0).astype(np.int64)
        shapes = [s.fit.shape for s in parts]
        area = sum(float(s.quadrature[1] @ outside_others(shapes, k, s.quadrature[0])) for k, s in enumerate(parts))
        area = max(area, 1e-12 * self.floor**2)
        n = len(union)
        w = min(max(self.ratio, 1e-3), 0.5) if self.ratio > 0.0 else 0.0
        sigma = max(float(np.sqrt(np.mean(union**2))), self.floor)
        for _ in range(50):
            inlier = (1.0 - w) * np.exp(-0.5 * (union / sigma) ** 2) / (np.sqrt(2.0 * np.pi) * sigma * area)
            total = inlier + w / self.volume
            post = inlier / np.maximum(total, 1e-300)
            new_sigma = max(float(np.sqrt(np.sum(post * union**2) / max(post.sum(), 1e-300))), self.floor)
            if w > 0.0:
                w = float(np.clip(1.0 - post.mean(), 1e-3, 0.5))
            done = abs(new_sigma - sigma) <= 1e-6 * sigma
            sigma = new_sigma
            if done:
                break
        inlier = (1.0 - w) * np.exp(-0.5 * (union / sigma) ** 2) / (np.sqrt(2.0 * np.pi) * sigma * area)
        total = inlier + w / self.volume
        cost = float(-2.0 * np.sum(np.log(np.maximum(total, 1e-300))) + _PARAMS_PER_PART * len(parts) * np.log(n))
        return _State(parts, distances, labels, union, cost, sigma, 1.0 - inlier / np.maximum(total, 1e-300))

    def best_split(self, state: _State, k: int, rounds: int) -> _State | None:
        """The best of the candidate splits of part k (None when none leaves both halves enough points)."""
        idx = np.flatnonzero(state.labels == k)
        if len(idx) < 2 * self.min_points:
            return None
        x = self.mm[idx]
        centred = x - x.mean(axis=0)
        _, axes = np.linalg.eigh(centred.T @ centred)
        masks = [centred @ axes[:, j] > 0.0 for j in (2, 1, 0)]  # across each principal axis
        off = np.abs(state.distances[k, idx])
        # the poorly fitted points (beyond 2.5 sigma; the worst 30 % when misfit inflates sigma), and the
        # largest connected piece of them: a protrusion of another part, without those of a third
        for bad in (off > 2.5 * state.sigma, off > np.quantile(off, 0.7)):
            masks += [bad, self._largest_piece(x, bad)]
        others = [s for j, s in enumerate(state.parts) if j != k]
        other_d = np.delete(state.distances, k, axis=0)

        def split(halves: tuple[_Surface, _Surface]) -> _State:
            d = np.concatenate([other_d, np.stack([h.signed(self.mm) for h in halves])])
            return self.state(others + list(halves), d)

        ranked: list[tuple[float, int, NDArray[np.bool_]]] = []
        for i, mask in enumerate(masks):
            refined = self._refine(idx, mask, rounds)
            if refined is not None:
                ranked.append((split(refined[0]).cost, i, refined[1]))
        # the quick fits rank the candidates; the two best are fitted in full and the better kept
        finals = [split((self.fit(idx[m]), self.fit(idx[~m]))) for _, _, m in sorted(ranked, key=lambda t: t[:2])[:2]]
        return min(finals, key=lambda st: st.cost) if finals else None

    def _largest_piece(self, x: NDArray[np.float64], mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """The largest connected piece of the points x[mask]: points closer than three times the cloud's
        median neighbour spacing are connected."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import cKDTree

        sub = np.flatnonzero(mask)
        if len(sub) < 2:
            return mask
        pairs = cKDTree(x[sub]).query_pairs(3.0 * self.spacing, output_type="ndarray")
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(sub), len(sub)))
        _, piece = connected_components(graph, directed=False)
        out = np.zeros_like(mask)
        out[sub[piece == np.argmax(np.bincount(piece))]] = True
        return out

    def _refine(self, idx: NDArray[np.int64], mask: NDArray[np.bool_],
                rounds: int) -> tuple[tuple[_Surface, _Surface], NDArray[np.bool_]] | None:
        """Quick fits of both sides of `mask` over points idx, each point then given to the nearer surface,
        `rounds` times; the last halves and their mask (None when a side has too few points at the start)."""
        out = None
        for r in range(rounds + 1):
            if min(mask.sum(), (~mask).sum()) < self.min_points:
                return out
            out = ((self.fit(idx[mask], quick=True), self.fit(idx[~mask], quick=True)), mask)
            if r == rounds:
                break
            x = self.mm[idx]
            new = np.abs(out[0][0].signed(x)) < np.abs(out[0][1].signed(x))
            if np.array_equal(new, mask):
                break
            mask = new
        return out

    def best_merge(self, state: _State, history: list[tuple[int, float, bool]]) -> _State | None:
        """The best merge of two touching parts (one part fitted to both's points) when it lowers the score:
        it undoes a split that an earlier, greedy choice made wrong (None: no merge pays)."""
        near = np.abs(state.distances) < 3.0 * state.sigma
        best = None
        for i in range(len(state.parts)):
            for j in range(i + 1, len(state.parts)):
                # touching: each holds points near the other's surface
                if not (np.any(near[j, state.labels == i]) and np.any(near[i, state.labels == j])):
                    continue
                idx = np.flatnonzero((state.labels == i) | (state.labels == j))
                merged = self.fit(idx)
                keep = [k for k in range(len(state.parts)) if k not in (i, j)]
                d = np.concatenate([state.distances[keep], merged.signed(self.mm)[None]])
                cand = self.state([state.parts[k] for k in keep] + [merged], d)
                history.append((len(cand.parts), cand.cost, cand.cost < state.cost))
                if cand.cost < state.cost and (best is None or cand.cost < best.cost):
                    best = cand
        return best

    def polish(self, state: _State, rounds: int = 3) -> _State:
        """Every point to the part whose surface is nearest, each part refitted to its points (a part left
        with too few points is dropped), while that lowers the score, at most `rounds` times."""
        for _ in range(rounds):
            parts = [self.fit(idx) for idx in (np.flatnonzero(state.labels == k) for k in range(len(state.parts)))
                     if len(idx) >= self.min_points]
            if not parts:
                break
            new = self.state(parts)
            if new.cost >= state.cost:
                break
            state = new
        return state

    def result(self, state: _State, history: tuple[tuple[int, float, bool], ...]) -> MultiSuperquadricFit:
        """The kept decomposition as parts (largest first), labels and the composite object."""
        counts = np.bincount(state.labels, minlength=len(state.parts))
        order = sorted(range(len(state.parts)), key=lambda k: -counts[k])
        rank = np.empty(len(order), dtype=np.int64)
        rank[order] = np.arange(len(order))
        labels = rank[state.labels]
        inlier = state.outlier <= 0.5
        labels[~inlier] = -1
        fits = tuple(state.parts[k].fit for k in order)
        residual = float(np.sqrt(np.mean(state.union[inlier] ** 2))) if inlier.any() else 0.0
        return MultiSuperquadricFit(parts=fits, labels=labels, object=CompositeObject([f.shape for f in fits]),
                                    residual=residual, sigma=state.sigma, criterion=state.cost, history=history)
