"""Triangle meshes: the object geometry the grasp tester takes, with file input and output through
trimesh (OFF, OBJ, STL, PLY, GLB, ...), the core's report of what a mesh is (closed or not, pieces, rims,
degenerate faces) and its preparation of any triangle soup into the surface the tester uses."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import finite_array, real


class Mesh:
    """An indexed triangle mesh in millimetres: `vertices` (V, 3) float64 and `faces` (F, 3) int32,
    faces counter-clockwise seen from outside."""

    def __init__(self, vertices: Any, faces: Any) -> None:
        v = finite_array("vertices", vertices, shape=(None, 3))
        f = finite_array("faces", faces, dtype=np.int32, shape=(None, 3))
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError(f"faces index vertices out of range: indices span [{f.min()}, {f.max()}], "
                             f"allowed [0, {len(v) - 1}]")
        v.setflags(write=False)
        f.setflags(write=False)
        self._vertices: NDArray[np.float64] = v
        self._faces: NDArray[np.int32] = f
        self._report: Any = None  # the arrays are read-only, so the check is made once

    @property
    def vertices(self) -> NDArray[np.float64]:
        """(V, 3) float64 vertex positions, mm (read-only)."""
        return self._vertices

    @property
    def faces(self) -> NDArray[np.int32]:
        """(F, 3) int32 vertex indices (read-only)."""
        return self._faces

    def __repr__(self) -> str:
        return f"Mesh({len(self._vertices)} vertices, {len(self._faces)} faces)"

    def __getstate__(self) -> dict[str, Any]:
        # the arrays only: the cached report and core objects are rebuilt where the mesh lands
        return {"_vertices": self._vertices, "_faces": self._faces}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._report = None

    def check(self) -> Any:
        """The core's MeshReport: `ok` (a closed, outward solid), `usable` (a surface at all: finite, at least
        one non-degenerate face), `closed`, `consistently_oriented`, `components`, `boundary_edges`,
        `nonmanifold_edges`, `degenerate_faces`, `signed_volume` (mm^3), `faces`, `vertices`, and
        `problem` (the first property short of `ok`, in words)."""
        if self._report is None:
            self._report = _core.check_mesh(self._vertices, self._faces)
        return self._report

    def prepared(self, merge_tolerance: float | None = None) -> tuple[Mesh, Any]:
        """The surface the tester uses and what was changed to get it: (mesh, SurfaceRepairs). Vertices within
        `merge_tolerance` mm (None: 1e-6 of the bounding-box diagonal) are merged, degenerate faces and unused
        vertices dropped, faces turned to agree with their neighbours and face outward. A closed, outward
        mesh comes back as it is. Raises ValueError when the mesh cannot be a surface."""
        tol = -1.0 if merge_tolerance is None else real("merge_tolerance", merge_tolerance, low=0.0)
        try:
            v, f, repairs = _core.prepare_surface(self._vertices, self._faces, tol)
        except ValueError as e:
            raise ValueError(f"mesh cannot be a surface: {e}") from None
        return (self if self.check().ok else Mesh(v, f)), repairs

    def scaled(self, factor: float) -> Mesh:
        """The mesh with every coordinate multiplied by `factor` (> 0); itself when the factor is 1."""
        factor = real("factor", factor, low=0.0, low_open=True)
        return self if factor == 1.0 else Mesh(self._vertices * factor, self._faces)

    @property
    def extents(self) -> NDArray[np.float64]:
        """Size of the axis-aligned bounding box along x, y, z (mm)."""
        return np.ptp(self._vertices, axis=0) if len(self._vertices) else np.zeros(3)

    @property
    def volume(self) -> float:
        """Signed volume, mm^3 (positive for a closed outward mesh)."""
        return float(self.check().signed_volume)

    @property
    def is_closed(self) -> bool:
        """True when every edge is shared by exactly two faces, consistently oriented, outward."""
        return bool(self.check().ok)

    def centroid(self) -> NDArray[np.float64]:
        """Area-weighted surface centroid (GraspIt!'s default centre of gravity)."""
        return np.asarray(_core.surface_centroid(self._vertices, self._faces))

    def max_radius(self, center: Any = None) -> float:
        """Largest distance from `center` (default: the surface centroid) to a vertex, mm."""
        c = self.centroid() if center is None else finite_array("center", center, shape=(3,))
        return float(np.sqrt(((self._vertices - c) ** 2).sum(axis=1).max()))

    def to_trimesh(self) -> Any:
        """A trimesh.Trimesh of the same vertices and faces (no processing)."""
        import trimesh
        return trimesh.Trimesh(vertices=self._vertices.copy(), faces=self._faces.copy(), process=False)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the mesh; the format follows the extension (.off, .obj, .stl, .ply, .glb)."""
        p = Path(path)
        if p.suffix.lower() not in {".off", ".obj", ".stl", ".ply", ".glb"}:
            raise ValueError(f"path = {str(path)!r} has an unsupported extension: allowed .off, .obj, .stl, .ply, .glb")
        p.parent.mkdir(parents=True, exist_ok=True)
        self.to_trimesh().export(p)
        return p

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Mesh:
        """Read a triangle mesh file (anything trimesh reads) as it is, in the file's own units; duplicate STL
        vertices are merged. `sqgrasp.load_mesh` is the user's entry (units, scenes, URDF, repair)."""
        import trimesh
        p = Path(path)
        if not p.exists():
            raise FileNotFoundError(f"path = {str(path)!r} does not exist")
        if not p.is_file():
            raise ValueError(f"path = {str(path)!r} is not a file")
        loaded = trimesh.load(p, force="mesh", process=False)
        if p.suffix.lower() == ".stl":
            loaded.merge_vertices()  # STL stores every triangle's corners separately
        return cls(np.asarray(loaded.vertices, dtype=np.float64), np.asarray(loaded.faces, dtype=np.int32))


def require_surface(report: Any) -> None:
    """Raise ValueError saying why, unless the MeshReport `report` describes something that can be a surface
    (finite, valid indices, at least one non-degenerate face)."""
    if report.usable:
        return
    if not report.finite or not report.indices_valid:
        why = report.problem
    elif report.faces == 0:
        why = "no faces"
    else:
        why = f"all {report.faces} faces are degenerate (zero area or a repeated vertex)"
    raise ValueError(f"mesh cannot be a surface: {why}")


def as_mesh(obj: Any, name: str = "mesh") -> Mesh:
    """Accept a Mesh, a (vertices, faces) pair, a trimesh.Trimesh or a file path and return a Mesh."""
    if isinstance(obj, Mesh):
        return obj
    if isinstance(obj, (str, os.PathLike)):
        return Mesh.load(obj)
    if hasattr(obj, "vertices") and hasattr(obj, "faces"):
        return Mesh(np.asarray(obj.vertices), np.asarray(obj.faces))
    if isinstance(obj, (tuple, list)) and len(obj) == 2:
        return Mesh(obj[0], obj[1])
    raise TypeError(f"{name} must be a Mesh, a (vertices, faces) pair, a trimesh.Trimesh or a file path, "
                    f"got {type(obj).__name__}")


def area_weighted_points(tri: NDArray[np.float64], area: NDArray[np.float64], count: int,
                         rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """`count` points spread uniformly by area over the triangles `tri` (T, 3, 3) of areas `area` (T,),
    and the triangle each lies in: a triangle picked by area, then a uniform point in it (the unit square's
    far half folded back)."""
    face = rng.choice(len(area), size=count, p=area / area.sum())
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    t = tri[face]
    return t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0]), face
