"""Superquadric recovery: one superquadric fitted to a point cloud, robust to noise, outliers and partial
views (issue 17).

`superquadric(points)` calls the C++ core's `sqgrasp::fit` (cpp/include/sqgrasp/fit.hpp): an EMS-style
probabilistic fit (Liu et al., CVPR 2022, from its published description) -- a Gaussian about the surface
for inliers and a uniform density over the cloud's bounding box for outliers, EM with a bounded
Levenberg-Marquardt M-step on the radial distance, and switching among equivalent parameterisations to
leave local optima. It fits in normalised units (centroid, principal axes, RMS radius), so the result does
not depend on the cloud's frame, scale or point order. Everything returned is in mm.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import finite_array, integer, length_factor, real
from .points import PointCloud
from .shapes import Superquadric
from .fit_io import load_fit as load_fit, save_fit as save_fit  # fit files: sqgrasp/fit_io.py

__all__ = ["SuperquadricFit", "superquadric"]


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
                 max_search_points: int = 500) -> SuperquadricFit:
    """Fit one superquadric (pose, semi-axes, 0 < e1, e2 <= 2) to `points` (N, 3) or a `PointCloud`.

    `units` ("mm", "cm", "m") is the points' unit; the result is in mm. `outlier_ratio` is the prior
    fraction of outliers (EMS's default 0.1; 0 for a plain least-squares fit of the radial distance).
    `normals` (N, 3) are checked but not used: the radial residual needs none (kept so a cloud's normals
    can be passed as they come). The search (EM from the principal axes, then switching among equivalent
    parameterisations) runs on at most `max_search_points` points (0: all), a subset that `seed` picks as
    a function of the point set (not of its frame, scale or order); the solution is then refined by EM on
    all points. Deterministic for a seed. Raises ValueError naming the parameter on bad input: fewer than 10 points,
    a non-finite value, all points equal, or points on a plane or a line.
    """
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
    factor = length_factor(units)
    ratio = real("outlier_ratio", outlier_ratio, low=0.0, high=1.0, high_open=True)
    seed = integer("seed", seed, low=0, high=2**64 - 1)
    max_em = integer("max_em_iterations", max_em_iterations, low=1, high=100000)
    tol = real("em_tolerance", em_tolerance, low=0.0, high=1.0, low_open=True, high_open=True)
    switches = integer("max_switches", max_switches, low=0, high=100)
    max_lm = integer("max_lm_iterations", max_lm_iterations, low=1, high=100000)
    search = integer("max_search_points", max_search_points, low=0)
    mm = np.ascontiguousarray(p * factor, dtype=np.float64)
    try:
        r = _core.fit_superquadric(mm, ratio, max_em, tol, switches, max_lm, search, seed)
    except ValueError as exc:
        # The core's messages say "fit: points ..."; name the parameter as Python callers know it.
        raise ValueError(str(exc).replace("fit: ", "", 1)) from None
    core = r.shape
    shape = Superquadric(core.e1, core.e2, axes=np.asarray(core.semi_axes), pose=np.asarray(core.pose))
    prob = np.asarray(r.inlier_probability, dtype=np.float64)
    return SuperquadricFit(shape=shape, inliers=prob > 0.5, inlier_probability=prob, residual=float(r.residual),
                           iterations=int(r.iterations), em_iterations=int(r.em_iterations),
                           switches=int(r.switches), sigma=float(r.sigma))
