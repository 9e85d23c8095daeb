"""Fit files: superquadric fits saved as JSON and read back (issue 17).

`save_fit(fit, path, cloud=...)` writes one fitted superquadric (`sqgrasp.fit.superquadric`'s
`SuperquadricFit`) or a multi-part result (an object with `.parts`, a tuple of SuperquadricFit, and
`.labels`, (N,) part index per point, -1 for an outlier) as a versioned JSON file; `load_fit(path)` reads
it back as a `FitRecord` whose `parts` are posed `Superquadric`s (any stage takes them, the tester
included). Everything is in mm:

    {"format": "sqgrasp.fit", "version": 1, "units": "mm",
     "source": {"path": ..., "units": "m", "kind": "points" | "mesh"},      (each may be null)
     "points": N,                 the points fitted
     "parts": [{"e1", "e2", "semi_axes": [a1, a2, a3], "pose": 4x4 rows (own frame -> cloud's frame),
                "residual": RMS radial distance (mm), "inliers": points labelled with this part}, ...],
     "cloud": {"points": M x 3, "labels": M, "of": N, "seed": s} or null}

The cloud is a subsample of at most `max_points` points (picked by `seed`, in input order) with each
point's part label, so a picture of the fit needs no access to the source. The parameters are written
with all their digits (Python's shortest round-trip repr), so a loaded part is bit for bit the fitted
one; the cloud is rounded to 1e-4 mm.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import finite_array, integer, length_factor, real
from .shapes import Superquadric

__all__ = ["FORMAT", "MAX_CLOUD_POINTS", "VERSION", "FitRecord", "as_record", "load_fit", "read_points", "save_fit"]

FORMAT = "sqgrasp.fit"
VERSION = 1
"""The fit-file version this sqgrasp writes and reads (a newer file is refused with a message saying so)."""
MAX_CLOUD_POINTS = 5000
"""Default bound on the cloud points a fit file keeps (about 150 kB of JSON)."""
_SOURCE_KINDS = ("points", "mesh")


@dataclass(frozen=True, eq=False)
class FitRecord:
    """What a fit file holds: the fitted parts and (a subsample of) the cloud with its labels, in mm.

    `parts` are posed Superquadrics (semi-axes in mm, pose: own frame -> the cloud's frame);
    `residuals` (mm) and `inliers` (points labelled with each part) go with them. `cloud` (M, 3) and
    `labels` (M,) (part index, -1 for an outlier) are None when the fit was saved without its points;
    `points` is the number of points fitted (M <= points). `source`, `source_units` and `source_kind`
    ("points" or "mesh") say where the points came from, when known; `path` is the file read, if any."""

    parts: tuple[Superquadric, ...]
    residuals: tuple[float, ...]
    inliers: tuple[int, ...]
    points: int
    cloud: NDArray[np.float64] | None = None
    labels: NDArray[np.int64] | None = None
    source: str | None = None
    source_units: str | None = None
    source_kind: str | None = None
    path: Path | None = None

    @property
    def object(self) -> Any:
        """The fitted object as the tester takes it: the one part itself, or the union of the parts (a
        sqgrasp.composite.CompositeObject)."""
        if len(self.parts) == 1:
            return self.parts[0]
        from .composite import CompositeObject

        return CompositeObject(self.parts)

    @property
    def outliers(self) -> int:
        """Points fitted that no part claims."""
        return self.points - sum(self.inliers)

    def __repr__(self) -> str:
        cloud = "no cloud" if self.cloud is None else f"{len(self.cloud)} of its points"
        src = f" from {self.source!r}" if self.source else ""
        return f"FitRecord({len(self.parts)} part(s), {self.points} points{src}, {cloud})"

    def _repr_mimebundle_(self, include: Any = None, exclude: Any = None) -> dict[str, Any]:
        """Jupyter shows the fit's interactive scene (the surfaces and the cloud), as grasp results do."""
        from .scene import repr_mimebundle

        return repr_mimebundle(self, include, exclude)


def _parts_and_labels(fit: Any) -> tuple[list[Any], NDArray[np.int64]]:
    """(the SuperquadricFits, (N,) labels) of a single fit or of a multi-part result."""
    from .fit import SuperquadricFit

    if isinstance(fit, SuperquadricFit):
        return [fit], np.where(np.asarray(fit.inliers, dtype=bool), 0, -1).astype(np.int64)
    parts = getattr(fit, "parts", None)
    labels = getattr(fit, "labels", None)
    if parts is None or labels is None:
        raise TypeError("fit must be a SuperquadricFit (sqgrasp.fit.superquadric) or a multi-part result with .parts "
                        f"and .labels (sqgrasp.fit.superquadrics), got {type(fit).__name__}")
    parts = list(parts)
    if not parts or not all(isinstance(p, SuperquadricFit) for p in parts):
        raise TypeError("fit.parts must be a non-empty sequence of SuperquadricFit, got "
                        f"{[type(p).__name__ for p in parts] or 'none'}")
    lab = finite_array("fit.labels", labels, dtype=np.int64, ndim=1)
    if len(lab) and (lab.min() < -1 or lab.max() >= len(parts)):
        raise ValueError(f"fit.labels must be part indices -1 (outlier) to {len(parts) - 1}, got values "
                         f"{int(lab.min())} to {int(lab.max())}")
    return parts, lab


def as_record(fit: Any, *, cloud: Any = None, source: str | os.PathLike[str] | None = None,
              source_units: str | None = None, source_kind: str | None = None,
              max_points: int = MAX_CLOUD_POINTS, seed: int = 0) -> FitRecord:
    """The FitRecord of `fit` (a SuperquadricFit, a multi-part result or a FitRecord, returned as it is),
    with at most `max_points` points of `cloud` ((N, 3) mm or a PointCloud: the points that were fitted,
    in the same order as the labels), picked by `seed`. What save_fit writes; scenes and pictures of a fit
    draw it."""
    if isinstance(fit, FitRecord):
        if cloud is not None:
            raise ValueError("cloud is for a fit result; a FitRecord holds its cloud already")
        return fit
    parts, labels = _parts_and_labels(fit)
    max_points = integer("max_points", max_points, low=0, high=10**7)
    seed = integer("seed", seed, low=0, high=2**32 - 1)
    if source_units is not None:
        length_factor(source_units)  # the check and its message
    if source_kind is not None and source_kind not in _SOURCE_KINDS:
        raise ValueError(f"source_kind = {source_kind!r} is not a kind of source: allowed 'points', 'mesh' or None")
    pts = sub_labels = None
    if cloud is not None:
        p = finite_array("cloud", getattr(cloud, "points", cloud), shape=(None, 3))
        if len(p) != len(labels):
            raise ValueError(f"cloud holds {len(p)} points but the fit labels {len(labels)}: pass the points that "
                             "were fitted, in their order")
        keep = np.arange(len(p))
        if len(p) > max_points:
            keep = np.sort(np.random.default_rng(seed).choice(len(p), size=max_points, replace=False))
        pts, sub_labels = np.round(p[keep], 4), labels[keep]
    inliers = tuple(int(np.count_nonzero(labels == k)) for k in range(len(parts)))
    return FitRecord(parts=tuple(f.shape for f in parts), residuals=tuple(float(f.residual) for f in parts),
                     inliers=inliers, points=len(labels), cloud=pts, labels=sub_labels,
                     source=None if source is None else str(source), source_units=source_units,
                     source_kind=source_kind)


def save_fit(fit: Any, path: str | os.PathLike[str], *, cloud: Any = None,
             source: str | os.PathLike[str] | None = None, source_units: str | None = None,
             source_kind: str | None = None, max_points: int = MAX_CLOUD_POINTS, seed: int = 0) -> Path:
    """Write `fit` (a SuperquadricFit, a multi-part result with .parts and .labels, or a FitRecord) to the
    JSON fit file `path` (see the module) and return the path. `cloud` ((N, 3) mm or a PointCloud) is
    the points that were fitted: at most `max_points` of them (picked by `seed`) are kept with their
    labels. `source`, `source_units` ("mm", "cm", "m") and `source_kind` ("points", "mesh") record where
    they came from. A FitRecord is written as it is (its cloud, source and labels)."""
    if isinstance(fit, FitRecord) and (source, source_units, source_kind) != (None, None, None):
        raise ValueError("source, source_units and source_kind are for a fit result; a FitRecord keeps its own")
    rec = as_record(fit, cloud=cloud, source=source, source_units=source_units, source_kind=source_kind,
                    max_points=max_points, seed=seed)
    doc: dict[str, Any] = {
        "format": FORMAT, "version": VERSION, "units": "mm",
        "source": {"path": rec.source, "units": rec.source_units, "kind": rec.source_kind},
        "points": rec.points,
        "parts": [{"e1": float(s.e1), "e2": float(s.e2), "semi_axes": [float(a) for a in s.semi_axes],
                   "pose": s.pose.tolist(), "residual": r, "inliers": n}
                  for s, r, n in zip(rec.parts, rec.residuals, rec.inliers)],
        "cloud": None if rec.cloud is None else {"points": rec.cloud.tolist(), "labels": rec.labels.tolist(),
                                                 "of": rec.points, "seed": seed}}
    out = Path(path)
    out.write_text(json.dumps(doc, allow_nan=False, separators=(",", ":")), encoding="utf-8")
    return out


class _Bad(ValueError):
    """A problem found in a fit file (the caller adds the file's name)."""


def _no_constant(name: str) -> Any:
    raise _Bad(f"it holds {name}, which is not a number JSON allows")


def _get(d: dict[str, Any], key: str, where: str) -> Any:
    if key not in d:
        raise _Bad(f"{where} has no {key!r}")
    return d[key]


def _checked(what: str, check: Any, *args: Any, **kw: Any) -> Any:
    """check(what, ...) with its ValueError/TypeError reported as a problem of the file."""
    try:
        return check(what, *args, **kw)
    except (TypeError, ValueError) as exc:
        raise _Bad(str(exc)) from None


def _read_part(k: int, d: Any, points: int) -> tuple[Superquadric, float, int]:
    where = f"parts[{k}]"
    if not isinstance(d, dict):
        raise _Bad(f"{where} is a {type(d).__name__}, not an object")
    e1 = _checked(f"{where}.e1", real, _get(d, "e1", where))
    e2 = _checked(f"{where}.e2", real, _get(d, "e2", where))
    axes = _checked(f"{where}.semi_axes", finite_array, _get(d, "semi_axes", where), shape=(3,))
    pose = _checked(f"{where}.pose", finite_array, _get(d, "pose", where), shape=(4, 4))
    residual = _checked(f"{where}.residual", real, _get(d, "residual", where), low=0.0)
    inliers = _checked(f"{where}.inliers", integer, _get(d, "inliers", where), low=0, high=points)
    try:
        shape = Superquadric(e1, e2, axes=axes, pose=pose)
    except ValueError as exc:  # its message names e1, e2, axes[i] or pose and what is allowed
        raise _Bad(f"{where}: {exc}") from None
    return shape, residual, inliers


def _read_cloud(c: Any, n_parts: int, points: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    if not isinstance(c, dict):
        raise _Bad(f"cloud is a {type(c).__name__}, not an object or null")
    pts = _get(c, "points", "cloud")
    p = _checked("cloud.points", finite_array, pts if len(pts) else np.zeros((0, 3)), shape=(None, 3))
    lab = _checked("cloud.labels", finite_array, _get(c, "labels", "cloud"), dtype=np.int64, shape=(len(p),))
    if len(lab) and (lab.min() < -1 or lab.max() >= n_parts):
        raise _Bad(f"cloud.labels must be part indices -1 (outlier) to {n_parts - 1}, got values {int(lab.min())} "
                   f"to {int(lab.max())}")
    if len(p) > points:
        raise _Bad(f"cloud holds {len(p)} points, more than the {points} fitted")
    return p, lab


def _read(doc: Any) -> FitRecord:
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise _Bad(f"it is not a sqgrasp fit file (format {got!r}, allowed {FORMAT!r})")
    version = doc.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise _Bad(f"version {version!r} is not a fit-file version (an integer from 1)")
    if version > VERSION:
        raise _Bad(f"it is version {version}, written by a newer sqgrasp: this one reads version {VERSION}")
    if doc.get("units") != "mm":
        raise _Bad(f"units {doc.get('units')!r} are not the fit file's: allowed 'mm'")
    points = _checked("points", integer, _get(doc, "points", "the file"), low=0)
    parts = _get(doc, "parts", "the file")
    if not isinstance(parts, list) or not parts:
        raise _Bad("parts must be a non-empty list of fitted superquadrics")
    read = [_read_part(k, d, points) for k, d in enumerate(parts)]
    if sum(n for _, _, n in read) > points:
        raise _Bad(f"the parts claim {sum(n for _, _, n in read)} inliers, more than the {points} points fitted")
    src = doc.get("source") or {}
    if not isinstance(src, dict):
        raise _Bad(f"source is a {type(src).__name__}, not an object or null")
    units, kind, path = src.get("units"), src.get("kind"), src.get("path")
    if units is not None:
        _checked("source.units", lambda name, u: length_factor(u), units)
    if kind is not None and kind not in _SOURCE_KINDS:
        raise _Bad(f"source.kind {kind!r} is not a kind of source: allowed 'points', 'mesh' or null")
    if path is not None and not isinstance(path, str):
        raise _Bad(f"source.path is a {type(path).__name__}, not a string or null")
    cloud = labels = None
    if doc.get("cloud") is not None:
        cloud, labels = _read_cloud(doc["cloud"], len(read), points)
    return FitRecord(parts=tuple(s for s, _, _ in read), residuals=tuple(r for _, r, _ in read),
                     inliers=tuple(n for _, _, n in read), points=points, cloud=cloud, labels=labels,
                     source=path, source_units=units, source_kind=kind)


def load_fit(path: str | os.PathLike[str]) -> FitRecord:
    """The FitRecord in the fit file `path` (written by save_fit or `sqgrasp fit`). A missing file raises
    FileNotFoundError; anything else wrong (not JSON, not a fit file, a newer version, a missing or
    out-of-range field, NaN) raises ValueError naming the file and what is wrong."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"path = {str(path)!r} does not exist")
    if not p.is_file():
        raise ValueError(f"path = {str(path)!r} is not a file")
    try:
        doc = json.loads(p.read_text(encoding="utf-8"), parse_constant=_no_constant)
        rec = _read(doc)
    except _Bad as exc:
        raise ValueError(f"fit file {str(path)!r}: {exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"fit file {str(path)!r} is not JSON: {exc}") from None
    except RecursionError:
        raise ValueError(f"fit file {str(path)!r} is not a fit file: nested too deeply") from None
    return replace(rec, path=p)


def read_points(path: str | os.PathLike[str], *, units: str | None = None, mesh_points: int = 5000,
                seed: int = 0) -> tuple[str, str, NDArray[np.float64]]:
    """The points to fit in the file `path`, as ("points" or "mesh", the file's units, (N, 3) mm): a point
    cloud's points (sqgrasp.load_points: PLY without faces, PCD, XYZ, ...), or `mesh_points` points spread
    by area on a mesh's surface (sqgrasp.load_mesh: a PLY with faces, OBJ, STL, ..., URDF, SDF), picked
    by `seed`. `units` None means m for URDF/SDF and mm otherwise."""
    from .loading import load_mesh
    from .points import POINT_FORMATS, load_points

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"path = {str(path)!r} {'is not a file' if p.exists() else 'does not exist'}")
    suffix = p.suffix.lower()
    if suffix in POINT_FORMATS and not (suffix == ".ply" and _ply_has_faces(p)):
        units = units or "mm"
        return "points", units, load_points(p, units=units).points
    units = units or ("m" if suffix in (".urdf", ".sdf") else "mm")
    points, _ = load_mesh(p, units=units).sample_surface(integer("mesh_points", mesh_points, low=1), seed=seed)
    return "mesh", units, points


def _ply_has_faces(path: Path) -> bool:
    """Whether a PLY file's header declares faces (a mesh) rather than vertices alone (a point cloud)."""
    with open(path, "rb") as fh:
        for _ in range(200):  # a header is a few dozen lines; a file without end_header is the reader's problem
            raw = fh.readline(4096)
            words = raw.decode("ascii", "replace").split()
            if not raw or words[:1] == ["end_header"]:
                break
            if words[:2] == ["element", "face"] and len(words) > 2 and words[2].isdigit():
                return int(words[2]) > 0
    return False
