"""Ferrari-Canny L1 grasp quality: epsilon and the volume of the grasp wrench space.

The wrench space is the convex hull in R^6 of every contact's friction-pyramid wrenches, built as
GraspIt! builds it (design.md, Conventions: Quality): `cone_edges` edges of unit normal height per
contact in GraspIt!'s tangent frame, torques about `center` divided by `torque_scale` (the object's
max radius R). Epsilon is the distance from the origin to the nearest facet of that hull, 0 when the
origin is not strictly inside (the paper's convention; GraspIt! reports -1 there).

Two methods give the same numbers to 1e-9: "fast" (an expanding-polytope search, ~10-100 us; with the
volume, that polytope grown on into the whole hull by quickhull in double precision) and "hull" (CGAL's exact-predicate 6-D triangulation,
the reference, 1-30 ms). Normals point into the object (the direction the finger pushes); any finite,
non-zero normal is normalised, so only its direction matters.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import finite_array, integer, real

__all__ = ["GraspWrenchSpace", "epsilon", "volume", "wrenches"]

_METHODS = {"fast": _core.QualityMethod.Fast, "hull": _core.QualityMethod.Hull}


def _contacts(points: Any, normals: Any, friction: Any, center: Any, torque_scale: Any,
              cone_edges: Any) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                                        NDArray[np.float64], float, int]:
    p = finite_array("points", points, shape=(None, 3))
    n = finite_array("normals", normals, shape=(None, 3))
    if len(n) != len(p):
        raise ValueError(f"normals must have one row per point: got {len(n)} normals for {len(p)} points")
    lengths = np.linalg.norm(n, axis=1)
    if np.any(lengths < 1e-12):
        i = int(np.argmax(lengths < 1e-12))
        raise ValueError(f"normals[{i}] = {n[i].tolist()} is zero: allowed any finite direction of length >= 1e-12")
    mu = finite_array("friction", friction)
    if mu.ndim == 0:
        mu = np.full(len(p), float(mu))
    elif mu.shape != (len(p),):
        raise ValueError(f"friction must be a scalar or have shape ({len(p)},) (one mu per contact), got {mu.shape}")
    if np.any(mu < 0):
        i = int(np.argmax(mu < 0))
        raise ValueError(f"friction[{i}] = {float(mu[i])!r} is out of range: allowed 0 <= friction < inf")
    c = finite_array("center", center, shape=(3,))
    r = real("torque_scale", torque_scale, low=0.0, low_open=True)
    k = integer("cone_edges", cone_edges, low=3, high=1024)
    return p, n, np.ascontiguousarray(mu, dtype=np.float64), c, r, k


def _method(method: str) -> Any:
    try:
        return _METHODS[method]
    except (KeyError, TypeError):
        raise ValueError(f"method = {method!r} is not known: allowed {', '.join(map(repr, _METHODS))}") from None


def wrenches(points: Any, normals: Any, friction: Any, center: Any = (0.0, 0.0, 0.0), torque_scale: float = 1.0,
             cone_edges: int = 8) -> NDArray[np.float64]:
    """The contact wrenches [f, (p - center) x f / torque_scale], shape (M, 6).

    Contact by contact in order, `cone_edges` rows per contact with friction and one row (the normal
    alone) per frictionless contact, so M = cone_edges * N when every mu > 0.

    Arguments
    ---------
    points : (N, 3) contact positions on the object, mm
    normals : (N, 3) contact normals into the object (normalised here)
    friction : a scalar mu or (N,) one mu per contact, >= 0
    center : (3,) the torque origin (the object's centre of gravity), mm
    torque_scale : R > 0, mm (GraspIt!: the object's max radius)
    cone_edges : friction pyramid edges, 3..1024
    """
    p, n, mu, c, r, k = _contacts(points, normals, friction, center, torque_scale, cone_edges)
    return np.asarray(_core.contact_wrenches(p, n, mu, c, r, k))


class GraspWrenchSpace:
    """The L1 grasp wrench space of a set of contacts (or of given wrenches, see from_wrenches).

    Arguments are those of `wrenches`, plus `method` ("fast" or "hull"). Epsilon is computed on
    construction; the volume (which needs the whole hull) on first access.
    """

    def __init__(self, points: Any, normals: Any, friction: Any, center: Any = (0.0, 0.0, 0.0),
                 torque_scale: float = 1.0, cone_edges: int = 8, method: str = "fast") -> None:
        self._init(wrenches(points, normals, friction, center, torque_scale, cone_edges), method)

    @classmethod
    def from_wrenches(cls, wrenches: Any, method: str = "fast") -> GraspWrenchSpace:
        """The hull of arbitrary (M, 6) wrenches (M may be 0)."""
        w = finite_array("wrenches", wrenches, ndim=2)
        if w.shape[1] != 6:
            raise ValueError(f"wrenches must have shape (M, 6), got {w.shape}")
        self = cls.__new__(cls)
        self._init(w, method)
        return self

    def _init(self, w: NDArray[np.float64], method: str) -> None:
        self._method = _method(method)
        w = np.ascontiguousarray(w, dtype=np.float64)
        w.setflags(write=False)
        self._wrenches = w
        self._result = _core.wrench_space_quality(w, self._method, False)
        self._volume: float | None = None

    @property
    def wrenches(self) -> NDArray[np.float64]:
        """(M, 6) the wrenches whose hull this is (read-only)."""
        return self._wrenches

    @property
    def method(self) -> str:
        """The method asked for: "fast" or "hull"."""
        return next(k for k, v in _METHODS.items() if v == self._method)

    @property
    def epsilon(self) -> float:
        """Distance from the origin to the nearest hull facet (0 unless the origin is inside)."""
        return float(self._result.epsilon)

    @property
    def volume(self) -> float:
        """6-D volume of the hull (0 when the wrenches do not span 6-D)."""
        if self._volume is None:
            self._volume = float(_core.wrench_space_quality(self._wrenches, self._method, True).volume)
        return self._volume

    @property
    def worst_wrench(self) -> NDArray[np.float64]:
        """(6,) outward unit normal of the nearest facet: the disturbance direction resisted least
        (by epsilon). Zeros unless force_closure."""
        return np.asarray(self._result.worst_wrench).reshape(6).copy()

    @property
    def num_facets(self) -> int:
        """Facets of the polytope the method built (see QualityResult.num_facets in quality.hpp)."""
        return int(self._result.num_facets)

    @property
    def force_closure(self) -> bool:
        """True when epsilon exceeds 1e-9 of the largest wrench norm (the origin strictly inside)."""
        return bool(self._result.force_closure)

    @property
    def rank(self) -> int:
        """Affine dimension of the wrench set (-1 when empty); force closure needs 6."""
        return int(self._result.rank)

    def __repr__(self) -> str:
        return (f"GraspWrenchSpace({len(self._wrenches)} wrenches, epsilon={self.epsilon:.6g}, "
                f"force_closure={self.force_closure}, rank={self.rank}, method={self.method!r})")


def epsilon(points: Any, normals: Any, friction: Any, center: Any = (0.0, 0.0, 0.0), torque_scale: float = 1.0,
            cone_edges: int = 8, method: str = "fast") -> float:
    """Ferrari-Canny L1 epsilon of the contacts (arguments as in `wrenches`); 0 without force closure."""
    w = wrenches(points, normals, friction, center, torque_scale, cone_edges)
    return float(_core.wrench_space_quality(w, _method(method), False).epsilon)


def volume(points: Any, normals: Any, friction: Any, center: Any = (0.0, 0.0, 0.0), torque_scale: float = 1.0,
           cone_edges: int = 8, method: str = "fast") -> float:
    """6-D volume of the L1 grasp wrench space (arguments as in `wrenches`)."""
    w = wrenches(points, normals, friction, center, torque_scale, cone_edges)
    return float(_core.wrench_space_quality(w, _method(method), True).volume)
