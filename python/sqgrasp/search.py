"""Grasp search in the simulator: the best grasp of an object for a budget of simulations (issue 18).

`search_grasps(tester, budget=200, seed=0, seeds=None)` optimises a grasp's surface point, roll and spread
against the simulated quality (the Ferrari-Canny epsilon the tester computes) on the tester's own object.

Method: the cross-entropy method with a mixture proposal (a kernel over the elites, as Botev and Kroese's
CEM for multi-modal objectives) and a share of every generation drawn afresh (continuous restarts). Why:
the objective is noisy and discontinuous (a grasp is force closure or not, a finger touches a link or the
next one), most of the surface gives 0, and good grasps sit in several separated places. A rank-based
method needs no gradient and ignores the scale of epsilon; one Gaussian (plain CEM, CMA-ES) would average
two good places into the object's inside, where the mixture keeps each elite's place. Each generation is
one `test_many` batch on all threads.

The surface parametrisation: a dense, seeded pool of surface points with their outward normals (the exact
surface of a superquadric, area-uniform faces of a mesh). A child is an elite moved by Gaussian steps in
space (then snapped to the nearest pool point, which gives its normal), in roll (wrapped to [0, 2pi)) and
in spread (reflected into [0, pi/2]); step sizes shrink geometrically with the budget spent, from 12 % to
1.5 % of the object's largest extent in space, 0.8 to 0.1 rad in roll, 0.35 to 0.05 rad in spread.

Seeds (a learned prior's grasps) are simulated first and give way to the search: they count against the
budget, the search proper is the unseeded search cut short by their number, and a seed is a parent only
while it is the best grasp found (SEED_SHARE), so a wrong prior costs the search's last len(seeds)
simulations and nothing else.

A screen (a prior's predicted quality, e.g. sqgrasp.geometry_prior's) can choose where the simulations go:
each generation after the first is then drawn `screen_factor` times over and its best-predicted children
and fresh draws are simulated (`search_grasps(..., screen=...)`; sqgrasp.plan screens with the geometry
prior on meshes).

Guarantees: deterministic for a seed and the same for any thread count (the tester's batches are; the
search is serial numpy on a stable random stream); exactly `budget` simulations (seeds included); the
returned grasp is the best simulated, so never worse than the best seed; `history[i]` is the best quality
after i + 1 simulations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._rng import stable_rng
from ._validate import finite_array, integer, real

__all__ = ["GraspCandidates", "SearchResult", "SurfacePool", "random_grasps", "search_grasps", "surface_pool"]

TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi
MAX_BUDGET = 10_000_000
_STEPS = {"position": (0.12, 0.015), "roll": (0.8, 0.1), "spread": (0.35, 0.05)}
"""Step sizes (standard deviations) at the start and the end of a search: position as a share of the
object's largest extent, roll and spread in rad (measured on the paper's three test shapes)."""
SEED_SHARE = 1.0
"""A seed is a parent only while its simulated quality is at least this share of the best found so far: 1,
only while it is the best grasp found (measured at 200 simulations, 6 seeds, on bunny, cube, duck_vhacd and
(1.3, 0.2): equal or better than 0.5 on each, e.g. bunny 0.332 against 0.322, search alone 0.342)."""


@dataclass(frozen=True, eq=False)
class GraspCandidates:
    """N grasps as arrays: surface points (N, 3) mm, unit outward normals (N, 3) (approach = -normal),
    rolls and spreads (N,) rad; `quality` (N,) when simulated."""

    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    rolls: NDArray[np.float64]
    spreads: NDArray[np.float64]
    quality: NDArray[np.float64] | None = None

    def __len__(self) -> int:
        return len(self.points)

    @staticmethod
    def of(value: Any, name: str = "seeds") -> GraspCandidates:
        """Grasps from a GraspCandidates, a sqgrasp.GraspSet (points, normals, roll, spread) or a tuple
        (points, normals, rolls, spreads); checked: finite, shapes agree, unit normals."""
        if isinstance(value, GraspCandidates):
            parts = (value.points, value.normals, value.rolls, value.spreads)
        elif all(hasattr(value, a) for a in ("points", "normals", "roll", "spread")):
            parts = (value.points, value.normals, value.roll, value.spread)
        elif isinstance(value, (tuple, list)) and len(value) == 4:
            parts = tuple(value)
        else:
            raise TypeError(f"{name} must be a GraspCandidates, a GraspSet or a tuple (points, normals, rolls, "
                            f"spreads), got {type(value).__name__}")
        p = finite_array(f"{name} points", parts[0], shape=(None, 3))
        n = finite_array(f"{name} normals", parts[1], shape=(len(p), 3))
        r = finite_array(f"{name} rolls", parts[2], shape=(len(p),))
        s = finite_array(f"{name} spreads", parts[3], shape=(len(p),))
        if len(p):
            norms = np.linalg.norm(n, axis=1)
            if np.any(np.abs(norms - 1.0) > 1e-6):
                i = int(np.argmax(np.abs(norms - 1.0)))
                raise ValueError(f"{name} normals must be unit vectors, got |normals[{i}]| = {norms[i]:g}")
            if np.any(np.abs(s) > math.pi):
                i = int(np.argmax(np.abs(s)))
                raise ValueError(f"{name} spreads[{i}] = {s[i]!r} is out of range: allowed -pi <= spread <= pi")
        return GraspCandidates(p, n, r, s)

    def __getitem__(self, rows: slice) -> GraspCandidates:
        """The grasps of `rows` (a slice; qualities kept when simulated)."""
        if not isinstance(rows, slice):
            raise TypeError(f"rows must be a slice, got {type(rows).__name__}")
        q = None if self.quality is None else self.quality[rows]
        return GraspCandidates(self.points[rows], self.normals[rows], self.rolls[rows], self.spreads[rows], q)

    def concat(self, other: GraspCandidates) -> GraspCandidates:
        """These grasps, then `other`'s (qualities dropped)."""
        return GraspCandidates(np.concatenate([self.points, other.points]), np.concatenate([self.normals, other.normals]),
                               np.concatenate([self.rolls, other.rolls]), np.concatenate([self.spreads, other.spreads]))


@dataclass(frozen=True, eq=False)
class SurfacePool:
    """A dense set of surface points (K, 3) mm with unit outward normals (K, 3) and the object's largest
    extent (mm): the search's surface parametrisation (a point in space means the nearest pool point)."""

    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    extent: float

    def __post_init__(self) -> None:
        from scipy.spatial import cKDTree

        object.__setattr__(self, "_tree", cKDTree(self.points))

    def snap(self, x: NDArray[np.float64]) -> NDArray[np.intp]:
        """Index of the pool point nearest to each row of x (M, 3)."""
        return np.asarray(self._tree.query(x)[1], dtype=np.intp)  # type: ignore[attr-defined]


def surface_pool(tester: Any, size: int = 8192, seed: int = 0) -> SurfacePool:
    """The pool of `tester`'s object: `size` points on the exact surface of a Superquadric (area-spread,
    exact normals); from the object's own sample_surface where it has one (a MeshObject: area-uniform on
    its faces, face normals; a CompositeObject: its union's outer surface, so no grasp starts on a part's
    face inside another part); else area-uniform on the faces of the tester's mesh."""
    from .objects import MeshObject
    from .shapes import Superquadric

    size = integer("size", size, low=1, high=10_000_000)
    obj = getattr(tester, "object", None)
    if isinstance(obj, Superquadric):
        from .cloud_sampling import sample_superquadric

        cloud = sample_superquadric(obj, size, seed=seed)
        points, normals = cloud.points, cloud.normals
        normals = normals / np.linalg.norm(normals, axis=1)[:, None]
    elif obj is not None and callable(getattr(obj, "sample_surface", None)):
        points, normals = obj.sample_surface(size, seed=seed)  # a MeshObject's faces, a composite's outer surface
    else:
        points, normals = MeshObject(tester.mesh).sample_surface(size, seed=seed)
    extent = float(np.max(np.ptp(np.asarray(tester.mesh.vertices), axis=0)))
    return SurfacePool(np.ascontiguousarray(points), np.ascontiguousarray(normals), extent)


@dataclass(frozen=True, eq=False)
class SearchResult:
    """search_grasps's answer: the best simulated grasp (point, normal, roll, spread, quality, status name),
    `simulations` spent (exactly the budget), `history` (budget,) the best quality after each simulation,
    `generations` (each one test_many batch; sizes in `generation_sizes`), `best_seed_quality` (the best of
    the given seeds, None without seeds) and every simulated grasp in `evaluated` (with qualities)."""

    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    roll: float
    spread: float
    quality: float
    status: str
    simulations: int
    history: NDArray[np.float64]
    generations: int
    generation_sizes: tuple[int, ...]
    best_seed_quality: float | None
    evaluated: GraspCandidates
    method: str

    def quality_at(self, simulations: int) -> float:
        """The best quality found within the first `simulations` simulations."""
        k = integer("simulations", simulations, low=1, high=self.simulations)
        return float(self.history[k - 1])


def _budget(budget: Any) -> int:
    return integer("budget", budget, low=1, high=MAX_BUDGET)


def _simulate(tester: Any, g: GraspCandidates, threads: int | None) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
    batch = tester.test_many(g.points, g.normals, g.rolls, g.spreads, threads=threads)
    return np.asarray(batch.quality, dtype=np.float64), np.asarray(batch.status, dtype=np.int32)


def _uniform(pool: SurfacePool, rng: np.random.Generator, n: int) -> GraspCandidates:
    idx = rng.integers(0, len(pool.points), n)
    return GraspCandidates(pool.points[idx], pool.normals[idx], rng.uniform(0.0, TWO_PI, n), rng.uniform(0.0, HALF_PI, n))


def _reflect_spread(s: NDArray[np.float64]) -> NDArray[np.float64]:
    # a step past either end comes back in (reflection keeps the proposal's density smooth at the ends)
    s = np.remainder(s, math.pi)
    return np.where(s > HALF_PI, math.pi - s, s)


def _result(all_g: GraspCandidates, quality: NDArray[np.float64], status: NDArray[np.int32], sizes: list[int],
            best_seed: float | None, method: str) -> SearchResult:
    from .tester import STATUS_NAMES

    best = int(np.argmax(quality))  # the first of equal bests: the earliest simulated
    ev = GraspCandidates(all_g.points, all_g.normals, np.remainder(all_g.rolls, TWO_PI), all_g.spreads, quality)
    return SearchResult(all_g.points[best].copy(), all_g.normals[best].copy(), float(ev.rolls[best]),
                        float(all_g.spreads[best]), float(quality[best]), STATUS_NAMES[int(status[best])],
                        len(quality), np.maximum.accumulate(quality), len(sizes), tuple(sizes), best_seed, ev, method)


def random_grasps(tester: Any, budget: int = 200, seed: int = 0, *, threads: int | None = None,
                  pool: SurfacePool | None = None, batch: int = 400) -> SearchResult:
    """The baseline: `budget` grasps uniform on the surface (a uniform pool point, roll in [0, 2pi),
    spread in [0, pi/2]), simulated in batches of `batch`; a budget's grasps are a prefix of a larger
    budget's (the same stream), so `history` reads every smaller budget off one run."""
    budget = _budget(budget)
    seed = integer("seed", seed, low=0)
    batch = integer("batch", batch, low=1)
    pool = surface_pool(tester, seed=seed) if pool is None else pool
    rng = stable_rng(seed, "sqgrasp.search.random")
    g = _uniform(pool, rng, budget)
    quality = np.empty(budget)
    status = np.empty(budget, dtype=np.int32)
    sizes = []
    for lo in range(0, budget, batch):
        hi = min(budget, lo + batch)
        part = GraspCandidates(g.points[lo:hi], g.normals[lo:hi], g.rolls[lo:hi], g.spreads[lo:hi])
        quality[lo:hi], status[lo:hi] = _simulate(tester, part, threads)
        sizes.append(hi - lo)
    return _result(g, quality, status, sizes, None, "random")


def default_population(budget: int) -> int:
    """Grasps per generation for a budget: about budget / 12, within 8..32 (small budgets still get a few
    generations, large ones keep batches big enough for the threads). Measured at 200 simulations on the
    paper's three test shapes, 12 seeds: 16 a generation reached 0.965 of the 10,000-random optimum on
    average, 8, 12, 24 and 32 between 0.92 and 0.95."""
    return int(min(32, max(8, budget // 12)))


def _screened(screen: Any, g: GraspCandidates, keep: int) -> GraspCandidates:
    """The `keep` grasps of `g` the screen predicts best (ties to the earlier drawn)."""
    if keep == 0 or len(g) <= keep:
        return g[:keep]
    predicted = np.asarray(screen(g), dtype=np.float64)
    if predicted.shape != (len(g),):
        raise ValueError(f"screen returned shape {predicted.shape} for {len(g)} grasps: allowed ({len(g)},)")
    top = np.sort(np.argsort(-predicted, kind="stable")[:keep])
    return GraspCandidates(g.points[top], g.normals[top], g.rolls[top], g.spreads[top])


def search_grasps(tester: Any, budget: int = 200, seed: int = 0, seeds: Any = None, *, threads: int | None = None,
                  population: int | None = None, elite_fraction: float = 0.25, explore: float = 0.125,
                  pool: SurfacePool | None = None, screen: Any = None, screen_factor: int = 4) -> SearchResult:
    """The best grasp on `tester`'s object for `budget` simulations (see the module docstring for the method).

    `seeds` (a GraspCandidates, a GraspSet or (points, normals, rolls, spreads)) are simulated first, as
    given, and count against the budget (more seeds than the budget is an error); the first generation is
    the seeds and a full population uniform on the surface (as far as the budget goes). The search proper
    is the unseeded search of `budget`, cut short by the seeds' simulations. `population` grasps per
    generation (None: default_population(budget)), the best `elite_fraction` of all grasps simulated so far
    with quality > 0 are the parents -- a seed only while its quality is at least SEED_SHARE of the best so
    far (1: while it is the best found), so weaker seeds get no weight and the search's grasps are then
    exactly the first budget - len(seeds) of search_grasps(budget)'s -- and a share `explore` of every later
    generation is drawn uniformly afresh (all of it while no grasp has quality > 0). `pool` is the surface
    parametrisation (None: surface_pool(tester, seed=seed)).

    `screen` (None, or a callable taking a GraspCandidates and returning a predicted quality per grasp, as
    sqgrasp.geometry_prior.GeometryPrior.screen does) filters every generation after the first: its
    children and its fresh draws are each drawn `screen_factor` times over and the best-predicted kept. The
    simulations spent are the same; the screen only chooses which grasps they go to.
    """
    budget = _budget(budget)
    seed = integer("seed", seed, low=0)
    pop = 0 if population is None else integer("population", population, low=2, high=MAX_BUDGET)
    elite_fraction = real("elite_fraction", elite_fraction, low=0.0, high=1.0, low_open=True)
    explore = real("explore", explore, low=0.0, high=1.0)
    if threads is not None:
        threads = integer("threads", threads, low=1, high=1024)
    if screen is not None and not callable(screen):
        raise TypeError(f"screen must be None or a callable GraspCandidates -> predicted qualities, got "
                        f"{type(screen).__name__}")
    factor = 1 if screen is None else integer("screen_factor", screen_factor, low=1, high=1000)
    seed_g = None if seeds is None else GraspCandidates.of(seeds)
    if seed_g is not None and len(seed_g) > budget:
        raise ValueError(f"seeds holds {len(seed_g)} grasps, more than budget = {budget}: each seed is one "
                         "simulation of the budget (allowed len(seeds) <= budget)")
    pool = surface_pool(tester, seed=seed) if pool is None else pool
    rng = stable_rng(seed, "sqgrasp.search.cem")
    # seeds come on top of a full uniform first generation: a prior that is wrong somewhere must not take
    # the search's first look at the whole surface away. The search proper (its population, step schedule
    # and random stream) is the search of the whole budget, as if the seeds were not there, cut short by
    # the seeds' simulations; a seed becomes a parent only by its simulated quality (while it is the best
    # found: SEED_SHARE). A wrong prior then leaves the search's grasps exactly the first budget - len(seeds) of
    # search_grasps(budget)'s: it costs the last len(seeds) simulations of the search, nothing more.
    n_seeds = 0 if seed_g is None else len(seed_g)
    if population is None:
        pop = default_population(budget)
    gen = _uniform(pool, rng, min(budget, pop))[:budget - n_seeds]
    if seed_g is not None:
        gen = seed_g.concat(gen)
    all_g = gen
    quality, status = _simulate(tester, gen, threads)
    sizes = [len(gen)]
    best_seed = None if seed_g is None or len(seed_g) == 0 else float(quality[:len(seed_g)].max())
    ext = pool.extent
    while len(quality) < budget:
        done = len(quality) - n_seeds  # the search's own simulations so far
        n = min(pop, budget - done)  # drawn as the unseeded search would, then cut to what the budget leaves
        t = done / budget  # the share spent sets the step sizes
        sig_p, sig_r, sig_s = (a * (b / a) ** t for a, b in (_STEPS["position"], _STEPS["roll"], _STEPS["spread"]))
        sig_p *= ext
        good = np.flatnonzero(quality > 0.0)
        if n_seeds:
            # a seed competes on its simulated quality only: below the best found it gets no weight
            # (a rank among few positive grasps would otherwise give a poor seed a full elite's share)
            best = float(quality.max())
            good = good[(good >= n_seeds) | (quality[good] >= SEED_SHARE * best)]
        n_fresh = n if len(good) == 0 else int(round(explore * n))
        # ranks, ties to the earlier grasp, so the order (and the result) is a function of the seed alone
        order = good[np.lexsort((good, -quality[good]))]
        elites = order[:max(1, int(math.ceil(elite_fraction * min(done, pop))))]
        n_child = n - n_fresh
        m_child = n_child * factor  # drawn; a screen keeps the best-predicted n_child (factor 1: all)
        w = np.log(len(elites) + 1.0) - np.log(np.arange(1, len(elites) + 1))  # CMA-style rank weights
        parent = elites[rng.choice(len(elites), size=m_child, p=w / w.sum())] if m_child else elites[:0]
        moved = all_g.points[parent] + rng.normal(0.0, sig_p, (m_child, 3))
        snap = pool.snap(moved)
        child = GraspCandidates(pool.points[snap], pool.normals[snap],
                                np.remainder(all_g.rolls[parent] + rng.normal(0.0, sig_r, m_child), TWO_PI),
                                _reflect_spread(all_g.spreads[parent] + rng.normal(0.0, sig_s, m_child)))
        fresh = _uniform(pool, rng, n_fresh * factor)
        if screen is not None:
            child, fresh = _screened(screen, child, n_child), _screened(screen, fresh, n_fresh)
        gen = child.concat(fresh)[:budget - len(quality)]
        q, s = _simulate(tester, gen, threads)
        all_g = all_g.concat(gen)
        quality, status = np.concatenate([quality, q]), np.concatenate([status, s])
        sizes.append(len(gen))
    return _result(all_g, quality, status, sizes, best_seed, "cem-mixture")
