"""Convex parts for hand links: the tester's exact distance queries see a link part as the convex hull of
its vertices, so every part a hand file carries must be convex. A mesh link becomes its own hull when it
is convex (to within `CONVEX_TOLERANCE` of its volume), or an approximate convex decomposition (CoACD)
otherwise; a decomposition takes seconds, so it is cached on disk keyed by the mesh's bytes and the
parameters.

Parts are (vertices (V, 3), faces (F, 3)) pairs, faces outward, every vertex on the hull."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import finite_array

Part = tuple[NDArray[np.float64], NDArray[np.int32]]

#: A mesh whose volume is within this share of its hull's counts as convex: its hull is used for it.
#: Scanned and CAD meshes of convex links (every collision mesh of the shipped hands) differ from their
#: hull by rounding and tessellation only (at most 0.024 % for the Robotiq 2F-85's inner knuckle).
CONVEX_TOLERANCE = 1e-3

#: Where decompositions are cached: $SQGRASP_CACHE_DIR, else $XDG_CACHE_HOME/sqgrasp, else ~/.cache/sqgrasp.
CACHE_DIR_ENV = "SQGRASP_CACHE_DIR"

MODES = ("auto", "hull", "decompose")


def convex_hull(points: Any, name: str = "points") -> Part:
    """The convex hull of `points` (N, 3) as an outward triangle mesh whose vertices are exactly the hull's
    vertices (the shape hand files need). Raises ValueError naming `name` when the points span no volume."""
    from scipy.spatial import ConvexHull, QhullError

    p = finite_array(name, points, shape=(None, 3))
    if len(p) < 4:
        raise ValueError(f"{name} has {len(p)} points: a convex part needs at least 4 spanning a volume")
    try:
        hull = ConvexHull(p, qhull_options="Qt")
    except QhullError as e:  # flat or degenerate input
        raise ValueError(f"{name} spans no volume (flat or degenerate: {str(e).splitlines()[0]}); "
                         "a convex part needs points in general position") from None
    used = np.unique(hull.simplices)
    remap = np.full(len(p), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    vertices = p[used]
    faces = remap[hull.simplices]
    # Qhull's facet normals point outward; orient each triangle to agree with its facet's normal.
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), hull.equations[:, :3]) < 0
    faces[flip] = faces[flip][:, ::-1]
    return vertices, faces.astype(np.int32)


def cache_dir() -> Path:
    """The folder decompositions are cached in (see CACHE_DIR_ENV); created on first use."""
    if os.environ.get(CACHE_DIR_ENV):
        return Path(os.environ[CACHE_DIR_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "sqgrasp"


def decompose(vertices: Any, faces: Any, *, threshold: float = 0.05, max_parts: int = 16, seed: int = 0,
              cache: bool = True) -> list[Part]:
    """Approximate convex decomposition of a closed mesh with CoACD (the `coacd` package): at most
    `max_parts` convex parts whose concavity is below `threshold` (CoACD's measure, a share of the mesh's
    size). Deterministic for a `seed`; cached on disk (cache_dir()/convex) by the mesh bytes and parameters."""
    v = finite_array("vertices", vertices, shape=(None, 3))
    f = finite_array("faces", faces, dtype=np.int32, shape=(None, 3))
    if not (isinstance(threshold, (int, float)) and 0.01 <= threshold <= 1.0):
        raise ValueError(f"threshold = {threshold!r} is out of range: allowed 0.01 <= threshold <= 1")
    if not (isinstance(max_parts, int) and max_parts >= 1):
        raise ValueError(f"max_parts = {max_parts!r}: allowed an integer >= 1")
    key = hashlib.sha256(v.tobytes() + f.tobytes() + repr((threshold, max_parts, seed)).encode()).hexdigest()
    path = cache_dir() / "convex" / f"{key}.npz"
    if cache and path.is_file():
        with np.load(path) as z:
            return [(z[f"v{i}"], z[f"f{i}"]) for i in range(int(z["count"]))]
    try:
        import coacd
    except ImportError as e:
        raise ImportError("a convex decomposition needs the coacd package: pip install 'sqgrasp[hands]' "
                          "(or ask for the mesh's hull: collision mode 'hull')") from e
    coacd.set_log_level("error")
    pieces = coacd.run_coacd(coacd.Mesh(v, f), threshold=threshold, max_convex_hull=max_parts, seed=seed)
    parts = [convex_hull(np.asarray(pv, dtype=np.float64), "a CoACD part") for pv, _ in pieces]
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, Any] = {"count": np.array(len(parts))}
        for i, (pv, pf) in enumerate(parts):
            arrays[f"v{i}"], arrays[f"f{i}"] = pv, pf
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez(tmp, **arrays)
        os.replace(tmp, path)  # a reader never sees half a file
    return parts


def convex_parts(vertices: Any, faces: Any, mode: str = "auto", *, name: str = "mesh", **decompose_params: Any
                 ) -> list[Part]:
    """Convex parts for a link mesh: mode "hull" its convex hull; "decompose" a CoACD decomposition;
    "auto" (default) the hull when the mesh is closed and convex to within CONVEX_TOLERANCE of its
    volume, else a decomposition. An open mesh has no volume to judge convexity by: "auto" refuses it
    (ValueError) and "hull" takes it as asked."""
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r} is unknown: allowed {', '.join(map(repr, MODES))}")
    v = finite_array(f"{name} vertices", vertices, shape=(None, 3))
    f = finite_array(f"{name} faces", faces, dtype=np.int32, shape=(None, 3))
    hull = convex_hull(v, f"{name} vertices")
    if mode == "hull":
        return [hull]
    if mode == "auto":
        from .mesh import Mesh

        mesh = Mesh(v, f)
        if not mesh.check().ok:
            raise ValueError(f"{name} is not a closed, outward mesh ({mesh.check().problem}): its convexity cannot "
                             "be judged; ask for its convex hull (collision mode 'hull') or repair it")
        hull_volume = Mesh(*hull).volume
        if hull_volume - mesh.volume <= CONVEX_TOLERANCE * hull_volume:
            return [hull]
    return decompose(v, f, **decompose_params)
