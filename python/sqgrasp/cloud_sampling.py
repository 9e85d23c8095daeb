"""Point clouds sampled from known superquadrics, for testing and benchmarking superquadric recovery:
surface points spread by area, Gaussian noise (sigma as a fraction of the largest extent), outliers
uniform in the bounding box, and partial views (the points a camera sees from one direction)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import finite_array, integer, real
from .shapes import Superquadric

__all__ = ["SampledCloud", "sample_superquadric"]


@dataclass(frozen=True, eq=False)
class SampledCloud:
    """Points (N, 3, mm), their normals (N, 3; the true surface normal before noise, the unit direction
    from the centre for an outlier) and which points are outliers (N,)."""

    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    outlier: NDArray[np.bool_]


def sample_superquadric(shape: Superquadric, n: int, *, noise: float = 0.0, outliers: float = 0.0,
                        view: Any = None, seed: int = 0, resolution: int = 64) -> SampledCloud:
    """`n` surface points of `shape` (world frame, mm) plus outliers, shuffled.

    Surface points: triangles of shape.mesh(resolution) picked by area, a uniform point in each, moved
    along the ray from the centre onto the exact surface (so they lie on it to rounding, spread nearly
    uniformly by area). `view`: a direction (3,) from the object toward a far camera; only points whose
    outward normal faces it are kept (exactly the visible ones, as a superquadric with e1, e2 <= 2 is
    convex), still `n` of them. `noise`: Gaussian noise of sigma = noise * the largest extent, on every
    coordinate. `outliers`: the fraction of the returned points that are outliers, uniform in the axis-
    aligned bounding box of the (noisy) surface points; N = n / (1 - outliers). Deterministic for `seed`.
    """
    if not isinstance(shape, Superquadric):
        raise TypeError(f"shape must be a sqgrasp.Superquadric, got {type(shape).__name__}")
    n = integer("n", n, low=1, high=100_000_000)
    noise = real("noise", noise, low=0.0, high=1.0)
    outliers = real("outliers", outliers, low=0.0, high=1.0, high_open=True)
    seed = integer("seed", seed, low=0)
    direction = None
    if view is not None:
        direction = finite_array("view", view, shape=(3,))
        norm = float(np.linalg.norm(direction))
        if norm == 0.0:
            raise ValueError("view must be a non-zero direction, got (0, 0, 0)")
        direction = direction / norm
    rng = np.random.default_rng(seed)
    mesh = shape.mesh(integer("resolution", resolution, low=8, high=1024))
    v = np.asarray(mesh.vertices)
    tri = v[np.asarray(mesh.faces)]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    centre = shape.pose[:3, 3]
    chunks: list[NDArray[np.float64]] = []
    normal_chunks: list[NDArray[np.float64]] = []
    have = 0
    for _ in range(1000):  # a partial view keeps about half the points per draw; bounded anyway
        m = max(64, 2 * (n - have) + 16) if direction is not None else n - have
        pick = rng.choice(len(tri), size=m, p=area / area.sum())
        u, w = rng.random(m), rng.random(m)
        flip = u + w > 1.0
        u[flip], w[flip] = 1.0 - u[flip], 1.0 - w[flip]
        t = tri[pick]
        p = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + w[:, None] * (t[:, 2] - t[:, 0])
        d = p - centre
        d[~np.any(d != 0.0, axis=1)] = (1.0, 0.0, 0.0)
        p = shape.ray_point(d)
        nrm = shape.normal(*shape.angles(p))
        if direction is not None:
            keep = nrm @ direction > 0.0
            p, nrm = p[keep], nrm[keep]
        take = min(len(p), n - have)
        chunks.append(p[:take])
        normal_chunks.append(nrm[:take])
        have += take
        if have >= n:
            break
    pts = np.concatenate(chunks)
    nrms = np.concatenate(normal_chunks)
    if noise > 0.0:
        pts = pts + rng.normal(0.0, noise * shape.extent, size=pts.shape)
    k = int(round(outliers / (1.0 - outliers) * n))
    if k > 0:
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        out = lo + (hi - lo) * rng.random((k, 3))
        d = out - centre
        d /= np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
        pts = np.concatenate([pts, out])
        nrms = np.concatenate([nrms, d])
    mask = np.zeros(len(pts), dtype=bool)
    mask[n:] = True
    order = rng.permutation(len(pts))
    return SampledCloud(points=pts[order], normals=nrms[order], outlier=mask[order])
