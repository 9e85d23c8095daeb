"""Hands from URDF: a URDF (read with yourdfpy, which keeps to the URDF spec and is pure Python) plus a
small side file of what URDF does not say (which joints close and how fast, the approach, materials,
self-collision exceptions) becomes a sqgrasp hand file (JSON, format version 2) that the C++ core builds.

What the conversion does, in the order it does it:
- Takes the subtree below `base_link` (the palm; default the URDF's root link).
- Folds fixed joints: a fixed child's collision geometry joins its parent link's, and the fixed
  transform is multiplied into its children's joint origins (its name disappears from `link_names`).
- Keeps revolute, continuous (as revolute over [-pi, pi]) and prismatic joints with their names, origins,
  axes and limits; every branch leaving the palm is a chain (a branch below the palm is refused for now).
- Metres become millimetres (lengths, prismatic joint values and limits, mesh vertices with their scale).
- Each actuated joint named in the side file's "dofs" becomes a DOF whose value c runs from 0 (open) up;
  the joint's value is `open + c` or `open - c` ("close": "increase" / "decrease"); a `<mimic>` joint
  follows its leader's DOF with the leader's ratio times its multiplier and the matching offset, and
  actuated joints the side file does not name are held where they are open (close velocity 0).
- Collision geometry: boxes, cylinders (32-gon prisms) and spheres (icospheres) as convex parts; meshes as
  their hull when convex, else a CoACD decomposition (sqgrasp.convex_parts), per the side file's
  "collision" mode per link.

The side file, JSON (`<urdf stem>.sqgrasp.json` beside the URDF, or given), all fields optional:

    {"format": "sqgrasp-hand-config", "version": 1, "name": "panda", "base_link": "panda_hand",
     "approach": {"point_m": [0, 0, 0.066], "direction": [0, 0, 1]},
     "dofs": [{"name": "close", "joint": "panda_finger_joint1", "close": "decrease", "open": 0.04,
               "velocity": 1, "type": "breakaway"}],
     "materials": {"default": "plastic", "panda_leftfinger": "rubber"},
     "collision": {"default": "auto", "some_link": "hull"},
     "self_collision": {"rule": "graspit", "disable": [["a", "b"]], "enable": []}}

`open` is in the joint's URDF unit (m or rad; default the limit the joint opens to). A DOF may instead be
a synergy: `{"name": "curl", "joints": {"joint_1.0": 1.0, "joint_2.0": 0.8}, "open": {...}}` drives each
joint at its ratio (value = open + ratio x c, joints of one unit). A DOF named "spread" is the grasp's
spread parameter (as for the Barrett). Default when there is no side file: every actuated
joint a breakaway DOF closing toward its upper limit at velocity 1, materials plastic, approach +z from the
base link's origin.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .convex_parts import MODES, convex_hull, convex_parts

CONFIG_FORMAT = "sqgrasp-hand-config"
MOVING = ("revolute", "continuous", "prismatic")
_MM = 1000.0


def _fail(where: str, what: str) -> None:
    raise ValueError(f"{where}: {what}")


def config_path_for(urdf: Path) -> Path:
    """Where the side file of `urdf` is looked for: `<stem>.sqgrasp.json` beside it."""
    return urdf.with_name(urdf.stem + ".sqgrasp.json")


def read_config(config: Any, urdf: Path) -> dict[str, Any]:
    """The side file as a dict: `config` itself (a dict), the file it names, or the default file beside the
    URDF when `config` is None (an empty dict when there is none)."""
    if isinstance(config, dict):
        return dict(config)
    if config is None:
        path = config_path_for(urdf)
        if not path.is_file():
            return {}
    elif isinstance(config, (str, os.PathLike)):
        path = Path(config)
    else:
        raise TypeError(f"config must be a dict, a path or None, got {type(config).__name__}")
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"config {str(path)!r} cannot be read as JSON: {e}") from None
    if not isinstance(data, dict) or data.get("format", CONFIG_FORMAT) != CONFIG_FORMAT:
        raise ValueError(f"config {str(path)!r} is not a sqgrasp hand config (expected \"format\": {CONFIG_FORMAT!r})")
    return data


def _finite_matrix(where: str, m: Any) -> NDArray[np.float64]:
    t = np.asarray(m, dtype=np.float64)
    if t.shape != (4, 4) or not np.isfinite(t).all():
        _fail(where, f"expected a finite origin (xyz and rpy), got {np.array2string(t, precision=4)}")
    return t


def _step(t: NDArray[np.float64]) -> dict[str, Any]:
    """A 4x4 transform (m) as the hand file's matrix step (mm)."""
    rows = [[float(t[i, 0]), float(t[i, 1]), float(t[i, 2]), float(t[i, 3] * _MM)] for i in range(3)]
    return {"matrix": rows}


def _resolve_mesh(filename: str, urdf: Path) -> Path:
    if filename.startswith("file://"):
        return Path(filename[len("file://"):])
    if filename.startswith("package://"):
        rest = filename[len("package://"):].split("/", 1)[-1]
        for folder in (urdf.parent, *urdf.parent.parents):
            if (folder / rest).is_file():
                return folder / rest
        return urdf.parent / rest
    return (urdf.parent / filename) if not os.path.isabs(filename) else Path(filename)


def _primitive_points(geometry: Any) -> NDArray[np.float64] | None:
    """Points whose hull is the primitive (m, in the collision frame), or None for a mesh."""
    if geometry.box is not None:
        half = np.asarray(geometry.box.size, dtype=np.float64) / 2.0
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    if geometry.cylinder is not None:
        r, h = geometry.cylinder.radius, geometry.cylinder.length
        a = np.linspace(0.0, 2.0 * math.pi, 32, endpoint=False)
        ring = np.column_stack([r * np.cos(a), r * np.sin(a)])
        return np.vstack([np.column_stack([ring, np.full(32, z)]) for z in (-h / 2.0, h / 2.0)])
    if geometry.sphere is not None:
        import trimesh

        return np.asarray(trimesh.creation.icosphere(subdivisions=2, radius=geometry.sphere.radius).vertices)
    return None


def _collision_parts(link: Any, where: str, urdf: Path, mode: str) -> list[tuple[NDArray[np.float64], Any]]:
    """The link's collision elements as convex parts in the link frame, metres (scaled to mm later)."""
    parts = []
    for i, c in enumerate(link.collisions):
        cw = f"{where} collision[{i}]"
        origin = _finite_matrix(cw + " origin", c.origin if c.origin is not None else np.eye(4))
        points = _primitive_points(c.geometry)
        if points is not None:
            pieces = [convex_hull(points, cw)]
        elif c.geometry.mesh is not None:
            import trimesh

            path = _resolve_mesh(c.geometry.mesh.filename, urdf)
            if not path.is_file():
                _fail(cw, f"mesh file {c.geometry.mesh.filename!r} not found (looked at {str(path)!r})")
            mesh = trimesh.load(path, force="mesh", process=True)
            scale = np.ones(3) if c.geometry.mesh.scale is None else np.broadcast_to(c.geometry.mesh.scale, 3)
            pieces = convex_parts(np.asarray(mesh.vertices) * scale, np.asarray(mesh.faces), mode, name=cw)
        else:
            _fail(cw, "has no geometry (expected box, cylinder, sphere or mesh)")
        for v, f in pieces:
            parts.append(((v @ origin[:3, :3].T) + origin[:3, 3], f))
    return parts


class _Tree:
    """The URDF's kinematic tree with the checks a hand needs (every joint's links exist, one parent per
    link, no cycle, finite origins)."""

    def __init__(self, robot: Any, source: str) -> None:
        self.links = {link.name: link for link in robot.links}
        self.joints = {j.name: j for j in robot.joints}
        self.children: dict[str, list[Any]] = {name: [] for name in self.links}
        parent_of: dict[str, str] = {}
        for j in robot.joints:
            where = f"joint {j.name!r}"
            for role, name in (("parent", j.parent), ("child", j.child)):
                if name not in self.links:
                    _fail(where, f"its {role} link {name!r} is not a link of the URDF ({source})")
            if j.child in parent_of:
                _fail(where, f"link {j.child!r} already has the parent joint {parent_of[j.child]!r}: a URDF is a "
                             "tree, one parent joint per link")
            parent_of[j.child] = j.name
            _finite_matrix(where + " origin", j.origin if j.origin is not None else np.eye(4))
            self.children[j.parent].append(j)
        roots = [name for name in self.links if name not in parent_of]
        if not roots:
            _fail(f"URDF {source}", "has a cycle: every link has a parent joint")
        self.root = roots[0]
        # A cycle off the root: links never reached from any root.
        seen: set[str] = set()
        stack = list(roots)
        while stack:
            name = stack.pop()
            seen.add(name)
            stack.extend(j.child for j in self.children[name])
        for name in self.links:
            if name not in seen:
                _fail(f"link {name!r}", f"is on a cycle of joints ({source})")


class _Converter:
    """One URDF + config -> hand file dict."""

    def __init__(self, robot: Any, urdf: Path, config: dict[str, Any], base_link: str | None) -> None:
        self.tree = _Tree(robot, str(urdf))
        self.robot_name = str(robot.name)
        self.urdf = urdf
        self.config = config
        base = base_link if base_link is not None else config.get("base_link", self.tree.root)
        if base not in self.tree.links:
            _fail("base_link", f"{base!r} is not a link of the URDF: allowed {sorted(self.tree.links)}")
        self.base = base
        self.collision = {"default": "auto", **config.get("collision", {})}
        for key, mode in self.collision.items():
            if mode not in MODES:
                _fail(f"config collision.{key}", f"mode {mode!r} is unknown: allowed {', '.join(map(repr, MODES))}")
        self.materials = {"default": "plastic", **config.get("materials", {})}
        self.links_out: list[str] = []

    def _material(self, name: str) -> str:
        return str(self.materials.get(name, self.materials["default"]))

    def _geometry(self, link_name: str, pose: NDArray[np.float64], into: list[Any]) -> None:
        """Adds the link's parts, moved by `pose` (its frame in the kept link's), to `into`; mm."""
        link = self.tree.links[link_name]
        mode = str(self.collision.get(link_name, self.collision["default"]))
        for v, f in _collision_parts(link, f"link {link_name!r}", self.urdf, mode):
            moved = (v @ pose[:3, :3].T + pose[:3, 3]) * _MM
            into.append({"type": "mesh", "vertices": moved.tolist(), "faces": np.asarray(f).tolist()})

    def _fold(self, link_name: str, pose: NDArray[np.float64], parts: list[Any],
              moving: list[tuple[Any, NDArray[np.float64]]]) -> None:
        """Collects a kept link's geometry and that of its fixed descendants (pose: their frame in the kept
        link's); the moving joints below them go to `moving` with the fixed transform above their origin."""
        self._geometry(link_name, pose, parts)
        for j in self.tree.children[link_name]:
            origin = pose @ _finite_matrix(f"joint {j.name!r} origin", j.origin if j.origin is not None else np.eye(4))
            if j.type == "fixed":
                self._fold(j.child, origin, parts, moving)
            elif j.type in MOVING:
                moving.append((j, origin))
            else:
                _fail(f"joint {j.name!r}", f"type {j.type!r} is not supported in a hand: allowed fixed, revolute, "
                                          "continuous, prismatic")

    def _link(self, name: str, parts: list[Any]) -> dict[str, Any]:
        if not parts:
            _fail(f"link {name!r}", "has no collision geometry (nor fixed children with some): a hand link needs "
                                    "at least one collision element to touch anything")
        self.links_out.append(name)
        return {"name": name, "material": self._material(name), "parts": parts}

    def convert(self) -> dict[str, Any]:
        palm_parts: list[Any] = []
        first: list[tuple[Any, NDArray[np.float64]]] = []
        self._fold(self.base, np.eye(4), palm_parts, first)
        palm = self._link(self.base, palm_parts)
        chains_urdf = [self._chain(j, origin) for j, origin in first]
        dofs, joint_dof = self._dofs([j for chain in chains_urdf for j, _, _ in chain])
        chains = []
        for chain in chains_urdf:
            head = chain[0][0]
            joints = [self._joint(j, origin, link, joint_dof) for j, origin, link in chain]
            chains.append({"name": head.name, "base": [], "joints": joints})
        if not chains:
            _fail(f"base_link {self.base!r}", "has no moving joint below it: a hand needs at least one closing DOF")
        return self._hand(palm, dofs, chains)

    def _chain(self, joint: Any, origin: NDArray[np.float64]) -> list[tuple[Any, NDArray[np.float64], Any]]:
        """The serial chain that starts with `joint`: (joint, origin, link dict) per moving joint."""
        out = []
        while True:
            parts: list[Any] = []
            below: list[tuple[Any, NDArray[np.float64]]] = []
            self._fold(joint.child, np.eye(4), parts, below)
            out.append((joint, origin, self._link(joint.child, parts)))
            if not below:
                return out
            if len(below) > 1:
                _fail(f"link {joint.child!r}", f"has {len(below)} moving child joints "
                      f"({', '.join(j.name for j, _ in below)}): sqgrasp's hands branch at the palm only for now")
            joint, origin = below[0]

    def _dofs(self, joints: list[Any]) -> tuple[list[dict[str, Any]], dict[str, tuple[str, float, float]]]:
        """The DOFs and, per joint, (DOF name, ratio, offset) in the joint's unit (mm or rad)."""
        by_name = {j.name: j for j in joints}
        unit = {j.name: (_MM if j.type == "prismatic" else 1.0) for j in joints}
        entries = self.config.get("dofs")
        if entries is None:
            entries = [{"name": j.name, "joint": j.name} for j in joints if j.mimic is None]
        dofs, joint_dof = [], {}
        for i, e in enumerate(entries):
            dof, driven = self._dof(e, f"config dofs[{i}]", by_name, unit)
            for jname, entry in driven.items():
                if jname in joint_dof:
                    _fail(f"config dofs[{i}]", f"joint {jname!r} is driven by DOF {joint_dof[jname][0]!r} already")
                joint_dof[jname] = entry
            dofs.append(dof)
        for j in joints:  # actuated joints not named: held open
            if j.mimic is None and j.name not in joint_dof:
                lo, hi = self._limits(j)
                k = unit[j.name]
                dof = {"name": j.name, "type": "rigid", "close_velocity": 0.0}
                dof.update({"unit": "mm", "min": 0.0, "max": 0.0} if k == _MM else {"min_deg": 0.0, "max_deg": 0.0})
                dofs.append(dof)
                joint_dof[j.name] = (j.name, 1.0, min(max(0.0, lo), hi))
        for j in joints:
            if j.mimic is not None:
                joint_dof[j.name] = self._mimic(j, by_name, joint_dof, unit)
        if not any(d["close_velocity"] > 0 for d in dofs):
            _fail("config dofs", "no DOF closes (every close velocity is 0): a hand needs a closing DOF")
        return dofs, joint_dof

    def _dof(self, e: dict[str, Any], where: str, by_name: dict[str, Any], unit: dict[str, float]
             ) -> tuple[dict[str, Any], dict[str, tuple[str, float, float]]]:
        """One side-file DOF: `"joint": name` (with `"close"` and `"open"`), or a synergy, `"joints": {name:
        ratio}` (each joint's value is its open value + ratio x c, `"open": {name: value}` optional). Returns
        the DOF and (DOF name, ratio, offset) of each joint it drives."""
        if ("joint" in e) == ("joints" in e):
            _fail(where, "expected exactly one of \"joint\" (one joint) and \"joints\" ({joint: ratio}, a synergy)")
        if "joint" in e:
            close = e.get("close", "increase")
            if close not in ("increase", "decrease"):
                _fail(where + ".close", f"{close!r}: allowed 'increase' or 'decrease'")
            ratios = {e["joint"]: 1.0 if close == "increase" else -1.0}
            opens = {} if "open" not in e else {e["joint"]: e["open"]}
            name = str(e.get("name", e["joint"]))
        else:
            ratios, opens = dict(e["joints"]), dict(e.get("open", {}))
            if not ratios:
                _fail(where + ".joints", "expected at least one joint")
            name = str(e.get("name", ""))
            if not name:
                _fail(where + ".name", "a synergy DOF needs a name")
        units = set()
        span = math.inf
        driven = {}
        for jname, ratio in ratios.items():
            jw = f"{where}.joint" if "joint" in e else f"{where}.joints.{jname}"
            if jname not in by_name:
                _fail(jw, f"{jname!r} is not a moving joint of the hand: allowed {sorted(by_name)}")
            j = by_name[jname]
            if j.mimic is not None:
                _fail(jw, f"{jname!r} is a mimic joint; name the joint it follows, {j.mimic.joint!r}")
            r = float(ratio)
            if not (math.isfinite(r) and r != 0.0):
                _fail(jw, f"ratio {ratio!r}: allowed a finite non-zero number")
            lo, hi = self._limits(j)
            k = unit[jname]
            units.add(k)
            open_u = float(opens.get(jname, (lo if r > 0 else hi) / k)) * k
            if not (lo - 1e-9 <= open_u <= hi + 1e-9):
                _fail(f"{where}.open", f"{open_u / k:g} for {jname!r} is outside the joint's limits "
                                       f"[{lo / k:g}, {hi / k:g}]")
            span = min(span, ((hi - open_u) if r > 0 else (open_u - lo)) / abs(r))
            driven[jname] = (name, r, open_u)
        if len(units) > 1:
            _fail(where + ".joints", "mixes prismatic and revolute joints: a DOF is in mm or in rad, not both")
        velocity = float(e.get("velocity", 1.0))
        if not (math.isfinite(velocity) and velocity >= 0.0):
            _fail(where + ".velocity", f"{velocity!r}: allowed a finite number >= 0")
        dof: dict[str, Any] = {"name": name, "type": e.get("type", "breakaway"), "close_velocity": velocity}
        if units == {_MM}:
            dof.update(unit="mm", min=0.0, max=span)
        else:
            dof.update(min_deg=0.0, max_deg=math.degrees(span))
        return dof, driven

    def _mimic(self, j: Any, by_name: dict[str, Any], joint_dof: dict[str, tuple[str, float, float]],
               unit: dict[str, float], depth: int = 0) -> tuple[str, float, float]:
        leader = j.mimic.joint
        if leader not in by_name:
            _fail(f"joint {j.name!r} mimic", f"follows {leader!r}, which is not a moving joint of the hand")
        if depth > len(by_name):
            _fail(f"joint {j.name!r} mimic", "mimic joints follow each other in a cycle")
        if leader not in joint_dof:
            joint_dof[leader] = self._mimic(by_name[leader], by_name, joint_dof, unit, depth + 1)
        dof, ratio, offset = joint_dof[leader]
        m = 1.0 if j.mimic.multiplier is None else float(j.mimic.multiplier)
        o = 0.0 if j.mimic.offset is None else float(j.mimic.offset)
        scale = m * unit[j.name] / unit[leader]  # leader value (its unit) -> this joint's unit
        return dof, ratio * scale, offset * scale + o * unit[j.name]

    def _limits(self, j: Any) -> tuple[float, float]:
        """(lower, upper) of the joint's value in mm or rad."""
        if j.type == "continuous":
            return -math.pi, math.pi
        if j.limit is None or j.limit.lower is None or j.limit.upper is None:
            _fail(f"joint {j.name!r}", "has no <limit lower upper>: a revolute or prismatic hand joint needs limits")
        lo, hi = float(j.limit.lower), float(j.limit.upper)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            _fail(f"joint {j.name!r} limit", f"lower = {lo!r}, upper = {hi!r}: allowed finite lower <= upper")
        k = _MM if j.type == "prismatic" else 1.0
        return lo * k, hi * k

    def _joint(self, j: Any, origin: NDArray[np.float64], link: dict[str, Any],
               joint_dof: dict[str, tuple[str, float, float]]) -> dict[str, Any]:
        dof, ratio, offset = joint_dof[j.name]
        lo, hi = self._limits(j)
        axis = np.asarray(j.axis if j.axis is not None else [1.0, 0.0, 0.0], dtype=np.float64)
        if not (np.isfinite(axis).all() and np.linalg.norm(axis) > 1e-12):
            _fail(f"joint {j.name!r} axis", f"expected a finite non-zero axis, got {axis.tolist()}")
        out: dict[str, Any] = {"name": j.name, "type": "prismatic" if j.type == "prismatic" else "revolute",
                               "origin": [_step(origin)], "axis": axis.tolist(), "dof": dof, "ratio": ratio}
        # The hand file limits q = ratio * DOF; the joint's value is q + offset.
        if j.type == "prismatic":
            out.update(offset=offset, min=lo - offset, max=hi - offset)
        else:
            out.update(offset_deg=math.degrees(offset), min_deg=math.degrees(lo - offset),
                       max_deg=math.degrees(hi - offset))
        out["link"] = link
        return out

    def _hand(self, palm: dict[str, Any], dofs: list[dict[str, Any]], chains: list[dict[str, Any]]) -> dict[str, Any]:
        approach = self.config.get("approach", {})
        point = np.asarray(approach.get("point_m", [0.0, 0.0, 0.0]), dtype=np.float64) * _MM
        sc = self.config.get("self_collision", {})
        return {
            "format": "sqgrasp-hand", "version": 2,
            "name": str(self.config.get("name", self.robot_name)),
            "description": f"converted by sqgrasp from {self.urdf.name} (base link {self.base!r})",
            "units": {"length": "mm", "angle": "deg"},
            "approach": {"point": point.tolist(), "direction": list(approach.get("direction", [0.0, 0.0, 1.0]))},
            "dofs": dofs, "palm": palm, "chains": chains,
            "self_collision": {"rule": sc.get("rule", "graspit"), "enable": sc.get("enable", []),
                               "disable": sc.get("disable", [])},
        }


def hand_file_from_urdf(path: str | os.PathLike[str], *, base_link: str | None = None, config: Any = None
                        ) -> dict[str, Any]:
    """The sqgrasp hand file (a dict, format version 2, mm and degrees) for the URDF at `path`, its subtree
    from `base_link` (default the side file's, else the root), with the side file `config` (a dict, a path,
    or None for `<stem>.sqgrasp.json` beside the URDF). Raises ValueError naming the URDF element or the
    config field that is wrong."""
    try:
        import yourdfpy
    except ImportError as e:
        raise ImportError("reading URDF hands needs yourdfpy: pip install 'sqgrasp[hands]'") from e
    urdf = Path(path)
    if not urdf.is_file():
        raise ValueError(f"path {str(urdf)!r} is not a file")
    cfg = read_config(config, urdf)
    try:
        model = yourdfpy.URDF.load(str(urdf), build_scene_graph=False, load_meshes=False,
                                   load_collision_meshes=False, build_collision_scene_graph=False)
    except Exception as e:  # lxml syntax errors, missing attributes: yourdfpy's own words
        raise ValueError(f"URDF {str(urdf)!r} cannot be read: {e}") from None
    return _Converter(model.robot, urdf, cfg, base_link).convert()
