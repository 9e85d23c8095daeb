"""The paper's 9-D feature vector (Table I) and its inverse.

`X = [e1, e2, Ux, Uy, Uz, cos roll, sin roll, cos spread, sin spread]`, U the unit vector from the object
centre to the grasp's surface point. Columns 0-1 are the shape part X^a of eq. (11), columns 2-8 the grasp
part X^b. The inverse maps U back to the surface point along that ray (Superquadric.ray_point), then to
(eta, omega) (Superquadric.angles) and the outward normal, and the angles back with atan2.

Layouts are versioned per object family: an object names its `feature_layout` (sqgrasp.objects), the
names of each layout's columns are in FEATURE_LAYOUTS, and `object_features(obj, ...)` dispatches to the
object's family. The paper's layout, `sqgrasp.table1.v1`, is the superquadric family's (equal semi-axes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import finite_array, real
from .shapes import Superquadric

__all__ = ["FEATURE_LAYOUT", "FEATURE_LAYOUTS", "FEATURE_NAMES", "GRASP_SLICE", "SHAPE_SLICE", "GraspParameters",
           "features_from_angles", "grasp_features", "grasp_from_features", "object_features"]

FEATURE_NAMES: tuple[str, ...] = ("e1", "e2", "Ux", "Uy", "Uz", "cos_roll", "sin_roll", "cos_spread", "sin_spread")
"""Column names of the feature vector, in order."""
FEATURE_LAYOUT = "sqgrasp.table1.v1"
"""Identifier of this layout, stored with trained models."""
SHAPE_SLICE = slice(0, 2)
"""Columns of the shape part X^a."""
GRASP_SLICE = slice(2, 9)
"""Columns of the grasp part X^b."""
FEATURE_LAYOUTS: dict[str, tuple[str, ...]] = {FEATURE_LAYOUT: FEATURE_NAMES}
"""Every versioned layout a family may name -> its column names (a new layout gets a new name)."""


def object_features(obj: Any, points: Any, rolls: Any, spreads: Any) -> NDArray[np.float64]:
    """(N, D) features of grasps on the GraspObject `obj` at world-frame surface `points` (N, 3), in the
    layout the object's family names (`obj.feature_layout`, one of FEATURE_LAYOUTS)."""
    from .objects import GraspObject

    if not isinstance(obj, GraspObject):
        raise TypeError(f"obj must be a sqgrasp.objects.GraspObject, got {type(obj).__name__}")
    layout = obj.feature_layout
    if layout not in FEATURE_LAYOUTS:
        raise ValueError(f"{obj!r} has feature_layout = {layout!r}: allowed {', '.join(FEATURE_LAYOUTS)}")
    x = obj.grasp_features(points, rolls, spreads)
    if x.ndim != 2 or x.shape[1] != len(FEATURE_LAYOUTS[layout]):
        raise RuntimeError(f"{type(obj).__name__}.grasp_features gave shape {x.shape}, not (N, "
                           f"{len(FEATURE_LAYOUTS[layout])}) of {layout}")
    return x


def _column(name: str, value: Any, n: int | None) -> NDArray[np.float64]:
    arr = finite_array(name, value)
    if arr.ndim > 1:
        raise ValueError(f"{name} must be a scalar or 1-D, got shape {arr.shape}")
    if n is not None and arr.ndim == 1 and len(arr) != n:
        raise ValueError(f"{name} must have {n} values, got {len(arr)}")
    return arr


def _shape_params(e1: Any, e2: Any, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    a = np.broadcast_to(_column("e1", e1, n), (n,)).astype(np.float64)
    b = np.broadcast_to(_column("e2", e2, n), (n,)).astype(np.float64)
    for name, arr in (("e1", a), ("e2", b)):
        bad = (arr <= 0.0) | (arr > 2.0)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise ValueError(f"{name} = {arr[i]!r} (index {i}) is out of range: allowed 0 < {name} <= 2")
    return a, b


def grasp_features(e1: Any, e2: Any, points: Any, rolls: Any, spreads: Any) -> NDArray[np.float64]:
    """(N, 9) features of N grasps: shape parameters e1, e2 (scalars or (N,)), surface points (N, 3) in the
    object frame (centre at the origin), rolls and spreads (N,) in radians."""
    p = finite_array("points", points, shape=(None, 3))
    n = len(p)
    r = np.broadcast_to(_column("rolls", rolls, n), (n,))
    s = np.broadcast_to(_column("spreads", spreads, n), (n,))
    a, b = _shape_params(e1, e2, n)
    norm = np.linalg.norm(p, axis=1)
    if np.any(norm == 0.0):
        raise ValueError(f"points must be away from the centre, got a zero point at index {int(np.argmax(norm == 0))}")
    u = p / norm[:, None]
    return np.column_stack([a, b, u, np.cos(r), np.sin(r), np.cos(s), np.sin(s)])


def features_from_angles(e1: Any, e2: Any, eta: Any, omega: Any, roll: Any, spread: Any,
                         extent: float = 180.0) -> NDArray[np.float64]:
    """(N, 9) features from grasp parameters: positions (eta, omega) on Superquadric(e1, e2, extent=extent)
    (eq. (1)'s names), rolls and spreads; e1, e2 scalars or (N,) (rows may mix shapes)."""
    eta_a = np.atleast_1d(_column("eta", eta, None))
    n = len(eta_a)
    omega_a = np.broadcast_to(_column("omega", omega, n), (n,))
    a, b = _shape_params(e1, e2, n)
    extent = real("extent", extent, low=0.0, low_open=True)
    points = np.empty((n, 3))
    for (ea, eb), idx in _groups(a, b):
        points[idx] = Superquadric(ea, eb, extent=extent).surface_point(eta_a[idx], omega_a[idx])
    return grasp_features(a, b, points, roll, spread)


def _groups(a: NDArray[np.float64], b: NDArray[np.float64]) -> list[tuple[tuple[float, float], NDArray[np.intp]]]:
    keys = np.column_stack([a, b])
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    return [((float(u[0]), float(u[1])), np.flatnonzero(inverse == i)) for i, u in enumerate(uniq)]


@dataclass(frozen=True, eq=False)
class GraspParameters:
    """Grasp parameters recovered from features: shape (e1, e2), position (eta, omega) and the surface
    point (N, 3, mm) with its unit outward normal (N, 3), roll in [0, 2pi) and spread in (-pi, pi]."""

    e1: NDArray[np.float64]
    e2: NDArray[np.float64]
    eta: NDArray[np.float64]
    omega: NDArray[np.float64]
    roll: NDArray[np.float64]
    spread: NDArray[np.float64]
    points: NDArray[np.float64]
    normals: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.e1)


def grasp_from_features(X: Any, extent: float = 180.0) -> GraspParameters:
    """Invert grasp_features for (N, 9) or (9,) features X: U (normalised first) to the surface point
    of Superquadric(e1, e2, extent=extent) along U, its (eta, omega) and outward normal; roll and spread
    from atan2 of their (sin, cos) pairs (which need not be exactly unit)."""
    x = finite_array("X", X)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != len(FEATURE_NAMES):
        raise ValueError(f"X must have shape (N, {len(FEATURE_NAMES)}) or ({len(FEATURE_NAMES)},) in the layout "
                         f"{FEATURE_NAMES}, got {np.shape(X)}")
    n = len(x)
    a, b = _shape_params(x[:, 0], x[:, 1], n)
    u = x[:, 2:5]
    if np.any(~np.any(u != 0.0, axis=1)):
        raise ValueError(f"X[:, 2:5] (U) must be non-zero, got a zero vector at row {int(np.argmax(~np.any(u != 0, axis=1)))}")
    for name, cols in (("roll", (5, 6)), ("spread", (7, 8))):
        zero = (x[:, cols[0]] == 0.0) & (x[:, cols[1]] == 0.0)
        if np.any(zero):
            raise ValueError(f"X's (cos {name}, sin {name}) must be non-zero, got (0, 0) at row {int(np.argmax(zero))}")
    extent = real("extent", extent, low=0.0, low_open=True)
    points = np.empty((n, 3))
    normals = np.empty((n, 3))
    eta = np.empty(n)
    omega = np.empty(n)
    for (ea, eb), idx in _groups(a, b):
        sq = Superquadric(ea, eb, extent=extent)
        points[idx] = sq.ray_point(u[idx])
        eta[idx], omega[idx] = sq.angles(points[idx])
        normals[idx] = sq.normal(eta[idx], omega[idx])
    roll = np.remainder(np.arctan2(x[:, 6], x[:, 5]), 2.0 * math.pi)
    roll = np.where(roll >= 2.0 * math.pi, 0.0, roll)  # remainder can round up to 2pi
    spread = np.arctan2(x[:, 8], x[:, 7])
    return GraspParameters(a, b, eta, omega, roll, spread, points, normals)
