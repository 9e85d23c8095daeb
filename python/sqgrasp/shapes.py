"""Superquadric objects (the paper's eq. (1)) and the paper's shape sets.

Every method is vectorised over numpy arrays and works in the world frame, in mm. A superquadric is given
either the paper's way (proportions `a`, scaled so that its largest extent is `extent` mm) or by its
semi-axes in mm (`axes=`), and optionally a rigid `pose` (4x4, its own frame -> world); without a pose
the world frame is its own and nothing is transformed, so `Superquadric(e1, e2)` is computed exactly as
it always was. Solina & Bajcsy's deformations are optional (`taper=(kx, ky)`, `bend=(k, alpha)`, applied in
the superquadric's own frame before the pose); without them nothing about a shape changes, its spec
included. It is the "superquadric" family of sqgrasp.objects (spec, mesh, centre of mass, torque
scale, surface parameters and the paper's feature layout `sqgrasp.table1.v1`).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import finite_array, integer, real
from .mesh import Mesh
from .objects import GraspObject, ObjectSpec, register_family, rigid_pose

_UNIT = (1.0, 1.0, 1.0)


@register_family
class Superquadric(GraspObject):
    """The superellipsoid of eq. (1) with 0 < e1, e2 <= 2, either with axis proportions `a` > 0 scaled
    uniformly so that its largest extent is `extent` mm (the paper: a 180 mm cube; the defaults), or with
    semi-axes `axes` (a1, a2, a3) in mm (the surface spans [-a_i, a_i] along its own axis i; not with `a`
    or `extent`); centred at the origin of its own frame, placed in the world by `pose` (a rigid 4x4, own
    frame -> world; default the identity). Every method takes and returns world-frame points.

    Deformations (Solina & Bajcsy 1990), in the own frame, tapering first: `taper=(kx, ky)` scales x by
    1 + kx z / a3 and y by 1 + ky z / a3 (-1 <= kx, ky <= 1); `bend=(k, alpha)` bends the z axis into a
    circular arc of curvature k (1/mm, radius 1/k) in the plane at angle alpha (radians) about z from own
    x, curving toward (cos alpha, sin alpha). The bend must not fold the solid: k (a1 (1 + |kx|) |cos alpha|
    + a2 (1 + |ky|) |sin alpha|) < 1 and k a3 < pi. A deformed superquadric has no ray_point (a bent surface
    need not cross a ray from its centre once; `project` is the counterpart) and no learning features."""

    kind: ClassVar[str] = "superquadric"
    has_surface_parameters: ClassVar[bool] = True

    def __init__(self, e1: float, e2: float, a: Any = None, extent: float | None = None, *, axes: Any = None,
                 pose: Any = None, taper: Any = (0.0, 0.0), bend: Any = (0.0, 0.0)) -> None:
        e1 = real("e1", e1, low=0.0, high=2.0, low_open=True)
        e2 = real("e2", e2, low=0.0, high=2.0, low_open=True)
        self._pose = rigid_pose("pose", pose)
        tp, bd = _pair("taper", taper, "kx", "ky"), _pair("bend", bend, "k", "alpha")
        self._taper = (real("taper kx", tp[0], low=-1.0, high=1.0), real("taper ky", tp[1], low=-1.0, high=1.0))
        self._bend = (real("bend k", bd[0], low=0.0), real("bend alpha", bd[1]))
        if self._bend[0] == 0.0:  # no bending: its plane means nothing, and (0, alpha) must equal no bend
            self._bend = (0.0, 0.0)
        self._build_core(e1, e2, a, extent, axes)
        if self._taper != (0.0, 0.0) or self._bend != (0.0, 0.0):
            self._core = self._core.deformed(*self._taper, *self._bend)  # the core checks the bend's size

    def _build_core(self, e1: float, e2: float, a: Any, extent: float | None, axes: Any) -> None:
        """The undeformed core superquadric of the axes form or the paper's form (proportions, extent)."""
        if axes is not None:
            if a is not None or extent is not None:
                raise ValueError("give either axes= (semi-axes, mm) or a= and extent= (proportions and the "
                                 f"largest extent), not both: got axes={axes!r}, a={a!r}, extent={extent!r}")
            ax = finite_array("axes", axes, shape=(3,))
            for i, ai in enumerate(ax):
                real(f"axes[{i}]", ai, low=0.0, low_open=True, high=1e300, high_open=True)
            self._axes_form = True
            self._a, self._extent = tuple(float(x) for x in ax), None
            self._core = _core.Superquadric.with_axes(e1, e2, ax, self.pose)
            return
        av = finite_array("a", _UNIT if a is None else a, shape=(3,))
        for i, ai in enumerate(av):
            real(f"a{i + 1}", ai, low=0.0, low_open=True)
        extent = real("extent", 180.0 if extent is None else extent, low=0.0, low_open=True)
        self._axes_form = False
        self._a, self._extent = tuple(float(x) for x in av), extent
        self._core = _core.Superquadric(e1, e2, av, extent)
        if self._pose is not None:  # the same semi-axes, then posed: the arithmetic of the unposed form
            self._core = _core.Superquadric.with_axes(e1, e2, np.asarray(self._core.semi_axes), self._pose)

    e1 = property(lambda self: self._core.e1, doc="Roundness exponent of the latitude curve.")
    e2 = property(lambda self: self._core.e2, doc="Roundness exponent of the longitude curve.")
    a = property(lambda self: np.array(self._a), doc="Axis lengths as given (unscaled; `axes` in the axes form).")
    semi_axes = property(lambda self: np.asarray(self._core.semi_axes), doc="Scaled semi-axes, mm.")
    extent = property(lambda self: self._core.extent,
                      doc="Largest extent, mm (2 max semi_axes; of the undeformed superquadric).")
    pose = property(lambda self: np.eye(4) if self._pose is None else self._pose.copy(),
                    doc="Own frame -> world, 4x4 (the identity when unposed).")
    posed = property(lambda self: self._pose is not None, doc="False for the identity pose.")
    taper = property(lambda self: self._taper, doc="(kx, ky), the tapering factors ((0, 0): none).")
    bend = property(lambda self: self._bend, doc="(k, alpha), the bending curvature (1/mm) and plane angle.")
    deformed = property(lambda self: bool(self._core.is_deformed), doc="True when tapered or bent (k > 0).")

    def _deformations(self) -> tuple[tuple[str, Any], ...]:
        """The non-zero deformations as (name, value) pairs: nothing for an undeformed superquadric, so that
        its spec (and every hash and stream key made from it) is what it was before deformations existed."""
        return tuple((n, v) for n, v in (("taper", self._taper), ("bend", self._bend)) if v != (0.0, 0.0))

    def __repr__(self) -> str:
        pose = "" if self._pose is None else f", pose={self._pose.tolist()}"
        pose += "".join(f", {n}={v}" for n, v in self._deformations())
        if self._axes_form:
            return f"Superquadric(e1={self.e1:g}, e2={self.e2:g}, axes={self._a}{pose})"
        return f"Superquadric(e1={self.e1:g}, e2={self.e2:g}, a={self._a}, extent={self.extent:g}{pose})"

    @property
    def spec(self) -> ObjectSpec:
        """kind "superquadric", params (e1, e2, a, extent) or (e1, e2, axes), then taper and bend where
        non-zero, and the pose."""
        shape: tuple[tuple[str, Any], ...] = (("axes", self._a),) if self._axes_form else \
            (("a", self._a), ("extent", self._extent))
        pose = None if self._pose is None else tuple(self._pose.ravel().tolist())
        return ObjectSpec("superquadric", (("e1", self.e1), ("e2", self.e2)) + shape + self._deformations(), pose)

    @classmethod
    def from_spec(cls, spec: ObjectSpec) -> Superquadric:
        """The Superquadric of a kind "superquadric" spec."""
        p = dict(spec.params)
        unknown = sorted(set(p) - {"e1", "e2", "a", "extent", "axes", "taper", "bend"})
        if unknown or "e1" not in p or "e2" not in p:
            raise ValueError(f"a superquadric spec takes params e1, e2, either a, extent or axes, and optionally "
                             f"taper, bend; got {sorted(p)}")
        return cls(p["e1"], p["e2"], p.get("a"), p.get("extent"), axes=p.get("axes"), pose=spec.pose,
                   taper=p.get("taper", (0.0, 0.0)), bend=p.get("bend", (0.0, 0.0)))

    @classmethod
    def stream_key(cls, spec: ObjectSpec) -> str:
        """`e1=<repr>|e2=<repr>` for the paper's form (proportions 1, 1, 1, any extent, unposed: the keys
        of every dataset so far); otherwise the canonical JSON of the whole spec."""
        p = dict(spec.params)
        plain = "axes" not in p and "taper" not in p and "bend" not in p
        if spec.pose is None and plain and tuple(p.get("a") or _UNIT) == _UNIT:
            return f"e1={float(p['e1'])!r}|e2={float(p['e2'])!r}"
        return super().stream_key(spec)

    def _local(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """World-frame points (..., 3) in the superquadric's own frame."""
        if self._pose is None:
            return points
        return (points - self._pose[:3, 3]) @ self._pose[:3, :3]

    @property
    def feature_layout(self) -> str | None:
        """`sqgrasp.table1.v1` (the paper's [e1, e2, U, cos/sin roll, cos/sin spread]) when the semi-axes
        are equal and nothing is deformed (the paper's shapes, at any extent and pose); None otherwise (e1, e2
        do not describe the shape: no layout for such superquadrics yet)."""
        ax = self.semi_axes
        return "sqgrasp.table1.v1" if ax[0] == ax[1] == ax[2] and not self.deformed else None

    def grasp_features(self, points: Any, rolls: Any, spreads: Any) -> NDArray[np.float64]:
        """(N, 9) Table I features of grasps at world-frame surface `points` (N, 3): U is taken in the
        superquadric's own frame (so the features do not depend on the pose)."""
        from .features import grasp_features

        if self.feature_layout is None:
            raise ValueError(f"{self!r} has no learning feature layout: unequal semi_axes {self.semi_axes.tolist()} "
                             "(allowed: equal semi-axes, the paper's sqgrasp.table1.v1)")
        p = finite_array("points", points, shape=(None, 3))
        return grasp_features(self.e1, self.e2, self._local(p), rolls, spreads)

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
        """The surface point in the world direction u (..., 3) from the centre (u need not be unit). Not for
        a deformed superquadric (ValueError): see `project`."""
        d = finite_array("u", u)
        if d.ndim == 0 or d.shape[-1] != 3:
            raise ValueError(f"u must have shape (..., 3), got {d.shape}")
        flat = d.reshape(-1, 3)
        zero = ~np.any(flat != 0.0, axis=1)
        if np.any(zero):
            raise ValueError(f"u must be non-zero, got a zero vector at index {int(np.argmax(zero))}")
        return self._core.ray_points(flat).reshape(d.shape)

    def project(self, points: Any) -> NDArray[np.float64]:
        """World points (..., 3) moved onto the surface along the superquadric's radius: undeformed, along the
        ray from the centre onto the undeformed surface, deformed again (for an undeformed superquadric the
        same as ray_point(points - centre)). Raises ValueError for a point that maps to the centre."""
        p = finite_array("points", points)
        if p.ndim == 0 or p.shape[-1] != 3:
            raise ValueError(f"points must have shape (..., 3), got {p.shape}")
        return self._core.project_points(p.reshape(-1, 3)).reshape(p.shape)

    def angles(self, points: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(eta, omega) of world-frame points (..., 3) by inverting eq. (1): each of shape points.shape[:-1], eta in
        [-pi/2, pi/2], omega in (-pi, pi]. Exact for surface points (surface_point(*angles(p)) == p up to
        rounding); for other points, the angles of the surface point along the same superquadric
        "radius" (x, y, z scaled together; of a deformed superquadric, after undoing the deformation). omega
        is 0 on the z axis, where it is undefined."""
        p = finite_array("points", points)
        if p.ndim == 0 or p.shape[-1] != 3:
            raise ValueError(f"points must have shape (..., 3), got {p.shape}")
        if self.deformed:
            p = self._core.undeformed_local_points(p.reshape(-1, 3)).reshape(p.shape)
        else:
            p = self._local(p)
        a1, a2, a3 = self.semi_axes
        e1, e2 = self.e1, self.e2
        x, y, z = p[..., 0] / a1, p[..., 1] / a2, p[..., 2] / a3
        omega = np.arctan2(_spow(y, 1.0 / e2), _spow(x, 1.0 / e2))
        ring = (np.abs(x) ** (2.0 / e2) + np.abs(y) ** (2.0 / e2)) ** (e2 / 2.0)  # |cos eta|^e1
        eta = np.arctan2(_spow(z, 1.0 / e1), ring ** (1.0 / e1))
        return np.asarray(eta, dtype=np.float64), np.asarray(omega, dtype=np.float64)

    def mesh(self, resolution: int = 25) -> Mesh:
        """The paper's tessellation: a resolution x resolution (eta, omega) grid, poles and seam merged;
        closed and outward (554 vertices, 1,104 triangles at 25), world frame."""
        resolution = integer("resolution", resolution, low=4, high=4096)
        v, f = self._core.mesh(resolution)
        return Mesh(v, f)


def _pair(name: str, value: Any, first: str, second: str) -> tuple[Any, Any]:
    """`value` as a pair (first, second), or TypeError/ValueError naming `name`."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise TypeError(f"{name} must be a pair ({first}, {second}) of real numbers, got {value!r}")
    if len(value) != 2:
        raise ValueError(f"{name} must be a pair ({first}, {second}), got {len(value)} values: {value!r}")
    return value[0], value[1]


def _spow(x: NDArray[np.float64], e: float) -> NDArray[np.float64]:
    """Signed power sign(x)|x|^e."""
    return np.sign(x) * np.abs(x) ** e


def paper_training_set() -> list[tuple[float, float]]:
    """The paper's nine training shapes: (e1, e2) with e1 and e2 each in {0.3, 1.0, 1.7}."""
    values = (0.3, 1.0, 1.7)
    return [(e1, e2) for e1 in values for e2 in values]
