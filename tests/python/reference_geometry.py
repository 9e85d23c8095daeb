"""Independent numpy reference geometry for the tests (not the core's code): point-triangle distances
and segment-triangle crossings, brute force."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def point_triangle_distance(p: NDArray[np.float64], tri: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance from each point p (P, 3) to the nearest of the triangles tri (T, 3, 3): (P,)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    # Minimise over the triangle by projecting onto the plane and, outside, onto the three edges.
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    out = np.full(len(p), np.inf)
    for i, q in enumerate(p):
        d_plane = np.einsum("ij,ij->i", q - a, n) / np.sqrt(nn)
        proj = q - (d_plane / np.sqrt(nn))[:, None] * n
        # barycentric inside test
        def side(u: NDArray[np.float64], v: NDArray[np.float64], proj: NDArray[np.float64] = proj,
                 n: NDArray[np.float64] = n) -> NDArray[np.float64]:
            return np.einsum("ij,ij->i", np.cross(v - u, proj - u), n)
        inside = (side(a, b) >= 0) & (side(b, c) >= 0) & (side(c, a) >= 0)
        best = np.where(inside, np.abs(d_plane), np.inf)
        for u, v in ((a, b), (b, c), (c, a)):
            e = v - u
            t = np.clip(np.einsum("ij,ij->i", q - u, e) / np.einsum("ij,ij->i", e, e), 0.0, 1.0)
            best = np.minimum(best, np.linalg.norm(u + t[:, None] * e - q, axis=1))
        out[i] = best.min()
    return out


def segments_cross_triangles(p0: NDArray[np.float64], p1: NDArray[np.float64], tri: NDArray[np.float64]) -> bool:
    """True when any segment p0[i]-p1[i] crosses any triangle (Moller-Trumbore, strict interior)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    e1, e2 = b - a, c - a
    for s, t in zip(p0, p1):
        d = t - s
        h = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, h)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        sv = s - a
        u = inv * np.einsum("ij,ij->i", sv, h)
        q = np.cross(sv, e1)
        v = inv * (q @ d)
        w = inv * np.einsum("ij,ij->i", e2, q)
        hit = ok & (u > 0) & (v > 0) & (u + v < 1) & (w > 0) & (w < 1)
        if np.any(hit):
            return True
    return False
