"""Point clouds: what a depth camera or a scanner gives, and what superquadric recovery consumes.

`load_points(path, units=...)` reads PLY, PCD (ASCII and binary), XYZ/TXT/CSV (x y z [nx ny nz] per row)
and NPY/NPZ ((N, 3) or (N, 6)) into a `PointCloud` in mm, with the file's normals when it has them. Normals
otherwise come from `PointCloud.with_normals()`, estimated by point-cloud-utils (optional extra
"points"): chosen over open3d because it is a small MIT wheel (~10 MB against ~400 MB) that does exactly
the k-nearest-neighbour plane fit needed, while open3d brings a renderer and a GUI stack. A point cloud is
not an object the tester takes; `PointCloud.reconstruct()` makes one only when asked (a convex hull here;
ball pivoting or Poisson through open3d when it is installed).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import finite_array, integer, length_factor

__all__ = ["PointCloud", "load_points"]

POINT_FORMATS = (".ply", ".pcd", ".xyz", ".txt", ".csv", ".pts", ".npy", ".npz")


@dataclass(frozen=True, eq=False)
class PointCloud:
    """Points (N, 3) in mm and, when known, unit normals (N, 3) pointing out of the object."""

    points: NDArray[np.float64]
    normals: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        p = finite_array("points", self.points, shape=(None, 3))
        if len(p) == 0:
            raise ValueError("points must hold at least one point, got 0")
        object.__setattr__(self, "points", p)
        if self.normals is not None:
            n = finite_array("normals", self.normals, shape=(len(p), 3))
            norms = np.linalg.norm(n, axis=1)
            if np.any(norms == 0.0):
                raise ValueError(f"normals must be non-zero, got a zero normal at index {int(np.argmax(norms == 0.0))}")
            object.__setattr__(self, "normals", n / norms[:, None])

    def __len__(self) -> int:
        return len(self.points)

    def __repr__(self) -> str:
        ext = np.ptp(self.points, axis=0).max()
        return f"PointCloud({len(self)} points, extent {ext:.4g} mm, normals={'yes' if self.normals is not None else 'no'})"

    def with_normals(self, neighbours: int = 16, *, toward: Any = None) -> PointCloud:
        """This cloud with normals estimated by point-cloud-utils (a plane fit to each point's `neighbours`
        nearest points) and turned to point away from `toward` (default: the cloud's centroid), i.e. outward
        for a roughly convex object. Needs the optional extra `sqgrasp[points]`."""
        try:
            import point_cloud_utils as pcu
        except ImportError:
            raise ImportError("estimating normals needs point-cloud-utils: pip install 'sqgrasp[points]'") from None
        k = integer("neighbours", neighbours, low=3, high=1000)
        if len(self) < k:
            raise ValueError(f"neighbours = {k} needs at least as many points, got {len(self)}")
        idx, n = pcu.estimate_point_cloud_normals_knn(self.points, k)
        normals = np.zeros_like(self.points)
        normals[np.asarray(idx).ravel()] = n
        missing = ~np.any(normals != 0.0, axis=1)
        c = self.points.mean(axis=0) if toward is None else finite_array("toward", toward, shape=(3,))
        outward = self.points - c
        normals[missing] = outward[missing]  # points the estimator dropped: the radial direction
        normals[np.einsum("ij,ij->i", normals, outward) < 0.0] *= -1.0
        return PointCloud(self.points, normals)

    def reconstruct(self, method: str = "convex_hull", **options: Any) -> Any:
        """A MeshObject made from the points, only when asked: "convex_hull" (scipy; right for convex
        objects, always available), or "ball_pivoting" / "poisson" through open3d when installed."""
        from .mesh import Mesh
        from .objects import MeshObject

        if method == "convex_hull":
            from scipy.spatial import ConvexHull

            hull = ConvexHull(self.points)
            faces = np.asarray(hull.simplices, dtype=np.int64)
            # qhull's simplices have no consistent winding; the core's preparation turns them outward
            return MeshObject(Mesh(self.points, faces), **options)
        if method in ("ball_pivoting", "poisson"):
            return _open3d_reconstruct(self, method, options)
        raise ValueError(f"method = {method!r} is not a reconstruction: allowed 'convex_hull', 'ball_pivoting', 'poisson'")


def _open3d_reconstruct(cloud: PointCloud, method: str, options: dict[str, Any]) -> Any:
    try:
        import open3d as o3d
    except ImportError:
        raise ImportError(f"method = {method!r} needs open3d (pip install open3d); 'convex_hull' needs nothing") from None
    from .mesh import Mesh
    from .objects import MeshObject

    c = cloud if cloud.normals is not None else cloud.with_normals()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(c.points))
    pcd.normals = o3d.utility.Vector3dVector(c.normals)
    if method == "poisson":
        mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=int(options.pop("depth", 8)))
    else:
        spacing = float(np.mean(pcd.compute_nearest_neighbor_distance()))
        radii = o3d.utility.DoubleVector([spacing * f for f in options.pop("radii", (1.5, 3.0, 6.0))])
        mesh = o3d.geometry.TriangleMesh.create_from_point_cloud_ball_pivoting(pcd, radii)
    return MeshObject(Mesh(np.asarray(mesh.vertices), np.asarray(mesh.triangles)), **options)


def load_points(path: str | os.PathLike[str], *, units: str = "mm", scale: float | None = None) -> PointCloud:
    """The point cloud in a PLY, PCD, XYZ/TXT/CSV/PTS or NPY/NPZ file, in mm (coordinates times `scale`, in
    `units`: "mm", "cm" or "m"), with its normals when the file has them. A missing file raises
    FileNotFoundError; an unreadable one or a format not listed raises ValueError naming the file."""
    factor = length_factor(units, scale)
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"path = {str(path)!r} does not exist")
    if not p.is_file():
        raise ValueError(f"path = {str(path)!r} is not a file")
    suffix = p.suffix.lower()
    if suffix not in POINT_FORMATS:
        raise ValueError(f"path = {str(path)!r} has an unsupported extension: allowed {', '.join(POINT_FORMATS)}")
    try:
        pts, nrm = _READERS[suffix](p)
    except (ValueError, OSError, KeyError, IndexError) as e:
        raise ValueError(f"path = {str(path)!r} could not be read as a point cloud: {e}") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"path = {str(path)!r} holds an array of shape {pts.shape}: allowed (N, 3) or (N, 6)")
    if len(pts) == 0:
        raise ValueError(f"path = {str(path)!r} holds no points")
    return PointCloud(pts * factor, nrm)


def _split_columns(a: NDArray[Any], what: str) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 1 and a.size in (3, 6):
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] not in (3, 6):
        raise ValueError(f"{what} has shape {a.shape}: allowed (N, 3) points or (N, 6) points and normals")
    return a[:, :3], (a[:, 3:6] if a.shape[1] == 6 else None)


def _read_text(p: Path) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    delimiter = "," if p.suffix.lower() == ".csv" else None
    a = np.loadtxt(p, delimiter=delimiter, comments="#", ndmin=2)
    if a.shape[1] > 6:  # x y z, then normals, then anything else (colour, intensity)
        a = a[:, :6]
    elif a.shape[1] in (4, 5):
        a = a[:, :3]
    return _split_columns(a, "the text file")


def _read_numpy(p: Path) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    if p.suffix.lower() == ".npz":
        with np.load(p) as z:
            if "points" in z:
                return finite_array("points", z["points"], shape=(None, 3)), (z["normals"] if "normals" in z else None)
            return _split_columns(z[z.files[0]], "the first array of the .npz")
    return _split_columns(np.load(p, allow_pickle=False), "the .npy array")


def _read_ply(p: Path) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    import trimesh

    loaded = trimesh.load(p, process=False)
    pts = np.asarray(loaded.vertices, dtype=np.float64)
    raw = getattr(loaded, "metadata", {}).get("_ply_raw", {}).get("vertex", {}).get("data")
    normals = None
    if raw is not None and raw.dtype.names and {"nx", "ny", "nz"} <= set(raw.dtype.names):
        normals = np.column_stack([raw["nx"], raw["ny"], raw["nz"]]).astype(np.float64)
    return pts, normals


_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("I", 1): "i1",
              ("I", 2): "i2", ("I", 4): "i4", ("U", 8): "u8", ("I", 8): "i8"}


def _read_pcd(p: Path) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """PCD v0.7 (the Point Cloud Library's format): ASCII or binary; binary_compressed is refused."""
    header: dict[str, list[str]] = {}
    with open(p, "rb") as fh:
        while True:
            line = fh.readline()
            if not line:
                raise ValueError("the PCD header has no DATA line")
            text = line.decode("ascii", "replace").strip()
            if not text or text.startswith("#"):
                continue
            key, *vals = text.split()
            header[key.upper()] = vals
            if key.upper() == "DATA":
                break
        body = fh.read()
    fields = header["FIELDS"]
    sizes = [int(s) for s in header["SIZE"]]
    types = header["TYPE"]
    counts = [int(c) for c in header.get("COUNT", ["1"] * len(fields))]
    n = int(header["POINTS"][0]) if "POINTS" in header else int(header["WIDTH"][0]) * int(header["HEIGHT"][0])
    mode = header["DATA"][0].lower()
    names = [f if c == 1 else f"{f}_{k}" for f, c in zip(fields, counts) for k in range(c)]
    if mode == "ascii":
        rows = np.loadtxt(body.decode("ascii").splitlines(), ndmin=2)
        cols = {name: rows[:, i] for i, name in enumerate(names)}
    elif mode == "binary":
        dtype = np.dtype([(f, _PCD_TYPES[(t, s)], (c,) if c > 1 else ()) for f, s, t, c in zip(fields, sizes, types, counts)])
        arr = np.frombuffer(body[: n * dtype.itemsize], dtype=dtype, count=n)
        cols = {f: arr[f] for f in fields}
    else:
        raise ValueError(f"PCD DATA {mode!r} is not supported: allowed ascii, binary")
    pts = np.column_stack([cols["x"], cols["y"], cols["z"]]).astype(np.float64)
    keep = np.all(np.isfinite(pts), axis=1)  # organised clouds mark missing returns with NaN
    normals = None
    if {"normal_x", "normal_y", "normal_z"} <= set(cols):
        normals = np.column_stack([cols["normal_x"], cols["normal_y"], cols["normal_z"]]).astype(np.float64)[keep]
    return pts[keep], normals


_READERS = {".ply": _read_ply, ".pcd": _read_pcd, ".xyz": _read_text, ".txt": _read_text, ".csv": _read_text,
            ".pts": _read_text, ".npy": _read_numpy, ".npz": _read_numpy}
