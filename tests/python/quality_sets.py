"""Wrench-set generators and the independent qhull reference shared by the quality tests.

Grasp-like sets: contacts on random superellipsoids (smooth, convex), normals into the object, torque
scale R = the length of the semi-axes vector (>= the largest radius), centre at the origin. Adversarial
kinds reproduce what real grasps do: near-duplicate contacts, two contacts on one flat face (same
normal, as GraspIt!'s contact sets have), coplanar contacts, antipodal pairs, frictionless and
nearly frictionless contacts, mu = 1.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from sqgrasp import Superquadric, quality

ORACLE = Path(__file__).resolve().parents[2] / "python" / "sqgrasp" / "data" / "graspit_oracle"  # PROVENANCE.md there

KINDS = ("random", "near_duplicate", "same_normal", "coplanar", "antipodal", "frictionless", "tiny_mu", "mu_one")


def _surface(rng: np.random.Generator, k: int) -> tuple[NDArray[Any], NDArray[Any], float]:
    sq = Superquadric(rng.uniform(0.2, 1.8), rng.uniform(0.2, 1.8), a=rng.uniform(0.5, 1.0, 3))
    eta = rng.uniform(-np.pi / 2, np.pi / 2, k)
    omega = rng.uniform(-np.pi, np.pi, k)
    return sq.surface_point(eta, omega), -sq.normal(eta, omega), float(np.linalg.norm(sq.semi_axes))


def grasp_set(rng: np.random.Generator, kind: str = "random",
              contacts: int | None = None) -> tuple[NDArray[Any], NDArray[Any], NDArray[Any], float]:
    """(points, normals into the object, mu per contact, torque scale R) of one grasp-like set."""
    k = int(rng.integers(2, 9)) if contacts is None else contacts
    mu = rng.uniform(0.2, 1.0, k)
    if kind == "coplanar":
        # every contact on the equator of a z-symmetric superellipsoid: positions and normals in z = 0
        sq = Superquadric(rng.uniform(0.2, 1.8), rng.uniform(0.2, 1.8), a=rng.uniform(0.5, 1.0, 3))
        omega = rng.uniform(-np.pi, np.pi, k)
        p, n = sq.surface_point(np.zeros(k), omega), -sq.normal(np.zeros(k), omega)
        return p, n, mu, float(np.linalg.norm(sq.semi_axes))
    if kind == "antipodal":
        # pairs of opposite contacts on a sphere (each pair's wrenches span only 5-D), maybe plus others
        pairs = max(1, k // 2)
        u = rng.normal(size=(pairs, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        p = np.concatenate([90 * u, -90 * u])
        n = np.concatenate([-u, u])
        extra = k - 2 * pairs
        if extra:
            pe, ne, _ = _surface(rng, extra)
            p, n = np.concatenate([p, pe]), np.concatenate([n, ne])
        return p, n, rng.uniform(0.2, 1.0, len(p)), 90.0 * np.sqrt(3)
    p, n, r = _surface(rng, k)
    if kind == "near_duplicate":
        i = int(rng.integers(k))
        scale = 10.0 ** rng.uniform(-9, -4)
        p = np.concatenate([p, p[i:i + 1] + rng.normal(size=(1, 3)) * scale * r])
        n2 = n[i] + rng.normal(size=3) * scale * rng.integers(0, 2)
        n = np.concatenate([n, (n2 / np.linalg.norm(n2))[None]])
        mu = np.concatenate([mu, mu[i:i + 1]])
    elif kind == "same_normal":
        # a second contact on the same flat patch: same normal and mu, moved in the tangent plane
        i = int(rng.integers(k))
        t = np.cross(n[i], rng.normal(size=3))
        t *= rng.uniform(1.0, 20.0) / np.linalg.norm(t)
        p = np.concatenate([p, p[i:i + 1] + t])
        n = np.concatenate([n, n[i:i + 1]])
        mu = np.concatenate([mu, mu[i:i + 1]])
    elif kind == "frictionless":
        mu = np.zeros(k) if rng.uniform() < 0.5 else np.where(rng.uniform(size=k) < 0.5, 0.0, mu)
        if rng.uniform() < 0.5:  # enough frictionless contacts to possibly close
            p2, n2, _ = _surface(rng, 7)
            p, n, mu = np.concatenate([p, p2]), np.concatenate([n, n2]), np.concatenate([mu, np.zeros(7)])
    elif kind == "tiny_mu":
        mu = np.full(k, 1e-6)
    elif kind == "mu_one":
        mu = np.ones(k)
    return p, n, mu, r


def random_wrench_sets(count: int, seed: int, kinds: tuple[str, ...] = KINDS) -> list[NDArray[np.float64]]:
    """`count` wrench arrays cycling through `kinds`."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        p, n, mu, r = grasp_set(rng, kinds[i % len(kinds)])
        out.append(quality.wrenches(p, n, mu, torque_scale=r))
    return out


def qhull_quality(w: NDArray[np.float64]) -> tuple[float, float]:
    """(epsilon, volume) from scipy's qhull, independently of sqgrasp: epsilon = max(0, min over facets
    of -offset). Precision errors (QH6271 and the like) are retried with "Qt" and "QJ" rather than
    taken as 0; only a set that is genuinely lower-dimensional (numerical rank < 6) counts as 0."""
    if len(w) < 7 or np.linalg.matrix_rank(w[1:] - w[0], tol=1e-10 * np.abs(w).max()) < 6:
        return 0.0, 0.0
    last: Exception | None = None
    for options in (None, "Qt", "QJ"):
        try:
            hull = ConvexHull(w) if options is None else ConvexHull(w, qhull_options=options)
        except QhullError as exc:
            last = exc
            continue
        return max(0.0, float(np.min(-hull.equations[:, -1]))), float(hull.volume)
    raise AssertionError(f"qhull failed with every option set: {last}")


def oracle_grasps() -> list[dict[str, Any]]:
    """GraspIt!'s grasps (grasps.csv rows) with their contacts (points, normals, mu arrays)."""
    with open(ORACLE / "grasps.csv", newline="") as f:
        grasps = {int(r["grasp_id"]): dict(r) for r in csv.DictReader(f)}
    contacts: dict[int, list[dict[str, str]]] = {g: [] for g in grasps}
    with open(ORACLE / "contacts.csv", newline="") as f:
        for r in csv.DictReader(f):
            contacts[int(r["grasp_id"])].append(r)
    out = []
    for gid, g in sorted(grasps.items()):
        cs = contacts[gid]
        out.append({
            "grasp_id": gid,
            "points": np.array([[float(c["obj_x"]), float(c["obj_y"]), float(c["obj_z"])] for c in cs]).reshape(-1, 3),
            "normals": np.array([[float(c["obj_nx"]), float(c["obj_ny"]), float(c["obj_nz"])] for c in cs]).reshape(-1, 3),
            "mu": np.array([float(c["cof"]) for c in cs]),
            "R": float(g["obj_max_radius"]),
            "epsilon": float(g["epsilon"]),
            "epsilon_raw": float(g["epsilon_raw"]),
        })
    return out
