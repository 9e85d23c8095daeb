"""Triangle meshes: the object geometry the grasp tester takes, with file input and output through
trimesh (OFF, OBJ, STL, PLY, GLB) and the closedness checks the tester relies on."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import finite_array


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

    def check(self) -> Any:
        """The core's MeshReport: finite, closed, consistently oriented, degenerate faces, signed volume."""
        return _core.check_mesh(self._vertices, self._faces)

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
        """Read a triangle mesh file (anything trimesh reads); duplicate STL vertices are merged."""
        import trimesh
        p = Path(path)
        if not p.is_file():
            raise ValueError(f"path = {str(path)!r} is not a file")
        loaded = trimesh.load(p, force="mesh", process=False)
        if p.suffix.lower() == ".stl":
            loaded.merge_vertices()  # STL stores every triangle's corners separately
        return cls(np.asarray(loaded.vertices, dtype=np.float64), np.asarray(loaded.faces, dtype=np.int32))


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
