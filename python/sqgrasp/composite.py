"""Composite objects: the union of several superquadrics, F(X) = min_i f_i(X) (the paper's section VI), as
a grasp-object family (kind "composite") the tester, `test_many` and manifests take like any other.

The mesh is the parts' closed meshes together, overlapping, not a boolean union of them. Each part's mesh
is closed and outward, so the whole is a solid for the core (check_mesh ok; every edge in two faces of
its own part) and its generalised winding number is the number of parts around a point: >= 1 inside
the union, 2 where parts overlap, so the tester's `contains` (winding number > 1/2) is the union's
inside test exactly. The faces of one part inside another are never nearer to a hand outside the union
than the union's outer surface is, so they do not change the approach or the closing; only within the
contact threshold (0.2 mm) of a seam, where the union's surface has a crease, can a contact take such a
face's normal. A boolean union would have needed a mesh-boolean library for no difference the tester
sees, and its seams would be re-triangulated differently at each resolution.

The centre of mass follows the superquadric family's convention (GraspIt!'s: the area-weighted surface
centroid), taken over the union's outer surface only: each mesh face is cut into 16 equal sub-triangles
and those whose centroid lies inside another part are left out. With one part it is that part's centre
exactly, so a one-part composite is its superquadric bit for bit (mesh, centre, torque scale). The
torque scale R is the largest distance from that centre to a vertex (the farthest point of a solid from
any point is on its outer surface, so faces inside other parts never decide it).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import finite_array, integer
from .mesh import Mesh
from .objects import GraspObject, ObjectSpec, register_family, rigid_pose
from .shapes import Superquadric

__all__ = ["INSIDE", "CompositeObject", "outer_surface_weights", "outside_others", "surface_quadrature"]

_SUBDIVISIONS = 4  # each face cut into 4 x 4 = 16 sub-triangles for the outer-surface quadrature
INSIDE = 1.0 - 1e-9
"""f below this is inside a part: a point on two coincident surfaces is on the outer surface of both (so two
equal parts have twice the area, not none)."""


@register_family
class CompositeObject(GraspObject):
    """The union of `parts` (posed sqgrasp.Superquadric objects, at least one) placed in the world by `pose`
    (a rigid 4x4 applied to every part's own pose; default the identity). All points are world-frame, mm.
    """

    kind: ClassVar[str] = "composite"

    def __init__(self, parts: Any, *, pose: Any = None) -> None:
        if isinstance(parts, Superquadric) or not hasattr(parts, "__iter__"):
            raise TypeError(f"parts must be a sequence of sqgrasp.Superquadric, got {type(parts).__name__}")
        given = tuple(parts)
        if not given:
            raise ValueError("parts must hold at least one superquadric, got none")
        for i, p in enumerate(given):
            if not isinstance(p, Superquadric):
                raise TypeError(f"parts[{i}] must be a sqgrasp.Superquadric, got {type(p).__name__}")
        self._given = given
        self._pose = rigid_pose("pose", pose)
        if self._pose is None:
            self._parts = given
        else:
            self._parts = tuple(Superquadric(p.e1, p.e2, axes=p.semi_axes, pose=self._pose @ p.pose) for p in given)

    @property
    def parts(self) -> tuple[Superquadric, ...]:
        """The parts in the world frame (the given ones when the composite has no pose)."""
        return self._parts

    @property
    def pose(self) -> NDArray[np.float64]:
        """The composite's own frame -> world, 4x4 (the identity when unposed)."""
        return np.eye(4) if self._pose is None else self._pose.copy()

    def __repr__(self) -> str:
        return f"CompositeObject({len(self._parts)} parts: {', '.join(repr(p) for p in self._given)})"

    @property
    def spec(self) -> ObjectSpec:
        """kind "composite", params (("parts", ((part params, part pose), ...)),) and the composite's pose."""
        parts = tuple((p.spec.params, p.spec.pose) for p in self._given)
        return ObjectSpec("composite", (("parts", parts),),
                          None if self._pose is None else tuple(self._pose.ravel().tolist()))

    @classmethod
    def from_spec(cls, spec: ObjectSpec) -> CompositeObject:
        """The CompositeObject of a kind "composite" spec."""
        entries = spec.param("parts")
        if not isinstance(entries, tuple) or not entries or set(dict(spec.params)) != {"parts"}:
            raise ValueError(f"a composite spec takes one param 'parts', a non-empty sequence of (params, pose) "
                             f"pairs, got {spec.params!r}")
        parts = []
        for i, entry in enumerate(entries):
            if not isinstance(entry, tuple) or len(entry) != 2:
                raise ValueError(f"parts[{i}] of a composite spec must be a (params, pose) pair, got {entry!r}")
            parts.append(Superquadric.from_spec(ObjectSpec("superquadric", entry[0], entry[1])))
        return cls(parts, pose=spec.pose)

    @property
    def extent(self) -> float:
        """The largest extent of the union's axis-aligned bounding box, mm (from the parts' meshes at 25)."""
        return float(self.mesh(25).extents.max())

    def inside_outside(self, points: Any) -> NDArray[np.float64]:
        """F(x) = min over parts of f_i(x) for points (..., 3): < 1 inside the union, 1 on it, > 1 outside."""
        p = finite_array("points", points)
        if p.ndim == 0 or p.shape[-1] != 3:
            raise ValueError(f"points must have shape (..., 3), got {p.shape}")
        return np.min([part.inside_outside(p) for part in self._parts], axis=0)

    def mesh(self, resolution: int = 25) -> Mesh:
        """The parts' meshes at `resolution` together (world frame; see the module docstring for why not
        their boolean union). One part: that part's mesh itself."""
        resolution = integer("resolution", resolution, low=4, high=4096)
        cache = self.__dict__.setdefault("_meshes", {})
        if resolution not in cache:
            meshes = [p.mesh(resolution) for p in self._parts]
            if len(meshes) == 1:
                cache[resolution] = meshes[0]
            else:
                offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
                cache[resolution] = Mesh(np.concatenate([m.vertices for m in meshes]),
                                         np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]))
        return cache[resolution]

    def center_of_mass(self, resolution: int = 25) -> NDArray[np.float64]:
        """The area-weighted centroid of the union's outer surface (mm); one part: that part's centre."""
        resolution = integer("resolution", resolution, low=4, high=4096)
        if len(self._parts) == 1:
            return self._parts[0].center_of_mass(resolution)
        cache = self.__dict__.setdefault("_centres", {})
        if resolution not in cache:
            points, weights = outer_surface_weights(self._parts, [p.mesh(resolution) for p in self._parts])
            cache[resolution] = (weights @ points) / weights.sum()
        return cache[resolution].copy()

    def torque_scale(self, resolution: int = 25) -> float:
        """R: the largest distance from the centre of mass to a vertex of the mesh (mm)."""
        if len(self._parts) == 1:
            return self._parts[0].torque_scale(resolution)
        m = self.mesh(resolution)
        return float(_core.max_radius(m.vertices, m.faces, self.center_of_mass(resolution)))

    def outer_area(self, resolution: int = 25) -> float:
        """Area of the union's outer surface (mm^2), by the same quadrature as the centre of mass."""
        resolution = integer("resolution", resolution, low=4, high=4096)
        _, weights = outer_surface_weights(self._parts, [p.mesh(resolution) for p in self._parts])
        return float(weights.sum())

    def sample_surface(self, count: int, *, seed: int = 0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """`count` points spread by area on the union's outer surface (exactly on the parts' surfaces, none
        inside another part) with their outward unit normals, world frame; deterministic for a seed."""
        from .cloud_sampling import sample_composite

        cloud = sample_composite(self, integer("count", count, low=1, high=10**8), seed=seed)
        return cloud.points, cloud.normals


def outer_surface_weights(parts: tuple[Superquadric, ...] | list[Superquadric],
                          meshes: list[Mesh]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Quadrature of the union's outer surface: the centroids (M, 3) of every face of every part's mesh cut
    into 16 equal sub-triangles, and their areas (M,), zero where the centroid (moved along the ray from
    its part's centre onto the exact surface) lies inside another part (its f < 1 - 1e-9). Sums of weights
    give the outer area, weighted sums its moments."""
    all_points, all_weights = [], []
    for k, m in enumerate(meshes):
        pts, exact, w = surface_quadrature(parts[k], m)
        all_points.append(pts)
        all_weights.append(w * outside_others(parts, k, exact))
    return np.concatenate(all_points), np.concatenate(all_weights)


def surface_quadrature(part: Superquadric, mesh: Mesh) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                                 NDArray[np.float64]]:
    """One part's surface quadrature: the sub-triangle centroids (M, 3) of its mesh (16 per face), the same
    points moved along the ray from its centre onto its exact surface, and their areas (M,)."""
    n = _SUBDIVISIONS
    # barycentric centroids of the n x n sub-triangles: n(n+1)/2 upright and n(n-1)/2 upside down
    bary = [((i + 1 / 3) / n, (j + 1 / 3) / n) for i in range(n) for j in range(n - i)]
    bary += [((i + 2 / 3) / n, (j + 2 / 3) / n) for i in range(n) for j in range(n - i - 1)]
    uv = np.array(bary)
    tri = mesh.vertices[mesh.faces]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)
    pts = (tri[:, None, 0] + uv[None, :, 0, None] * e1[:, None] + uv[None, :, 1, None] * e2[:, None]).reshape(-1, 3)
    # judged on the exact surface: a chord's point lies inside its own part, so inside a coincident one
    d = pts - part.pose[:3, 3]
    d[~np.any(d != 0.0, axis=1)] = (1.0, 0.0, 0.0)
    return pts, part.ray_point(d), np.repeat(area / len(uv), len(uv))


def outside_others(parts: tuple[Superquadric, ...] | list[Superquadric], k: int,
                   points: NDArray[np.float64]) -> NDArray[np.bool_]:
    """True where points (of part k's surface) lie inside no other part (f >= 1 - 1e-9 for every j != k)."""
    keep = np.ones(len(points), dtype=bool)
    for j, other in enumerate(parts):
        if j != k:
            keep &= other.inside_outside(points) >= INSIDE
    return keep
