"""Point clouds sampled from known superquadrics and composites of them (their union's outer surface), for
testing and benchmarking superquadric recovery: surface points spread by area, Gaussian noise (sigma as a
fraction of the largest extent), outliers uniform in the bounding box, and partial views (the points a
camera sees from one direction)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import finite_array, integer, real
from .mesh import Mesh, area_weighted_points
from .shapes import Superquadric

__all__ = ["SampledCloud", "sample_composite", "sample_superquadric"]


@dataclass(frozen=True, eq=False)
class SampledCloud:
    """Points (N, 3, mm), their normals (N, 3; the true surface normal before noise, the unit direction
    from the centre for an outlier), which points are outliers (N,) and, for a composite, which part."""

    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    outlier: NDArray[np.bool_]
    part: NDArray[np.int64] | None = None
    """(N,) for a composite: the part each point was drawn on (-1 for an outlier); None for one superquadric."""


def sample_superquadric(shape: Superquadric, n: int, *, noise: float = 0.0, outliers: float = 0.0,
                        view: Any = None, seed: int = 0, resolution: int = 64) -> SampledCloud:
    """`n` surface points of `shape` (world frame, mm) plus outliers, shuffled.

    Surface points: triangles of shape.mesh(resolution) picked by area, a uniform point in each, moved
    along the ray from the centre onto the exact surface (so they lie on it to rounding, spread nearly
    uniformly by area; a deformed shape's move is along its deformed radius, `Superquadric.project`).
    `view`: a direction (3,) from the object toward a far camera; only points whose outward normal faces it
    are kept (exactly the visible ones, as a superquadric with e1, e2 <= 2 is convex; a bent one is not, and
    may hide some of them), still `n` of them. `noise`: Gaussian noise of sigma = noise * the largest extent, on every
    coordinate. `outliers`: the fraction of the returned points that are outliers, uniform in the axis-
    aligned bounding box of the (noisy) surface points; N = n / (1 - outliers). Deterministic for `seed`.
    """
    if not isinstance(shape, Superquadric):
        raise TypeError(f"shape must be a sqgrasp.Superquadric, got {type(shape).__name__}")
    n, noise, outliers, direction, resolution, rng = _checked(n, noise, outliers, view, seed, resolution)
    draw = _SurfaceDraw(shape, resolution)
    chunks: list[NDArray[np.float64]] = []
    normal_chunks: list[NDArray[np.float64]] = []
    have = 0
    for _ in range(1000):  # a partial view keeps about half the points per draw; bounded anyway
        m = max(64, 2 * (n - have) + 16) if direction is not None else n - have
        p, nrm = draw(rng, m)
        if direction is not None:
            keep = nrm @ direction > 0.0
            p, nrm = p[keep], nrm[keep]
        take = min(len(p), n - have)
        chunks.append(p[:take])
        normal_chunks.append(nrm[:take])
        have += take
        if have >= n:
            break
    return _finish(np.concatenate(chunks), np.concatenate(normal_chunks), None, n, noise * shape.extent,
                   outliers, shape.pose[:3, 3], rng)


def _checked(n: Any, noise: Any, outliers: Any, view: Any, seed: Any,
             resolution: Any) -> tuple[int, float, float, NDArray[np.float64] | None, int, np.random.Generator]:
    """The samplers' common arguments checked by name: n, noise, outliers, the view direction, the mesh
    resolution, and the generator of `seed`."""
    n = integer("n", n, low=1, high=100_000_000)
    noise = real("noise", noise, low=0.0, high=1.0)
    outliers = real("outliers", outliers, low=0.0, high=1.0, high_open=True)
    seed = integer("seed", seed, low=0)
    direction = _direction(view)
    resolution = integer("resolution", resolution, low=8, high=1024)
    return n, noise, outliers, direction, resolution, np.random.default_rng(seed)


def _direction(view: Any) -> NDArray[np.float64] | None:
    """The unit camera direction of `view` (None: no view)."""
    if view is None:
        return None
    direction = finite_array("view", view, shape=(3,))
    norm = float(np.linalg.norm(direction))
    if norm == 0.0:
        raise ValueError("view must be a non-zero direction, got (0, 0, 0)")
    return direction / norm


def sample_composite(obj: Any, n: int, *, noise: float = 0.0, outliers: float = 0.0, view: Any = None,
                     seed: int = 0, resolution: int = 64) -> SampledCloud:
    """`n` points on the outer surface of a sqgrasp.composite.CompositeObject (world frame, mm) plus
    outliers, shuffled; `part` says which part each point lies on.

    Points are drawn on every part as `sample_superquadric` draws them (parts picked by their whole area)
    and those inside another part (composite.outside_others) dropped, so they spread by area over the union's outer
    surface. `view`: only points a far camera in that direction sees: the outward normal faces it and the
    ray toward it enters no part (marched at 1/512 of the union's extent, so a sliver thinner than that
    may be seen through). `noise` (sigma = noise * the union's largest extent) and `outliers` as in
    `sample_superquadric`. Deterministic for `seed`.
    """
    from .composite import CompositeObject, outside_others

    if not isinstance(obj, CompositeObject):
        raise TypeError(f"obj must be a sqgrasp.composite.CompositeObject, got {type(obj).__name__}")
    n, noise, outliers, direction, resolution, rng = _checked(n, noise, outliers, view, seed, resolution)
    parts = obj.parts
    draws = [_SurfaceDraw(p, resolution) for p in parts]
    share = np.array([d.area.sum() for d in draws])
    chunks: list[NDArray[np.float64]] = []
    normal_chunks: list[NDArray[np.float64]] = []
    part_chunks: list[NDArray[np.int64]] = []
    have = 0
    for _ in range(1000):  # hidden and unseen points are dropped, so several draws; bounded anyway
        m = 2 * (n - have) + 64
        counts = rng.multinomial(m, share / share.sum())
        round_p, round_n, round_k = [], [], []
        for k, (draw, c) in enumerate(zip(draws, counts)):
            if c == 0:
                continue
            p, nrm = draw(rng, int(c))
            keep = outside_others(parts, k, p)
            if direction is not None:
                keep &= nrm @ direction > 0.0
                keep[keep] = ~_occluded(parts, p[keep], direction, obj.mesh(25))
            round_p.append(p[keep])
            round_n.append(nrm[keep])
            round_k.append(np.full(int(keep.sum()), k, dtype=np.int64))
        # a random subset of the round, so no part is favoured by coming first when the round overfills
        pick = rng.permutation(sum(len(p) for p in round_p))[:n - have]
        chunks.append(np.concatenate(round_p)[pick])
        normal_chunks.append(np.concatenate(round_n)[pick])
        part_chunks.append(np.concatenate(round_k)[pick])
        have += len(pick)
        if have >= n:
            break
    if have < n:  # bounded draws: only a view that sees almost nothing ends here
        seen = "the object" if direction is None else f"view = {direction.tolist()!r}"
        raise ValueError(f"{seen} leaves too little outer surface to draw n = {n} points from")
    centre = obj.center_of_mass(25)
    return _finish(np.concatenate(chunks), np.concatenate(normal_chunks), np.concatenate(part_chunks), n,
                   noise * obj.extent, outliers, centre, rng)


def _occluded(parts: Any, points: NDArray[np.float64], direction: NDArray[np.float64],
              mesh: Mesh) -> NDArray[np.bool_]:
    """True where the ray from a point toward the camera passes inside a part: checked at steps of 1/512 of
    the union's extent until it leaves the union's bounding box (slightly enlarged)."""
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    step = float((hi - lo).max()) / 512.0
    lo, hi = lo - 2 * step, hi + 2 * step
    hidden = np.zeros(len(points), dtype=bool)
    active = np.arange(len(points))
    t = 0.0
    while len(active):
        t += step
        q = points[active] + t * direction
        inside = np.zeros(len(q), dtype=bool)
        for part in parts:
            inside |= part.inside_outside(q) < 1.0
        hidden[active[inside]] = True
        active = active[~inside & np.all((q >= lo) & (q <= hi), axis=1)]
    return hidden


class _SurfaceDraw:
    """Points spread by area on a superquadric's exact surface: a triangle of its mesh picked by area, a
    uniform point in it, moved along the ray from the centre onto the surface (a deformed shape's along its
    deformed radius); with the outward normals."""

    def __init__(self, shape: Superquadric, resolution: int) -> None:
        mesh = shape.mesh(resolution)
        self.shape = shape
        self.tri = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
        t = self.tri
        self.area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
        self.centre = shape.pose[:3, 3]

    def __call__(self, rng: np.random.Generator, m: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        p, _ = area_weighted_points(self.tri, self.area, m, rng)
        if self.shape.deformed:  # along the deformed radius (a bent surface need not cross a ray from the centre once)
            p = self.shape.project(p)
        else:
            d = p - self.centre
            d[~np.any(d != 0.0, axis=1)] = (1.0, 0.0, 0.0)
            p = self.shape.ray_point(d)
        return p, self.shape.normal(*self.shape.angles(p))


def _finish(pts: NDArray[np.float64], nrms: NDArray[np.float64], part: NDArray[np.int64] | None, n: int,
            sigma: float, outliers: float, centre: NDArray[np.float64], rng: np.random.Generator) -> SampledCloud:
    """Noise (sigma mm on every coordinate), outliers uniform in the bounding box (normals: the direction
    from `centre`; part -1), then the points shuffled."""
    if sigma > 0.0:
        pts = pts + rng.normal(0.0, sigma, size=pts.shape)
    k = int(round(outliers / (1.0 - outliers) * n))
    if k > 0:
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        out = lo + (hi - lo) * rng.random((k, 3))
        d = out - centre
        d /= np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
        pts = np.concatenate([pts, out])
        nrms = np.concatenate([nrms, d])
        if part is not None:
            part = np.concatenate([part, np.full(k, -1, dtype=np.int64)])
    mask = np.zeros(len(pts), dtype=bool)
    mask[n:] = True
    order = rng.permutation(len(pts))
    return SampledCloud(points=pts[order], normals=nrms[order], outlier=mask[order],
                        part=None if part is None else part[order])
