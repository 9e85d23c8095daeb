"""Objects from files, as people have them: `load_mesh` reads any mesh format trimesh reads (OBJ, STL, PLY,
OFF, GLB/GLTF, DAE, ...), multi-geometry scenes (concatenated, with a note) and the collision geometry of
URDF and SDF object files, converts to mm, and returns a `MeshObject` (any triangle mesh is one).

`repair=True` runs trimesh's repair (merge vertices, fix winding and inversion, fill small holes). Chosen
over pymeshfix (its MeshFix core is GPL) and manifold3d (which refuses the open, non-manifold input a repair
is for): trimesh is already the mesh reader, MIT, and its fixes are local and predictable. A repair is never
silent: what it changed is in the object's notes and a warning.
"""

from __future__ import annotations

import math
import os
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .mesh import Mesh, as_mesh
from .objects import MeshObject

__all__ = ["load_mesh", "read_robot_collision"]

_ROBOT_FORMATS = {".urdf": "urdf", ".sdf": "sdf"}


def load_mesh(source: Any, *, units: str | None = None, scale: float | None = None, repair: bool = False,
              center: Any = "auto", torque_scale: float | None = None, pose: Any = None) -> MeshObject:
    """The object in `source`, a file path (any format trimesh reads; .urdf and .sdf: their collision
    geometry), a trimesh.Trimesh or Scene, a Mesh or a (vertices, faces) pair, as a MeshObject in mm.

    `units`: the source's length unit, "mm", "cm" or "m"; None means metres for URDF and SDF files (their
    formats say so) and mm for everything else. `scale` multiplies the coordinates first. `repair=True`
    fixes winding and fills small holes with trimesh (see the module); `center`, `torque_scale` and
    `pose` are MeshObject's. A missing file raises FileNotFoundError; a file that holds no triangles, a
    point cloud or cannot be read raises ValueError naming it.
    """
    if not isinstance(repair, bool):
        raise TypeError(f"repair must be a bool, got {type(repair).__name__}")
    notes: list[str] = []
    robot = None
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.exists():
            raise FileNotFoundError(f"source = {str(source)!r} does not exist")
        if not path.is_file():
            raise ValueError(f"source = {str(source)!r} is not a file")
        robot = _ROBOT_FORMATS.get(path.suffix.lower())
        if robot is not None:
            mesh, found = read_robot_collision(path)
            notes.append(f"{robot.upper()} collision geometry: {found}")
        else:
            mesh = _read_mesh_file(path, notes)
    else:
        mesh = _from_object(source, notes)
    if units is None:
        units = "m" if robot is not None else "mm"
    if repair:
        mesh = _repair(mesh, notes)
    return MeshObject(mesh, units=units, scale=scale, pose=pose, center=center, torque_scale=torque_scale,
                      notes=notes)


def _read_mesh_file(path: Path, notes: list[str]) -> Mesh:
    import trimesh

    try:
        loaded = trimesh.load(path, process=False)
    except Exception as e:  # trimesh raises many kinds; the user needs the file and the reason
        raise ValueError(f"source = {str(path)!r} could not be read as a mesh: {type(e).__name__}: {e}") from None
    return _from_object(loaded, notes, str(path))


def _from_object(obj: Any, notes: list[str], name: str = "source") -> Mesh:
    import trimesh

    if isinstance(obj, trimesh.Scene):
        meshes = [g for g in obj.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        if not meshes:
            raise ValueError(f"{name} holds no triangle mesh (a scene of {len(obj.geometry)} geometries, none with faces)")
        if len(meshes) > 1:
            notes.append(f"a scene of {len(meshes)} meshes, concatenated in the scene's frame")
        obj = trimesh.util.concatenate(meshes)
    if isinstance(obj, trimesh.PointCloud):
        raise ValueError(f"{name} is a point cloud, not a mesh: read it with sqgrasp.load_points")
    if isinstance(obj, trimesh.Trimesh):
        if len(obj.faces) == 0:
            raise ValueError(f"{name} holds no faces ({len(obj.vertices)} vertices): not a triangle mesh")
        return Mesh(np.asarray(obj.vertices, dtype=np.float64), np.asarray(obj.faces, dtype=np.int64))
    if isinstance(obj, (str, os.PathLike)):
        raise TypeError("a path is read by load_mesh itself")
    return as_mesh(obj, "source")


def _repair(mesh: Mesh, notes: list[str]) -> Mesh:
    import trimesh

    tm = trimesh.Trimesh(mesh.vertices.copy(), mesh.faces.copy(), process=True)
    before = (bool(tm.is_watertight), bool(tm.is_winding_consistent), len(tm.faces))
    trimesh.repair.fix_winding(tm)
    trimesh.repair.fix_inversion(tm)
    filled = trimesh.repair.fill_holes(tm)
    after = (bool(tm.is_watertight), bool(tm.is_winding_consistent), len(tm.faces))
    what = (f"repair (trimesh): watertight {before[0]} -> {after[0]}, winding consistent {before[1]} -> {after[1]}, "
            f"faces {before[2]} -> {after[2]}" + ("" if filled else "; some holes were too large to fill"))
    notes.append(what)
    warnings.warn(f"load_mesh(repair=True) changed the mesh: {what}", UserWarning, stacklevel=3)
    return Mesh(np.asarray(tm.vertices, dtype=np.float64), np.asarray(tm.faces, dtype=np.int64))


# ----------------------------------------------------------------------------------------------------
# URDF and SDF: the collision geometry of an object file, in its own units (metres)


def _rotation_rpy(r: float, p: float, y: float) -> NDArray[np.float64]:
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    # URDF's fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _numbers(text: str | None, count: int, what: str, default: float = 0.0) -> list[float]:
    if text is None or not text.strip():
        return [default] * count
    try:
        values = [float(x) for x in text.split()]
    except ValueError:
        raise ValueError(f"{what} = {text!r} must be {count} numbers") from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what} = {text!r} must be {count} finite numbers")
    return values


def _transform(xyz: list[float], rpy: list[float]) -> NDArray[np.float64]:
    t = np.eye(4)
    t[:3, :3] = _rotation_rpy(*rpy)
    t[:3, 3] = xyz
    return t


def _primitive(kind: str, dims: list[float]) -> Any:
    import trimesh

    if kind == "box":
        return trimesh.creation.box(extents=dims)
    if kind == "sphere":
        return trimesh.creation.icosphere(subdivisions=3, radius=dims[0])
    return trimesh.creation.cylinder(radius=dims[0], height=dims[1], sections=48)


def _mesh_path(base: Path, ref: str, file: Path) -> Path:
    for prefix in ("package://", "model://", "file://"):
        if ref.startswith(prefix):
            ref = ref[len(prefix):]
            break
    candidates = [base / ref] + [base.joinpath(*Path(ref).parts[k:]) for k in range(1, len(Path(ref).parts))]
    for c in candidates:
        if c.is_file():
            return c
    raise FileNotFoundError(f"{file}: the mesh {ref!r} it names is not found beside it")


def _geometry(geo: ET.Element, base: Path, file: Path, sdf: bool) -> Any:
    import trimesh

    mesh = geo.find("mesh")
    if mesh is not None:
        ref = (mesh.findtext("uri") if sdf else mesh.get("filename")) or ""
        scale = _numbers(mesh.findtext("scale") if sdf else mesh.get("scale"), 3, f"{file}: mesh scale", 1.0)
        loaded = trimesh.load(_mesh_path(base, ref.strip(), file), force="mesh", process=False)
        loaded.apply_scale(scale)
        return loaded
    for kind, attrs in (("box", ("size",)), ("sphere", ("radius",)), ("cylinder", ("radius", "length"))):
        el = geo.find(kind)
        if el is None:
            continue
        read = el.findtext if sdf else el.get  # SDF sizes are child elements, URDF's attributes
        dims = [v for a in attrs for v in _numbers(read(a), 3 if a == "size" else 1, f"{file}: {kind} {a}")]
        return _primitive(kind, dims)
    return None


def read_robot_collision(path: str | os.PathLike[str]) -> tuple[Mesh, str]:
    """The collision geometry of a URDF or SDF object file as one mesh in the file's frame and units
    (metres), with a line saying what was found. Links are placed by their joints at zero position (URDF)
    or their poses (SDF); mesh (with scale), box, sphere and cylinder geometry are read; a link without
    collision elements contributes its visual geometry."""
    import trimesh

    file = Path(path)
    sdf = file.suffix.lower() == ".sdf"
    try:
        root = ET.parse(file).getroot()
    except ET.ParseError as e:
        raise ValueError(f"source = {str(file)!r} is not valid XML: {e}") from None
    links = root.findall(".//link")
    if not links:
        raise ValueError(f"source = {str(file)!r} has no <link> elements")
    placed = _link_frames(root, sdf, file)
    parts, used = [], []
    for link in links:
        name = link.get("name", "")
        elements = link.findall("collision") or link.findall("visual")
        for el in elements:
            geo = el.find("geometry")
            if geo is None:
                continue
            g = _geometry(geo, file.parent, file, sdf)
            if g is None or len(g.faces) == 0:
                continue
            if sdf:
                local = _transform(*_sdf_pose(el.findtext("pose"), file))
            else:
                origin = el.find("origin")
                local = _transform(_numbers(None if origin is None else origin.get("xyz"), 3, f"{file}: origin xyz"),
                                   _numbers(None if origin is None else origin.get("rpy"), 3, f"{file}: origin rpy"))
            g = g.copy()
            g.apply_transform(placed.get(name, np.eye(4)) @ local)
            parts.append(g)
            used.append(f"{name}:{el.tag}")
    if not parts:
        raise ValueError(f"source = {str(file)!r} has no collision or visual geometry with faces")
    merged = trimesh.util.concatenate(parts)
    found = f"{len(parts)} geometries ({', '.join(used[:6])}{', ...' if len(used) > 6 else ''})"
    return Mesh(np.asarray(merged.vertices, dtype=np.float64), np.asarray(merged.faces, dtype=np.int64)), found


def _sdf_pose(text: str | None, file: Path) -> tuple[list[float], list[float]]:
    v = _numbers(text, 6, f"{file}: pose")
    return v[:3], v[3:]


def _link_frames(root: ET.Element, sdf: bool, file: Path) -> dict[str, NDArray[np.float64]]:
    frames: dict[str, NDArray[np.float64]] = {}
    if sdf:
        for link in root.findall(".//link"):
            frames[link.get("name", "")] = _transform(*_sdf_pose(link.findtext("pose"), file))
        return frames
    parent_of: dict[str, tuple[str, NDArray[np.float64]]] = {}
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        origin = joint.find("origin")
        t = _transform(_numbers(None if origin is None else origin.get("xyz"), 3, f"{file}: joint origin xyz"),
                       _numbers(None if origin is None else origin.get("rpy"), 3, f"{file}: joint origin rpy"))
        parent_of[child.get("link", "")] = (parent.get("link", ""), t)

    def frame(name: str, depth: int = 0) -> NDArray[np.float64]:
        if name not in parent_of or depth > 1000:
            return np.eye(4)
        p, t = parent_of[name]
        return frame(p, depth + 1) @ t

    for link in root.findall("link"):
        frames[link.get("name", "")] = frame(link.get("name", ""))
    return frames
