"""Superquadric objects (the paper's eq. (1)) and the paper's shape sets.

Every method is vectorised over numpy arrays and works in the scaled object frame, in mm.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import finite_array, integer, real
from .mesh import Mesh


class Superquadric:
    """The superellipsoid of eq. (1) with 0 < e1, e2 <= 2 and axis lengths `a` > 0, scaled uniformly so
    that its largest extent is `extent` mm (the paper: a 180 mm cube) and centred at the origin."""

    def __init__(self, e1: float, e2: float, a: Any = (1.0, 1.0, 1.0), extent: float = 180.0) -> None:
        e1 = real("e1", e1, low=0.0, high=2.0, low_open=True)
        e2 = real("e2", e2, low=0.0, high=2.0, low_open=True)
        av = finite_array("a", a, shape=(3,))
        for i, ai in enumerate(av):
            real(f"a{i + 1}", ai, low=0.0, low_open=True)
        extent = real("extent", extent, low=0.0, low_open=True)
        self._core = _core.Superquadric(e1, e2, av, extent)

    e1 = property(lambda self: self._core.e1, doc="Roundness exponent of the latitude curve.")
    e2 = property(lambda self: self._core.e2, doc="Roundness exponent of the longitude curve.")
    a = property(lambda self: np.asarray(self._core.a), doc="Axis lengths as given (unscaled).")
    semi_axes = property(lambda self: np.asarray(self._core.semi_axes), doc="Scaled semi-axes, mm.")
    extent = property(lambda self: self._core.extent, doc="Largest extent, mm.")

    def __repr__(self) -> str:
        return f"Superquadric(e1={self.e1:g}, e2={self.e2:g}, a={tuple(self.a.tolist())}, extent={self.extent:g})"

    def _angles(self, eta: Any, omega: Any) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[int, ...]]:
        e = finite_array("eta", eta)
        w = finite_array("omega", omega)
        # eq. (1) covers the surface once for eta in [-pi/2, pi/2]; beyond it spow(cos eta) changes sign
        # and the point lands on the far side. omega is periodic, so any finite value is fine.
        if e.size and float(np.max(np.abs(e))) > np.pi / 2 + 1e-9:
            bad = float(e.flat[int(np.argmax(np.abs(e)))])
            raise ValueError(f"eta = {bad!r} is outside the latitude range: allowed -pi/2 <= eta <= pi/2 (radians)")
        try:
            e, w = np.broadcast_arrays(e, w)
        except ValueError:
            raise ValueError(f"eta and omega must broadcast together, got shapes {e.shape} and {w.shape}") from None
        return np.ascontiguousarray(e.ravel()), np.ascontiguousarray(w.ravel()), e.shape

    def surface_point(self, eta: Any, omega: Any) -> NDArray[np.float64]:
        """r(eta, omega) of eq. (1), shape broadcast(eta, omega).shape + (3,), mm."""
        e, w, shape = self._angles(eta, omega)
        return self._core.surface_points(e, w).reshape(shape + (3,))

    def normal(self, eta: Any, omega: Any) -> NDArray[np.float64]:
        """Unit outward normal at r(eta, omega), shape broadcast(eta, omega).shape + (3,)."""
        e, w, shape = self._angles(eta, omega)
        return self._core.normals(e, w).reshape(shape + (3,))

    def inside_outside(self, points: Any) -> NDArray[np.float64]:
        """F(x) of design.md for points (..., 3): < 1 inside, 1 on the surface, > 1 outside."""
        p = finite_array("points", points)
        if p.ndim == 0 or p.shape[-1] != 3:
            raise ValueError(f"points must have shape (..., 3), got {p.shape}")
        return self._core.inside_outside(p.reshape(-1, 3)).reshape(p.shape[:-1])

    def ray_point(self, u: Any) -> NDArray[np.float64]:
        """The surface point in the direction u (..., 3) from the centre (u need not be unit)."""
        d = finite_array("u", u)
        if d.ndim == 0 or d.shape[-1] != 3:
            raise ValueError(f"u must have shape (..., 3), got {d.shape}")
        flat = d.reshape(-1, 3)
        zero = ~np.any(flat != 0.0, axis=1)
        if np.any(zero):
            raise ValueError(f"u must be non-zero, got a zero vector at index {int(np.argmax(zero))}")
        return self._core.ray_points(flat).reshape(d.shape)

    def angles(self, points: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(eta, omega) of points (..., 3) by inverting eq. (1): each of shape points.shape[:-1], eta in
        [-pi/2, pi/2], omega in (-pi, pi]. Exact for surface points (surface_point(*angles(p)) == p up to
        rounding); for other points, the angles of the surface point along the same superquadric
        "radius" (x, y, z scaled together). omega is 0 on the z axis, where it is undefined."""
        p = finite_array("points", points)
        if p.ndim == 0 or p.shape[-1] != 3:
            raise ValueError(f"points must have shape (..., 3), got {p.shape}")
        a1, a2, a3 = self.semi_axes
        e1, e2 = self.e1, self.e2
        x, y, z = p[..., 0] / a1, p[..., 1] / a2, p[..., 2] / a3
        omega = np.arctan2(_spow(y, 1.0 / e2), _spow(x, 1.0 / e2))
        ring = (np.abs(x) ** (2.0 / e2) + np.abs(y) ** (2.0 / e2)) ** (e2 / 2.0)  # |cos eta|^e1
        eta = np.arctan2(_spow(z, 1.0 / e1), ring ** (1.0 / e1))
        return np.asarray(eta, dtype=np.float64), np.asarray(omega, dtype=np.float64)

    def mesh(self, resolution: int = 25) -> Mesh:
        """The paper's tessellation: a resolution x resolution (eta, omega) grid, poles and seam merged;
        closed and outward (554 vertices, 1,104 triangles at 25)."""
        resolution = integer("resolution", resolution, low=4, high=4096)
        v, f = self._core.mesh(resolution)
        return Mesh(v, f)


def _spow(x: NDArray[np.float64], e: float) -> NDArray[np.float64]:
    """Signed power sign(x)|x|^e."""
    return np.sign(x) * np.abs(x) ** e


def paper_training_set() -> list[tuple[float, float]]:
    """The paper's nine training shapes: (e1, e2) with e1 and e2 each in {0.3, 1.0, 1.7}."""
    values = (0.3, 1.0, 1.7)
    return [(e1, e2) for e1 in values for e2 in values]
