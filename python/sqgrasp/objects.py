"""The object abstraction every stage takes: a `GraspObject` (a family of shapes behind one interface),
its hashable, picklable `ObjectSpec`, the registry of families, and `MeshObject` (any triangle mesh).

A GraspObject gives the tester what it needs: a mesh at a resolution (world frame, mm), the centre of
mass torques are taken about and the torque scale R (by default GraspIt!'s: the mesh's area-weighted
surface centroid and the largest distance from it to a vertex, computed by the core exactly as the tester
computes them). Families with surface parameters (superquadrics) also give surface points and normals by
(eta, omega); families with learning features name their versioned `feature_layout`.

An `ObjectSpec` (kind, params, pose) is what sampling chunks, manifests and generation workers carry:
`spec.build()` makes the object through the family registered for `kind`, `object.spec` goes back. A new
family is one new GraspObject subclass with `kind`, `spec`, `from_spec` and `mesh`, registered with
`register_family`; nothing else changes. Built-in families: "superquadric" (sqgrasp.shapes.Superquadric)
and "mesh" (MeshObject).
"""

from __future__ import annotations

import json
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import finite_array
from .mesh import Mesh, area_weighted_points, as_mesh, require_surface

__all__ = ["GraspObject", "MeshObject", "ObjectSpec", "families", "register_family", "rigid_pose"]

_FAMILIES: dict[str, type[GraspObject]] = {}


def register_family(cls: type[GraspObject]) -> type[GraspObject]:
    """Register a GraspObject subclass under its `kind` (usable as a class decorator); returns `cls`."""
    kind = getattr(cls, "kind", None)
    if not isinstance(kind, str) or not kind:
        raise TypeError(f"{cls.__name__}.kind must be a non-empty str, got {kind!r}")
    _FAMILIES[kind] = cls
    return cls


def families() -> dict[str, type[GraspObject]]:
    """The registered families, kind -> class (the built-in ones loaded first)."""
    from . import shapes  # noqa: F401 - registers "superquadric"

    return dict(_FAMILIES)


def rigid_pose(name: str, value: Any) -> NDArray[np.float64] | None:
    """`value` as a rigid 4x4 transform (float64, read-only), or None for None or the exact identity.
    Raises ValueError naming `name` unless it is finite, shaped (4, 4) (or 16 values), has last row
    (0, 0, 0, 1) and an orthonormal rotation (to 1e-9) with determinant +1."""
    if value is None:
        return None
    m = finite_array(name, value)
    if m.shape == (16,):
        m = m.reshape(4, 4)
    if m.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 rigid transform (or its 16 values, row-major), got shape {m.shape}")
    allowed = "a rigid transform: last row (0, 0, 0, 1), rotation orthonormal (|R^T R - I| <= 1e-9), det R = +1"
    if not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
        raise ValueError(f"{name} has last row {m[3].tolist()!r}: allowed {allowed}")
    r = m[:3, :3]
    off = float(np.abs(r.T @ r - np.eye(3)).max())
    if off > 1e-9:
        raise ValueError(f"{name} is not rigid: |R^T R - I| = {off:.3g}, allowed {allowed}")
    det = float(np.linalg.det(r))
    if det <= 0.0:
        raise ValueError(f"{name} is a reflection: det R = {det:.6g}, allowed {allowed}")
    if np.array_equal(m, np.eye(4)):
        return None
    m = m.copy()
    m.setflags(write=False)
    return m


def _canonical(name: str, value: Any) -> Any:
    """A parameter value as hashable, JSON-able Python: numbers as float/int/bool, sequences as tuples."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"params[{name!r}] = {v!r} must be finite")
        return v
    if isinstance(value, (tuple, list, np.ndarray)):
        return tuple(_canonical(name, v) for v in (value.tolist() if isinstance(value, np.ndarray) else value))
    raise TypeError(f"params[{name!r}] must be a number, str, bool, None or a sequence of them, "
                    f"got {type(value).__name__}")


@dataclass(frozen=True)
class ObjectSpec:
    """What an object is, as plain data: its family `kind`, its parameters as (name, value) pairs in the
    family's order (values: numbers, str, None or tuples of them) and its `pose` (16 floats, row-major,
    own frame -> world; None for the identity). Hashable, picklable, comparable; `build()` makes the
    object, `to_json()`/`from_json()` round-trip it through a manifest."""

    kind: str
    params: tuple[tuple[str, Any], ...] = ()
    pose: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        known = families()
        if not isinstance(self.kind, str) or self.kind not in known:
            raise ValueError(f"kind = {self.kind!r} is not an object family: allowed {', '.join(sorted(known))}")
        try:
            pairs = [(n, v) for n, v in (self.params.items() if isinstance(self.params, dict) else self.params)]
        except (TypeError, ValueError):
            raise TypeError(f"params must be (name, value) pairs, got {self.params!r}") from None
        for n, _ in pairs:
            if not isinstance(n, str):
                raise TypeError(f"params names must be str, got {n!r}")
        if len({n for n, _ in pairs}) != len(pairs):
            raise ValueError(f"params names must be distinct, got {[n for n, _ in pairs]!r}")
        object.__setattr__(self, "params", tuple((n, _canonical(n, v)) for n, v in pairs))
        pose = rigid_pose("pose", self.pose)
        object.__setattr__(self, "pose", None if pose is None else tuple(float(x) for x in pose.ravel()))

    def param(self, name: str, default: Any = None) -> Any:
        """The value of parameter `name` (`default` when absent)."""
        return dict(self.params).get(name, default)

    @property
    def family(self) -> type[GraspObject]:
        """The GraspObject class of this kind."""
        return families()[self.kind]

    def pose_matrix(self) -> NDArray[np.float64]:
        """The pose as a 4x4 array (the identity when None)."""
        return np.eye(4) if self.pose is None else np.array(self.pose, dtype=np.float64).reshape(4, 4)

    def build(self) -> GraspObject:
        """The object this spec describes (a fresh one on every call)."""
        return self.family.from_spec(self)

    def stream_key(self) -> str:
        """The text a sampling chunk's random stream is keyed by (the family decides; see GraspObject)."""
        return self.family.stream_key(self)

    def to_json(self) -> dict[str, Any]:
        """{"kind", "params" (a dict in order), "pose" (16 floats or None)}, as JSON reads it back."""
        return json.loads(json.dumps({"kind": self.kind, "params": dict(self.params),
                                      "pose": None if self.pose is None else list(self.pose)}, allow_nan=False))

    @classmethod
    def from_json(cls, data: Any) -> ObjectSpec:
        """The spec `to_json` wrote (lists become tuples again)."""
        if not isinstance(data, dict) or "kind" not in data:
            raise TypeError(f"an object spec must be a dict with 'kind', 'params' and 'pose', got {data!r}")
        return cls(data["kind"], tuple(dict(data.get("params") or {}).items()), data.get("pose"))


class GraspObject(ABC):
    """The interface every stage takes. Subclasses set `kind`, implement `mesh`, `spec` and `from_spec`,
    and register with `register_family`; the rest has defaults. All points are world-frame, in mm."""

    kind: ClassVar[str] = ""
    has_surface_parameters: ClassVar[bool] = False
    """True when surface_point/normal take (eta, omega)."""

    @abstractmethod
    def mesh(self, resolution: int = 25) -> Mesh:
        """The triangle mesh the tester collides with (world frame, mm)."""

    @property
    @abstractmethod
    def spec(self) -> ObjectSpec:
        """The object as an ObjectSpec (`spec.build()` gives an equal object)."""

    @classmethod
    @abstractmethod
    def from_spec(cls, spec: ObjectSpec) -> GraspObject:
        """The object of `spec` (whose kind is this family's)."""

    @classmethod
    def stream_key(cls, spec: ObjectSpec) -> str:
        """The text sampling streams are keyed by: kind, params and pose, exactly (canonical JSON)."""
        return "object=" + json.dumps(spec.to_json(), sort_keys=True, separators=(",", ":"))

    def center_of_mass(self, resolution: int = 25) -> NDArray[np.float64]:
        """The centre torques are taken about (mm): GraspIt!'s default, the mesh's surface centroid."""
        m = self.mesh(resolution)
        return np.asarray(_core.surface_centroid(m.vertices, m.faces))

    def torque_scale(self, resolution: int = 25) -> float:
        """R: the largest distance from the centre of mass to a vertex (mm), as the core computes it."""
        m = self.mesh(resolution)
        return float(_core.max_radius(m.vertices, m.faces, self.center_of_mass(resolution)))

    @property
    def feature_layout(self) -> str | None:
        """The name of this object's learning feature layout (None: no learning features)."""
        return None

    def surface_point(self, eta: Any, omega: Any) -> NDArray[np.float64]:
        """Surface points by parameters (families with has_surface_parameters)."""
        raise TypeError(f"{type(self).__name__} has no surface parameters (eta, omega)")

    def normal(self, eta: Any, omega: Any) -> NDArray[np.float64]:
        """Outward unit normals by parameters (families with has_surface_parameters)."""
        raise TypeError(f"{type(self).__name__} has no surface parameters (eta, omega)")

    def grasp_features(self, points: Any, rolls: Any, spreads: Any) -> NDArray[np.float64]:
        """(N, D) learning features of grasps at world-frame `points`, in `feature_layout`."""
        raise TypeError(f"{type(self).__name__} has no learning features (feature_layout is None)")

    def __reduce__(self) -> tuple[Any, ...]:
        return (_build, (self.spec,))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, GraspObject) and self.spec == other.spec

    def __hash__(self) -> int:
        return hash(self.spec)


def _build(spec: ObjectSpec) -> GraspObject:
    return spec.build()


@register_family
class MeshObject(GraspObject):
    """Any triangle mesh as a grasp object, as people have them (scanned or modelled: open, several pieces,
    a triangle soup, in metres, anywhere in space).

    `mesh` is anything sqgrasp.mesh.as_mesh takes, in its own frame, its coordinates multiplied by `scale`
    (None: 1) and read in `units` ("mm", "cm" or "m"); `pose` (4x4, own frame -> world, mm) places it. The
    surface the tester uses is the mesh prepared by the core (`Mesh.prepared`: duplicate vertices merged,
    degenerate faces dropped, faces turned to agree and face outward); a closed, outward mesh is used as
    it is. `input_report` is what the mesh was, `repairs` what preparing it changed, `notes` what else
    happened on the way in (a scene concatenated, a repair).

    `center`: the centre of mass torques are taken about. "auto" (the default): the centroid of the enclosed
    volume when the surface is closed, the area-weighted surface centroid when it is not (there is no
    volume); "volume" or "surface" to choose; or a point (own frame, in the mesh's units). `center_source`
    says which was used. `torque_scale` R (mm; None: the largest distance from the centre to a vertex).
    Bad input raises ValueError or TypeError; a mesh that cannot be a surface (no faces, NaN or inf, only
    degenerate faces) raises ValueError saying why. `resolution` arguments are ignored: a mesh is what it is.
    """

    kind: ClassVar[str] = "mesh"

    def __init__(self, mesh: Any, *, units: str = "mm", scale: float | None = None, pose: Any = None,
                 center: Any = "auto", torque_scale: float | None = None, notes: Any = ()) -> None:
        from ._validate import length_factor, real

        factor = length_factor(units, scale)
        raw = as_mesh(mesh)
        raw = raw.scaled(factor)
        self.input_report = raw.check()
        require_surface(self.input_report)
        self._local, self.repairs = raw.prepared()
        self.notes: tuple[str, ...] = tuple(str(n) for n in notes)
        self._pose = rigid_pose("pose", pose)
        self._center_request = self._center_arg(center, factor)
        if torque_scale is not None:
            torque_scale = real("torque_scale", torque_scale, low=0.0, low_open=True)
        self._torque_scale = torque_scale
        if self._pose is None:
            self._world = self._local
        else:
            r, t = self._pose[:3, :3], self._pose[:3, 3]
            self._world = Mesh(self._local.vertices @ r.T + t, self._local.faces)
        self._center_local, self.center_source = self._resolve_center()

    @staticmethod
    def _center_arg(center: Any, factor: float) -> Any:
        if isinstance(center, str):
            if center not in ("auto", "volume", "surface"):
                raise ValueError(f"center = {center!r} is not allowed: allowed 'auto', 'volume', 'surface' or a point")
            return center
        if center is None:
            return "auto"
        return tuple((finite_array("center", center, shape=(3,)) * factor).tolist())

    def _resolve_center(self) -> tuple[NDArray[np.float64], str]:
        m, req = self._local, self._center_request
        closed = bool(m.check().ok)
        if not isinstance(req, str):
            return np.array(req, dtype=np.float64), "given"
        if req == "volume" and not closed:
            raise ValueError("center = 'volume' needs a closed mesh: this one is open "
                             f"({m.check().problem}); use 'surface', 'auto' or a point")
        if req == "volume" or (req == "auto" and closed):
            return np.asarray(_core.volume_centroid(m.vertices, m.faces)), "volume"
        return np.asarray(_core.surface_centroid(m.vertices, m.faces)), "surface"

    def __repr__(self) -> str:
        r = self.input_report
        shape = "closed" if self.is_closed else f"open, {r.boundary_edges} boundary edges"
        return (f"MeshObject({len(self._local.faces)} faces, {shape}, {r.components} components, "
                f"extent {float(self._local.extents.max()):.4g} mm, posed={self._pose is not None})")

    @property
    def is_closed(self) -> bool:
        """True when the surface used is a closed, outward solid."""
        return bool(self._local.check().ok)

    def mesh(self, resolution: int = 25) -> Mesh:
        """The prepared surface in the world frame, mm; `resolution` is ignored."""
        return self._world

    def center_of_mass(self, resolution: int = 25) -> NDArray[np.float64]:
        """The centre of mass in the world frame, mm (see the class's `center`)."""
        c = self._center_local
        return c.copy() if self._pose is None else self._pose[:3, :3] @ c + self._pose[:3, 3]

    def torque_scale(self, resolution: int = 25) -> float:
        """The given R, or the largest distance from the centre of mass to a vertex, mm."""
        if self._torque_scale is not None:
            return self._torque_scale
        m = self._world
        return float(_core.max_radius(m.vertices, m.faces, self.center_of_mass()))

    def sample_surface(self, count: int, *, seed: int = 0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """`count` points uniform on the surface (area-weighted faces, uniform in each) with their faces'
        outward unit normals, world frame; deterministic for a seed. The grasps of a mesh start there."""
        from ._validate import integer

        count = integer("count", count, low=0, high=10**9)
        m = self._world
        tri = m.vertices[m.faces]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area = np.linalg.norm(cross, axis=1)
        rng = np.random.default_rng(integer("seed", seed, low=0))
        points, face = area_weighted_points(tri, area, count, rng)
        return points, cross[face] / area[face, None]

    @property
    def spec(self) -> ObjectSpec:
        """kind "mesh": the prepared surface's vertices (flat, row-major, mm) and faces (flat), the centre
        request ("auto", "volume", "surface" or a point in mm) and torque_scale (or None)."""
        return ObjectSpec("mesh", (("vertices", tuple(self._local.vertices.ravel().tolist())),
                                   ("faces", tuple(self._local.faces.ravel().tolist())),
                                   ("center", self._center_request),
                                   ("torque_scale", self._torque_scale)),
                          None if self._pose is None else tuple(self._pose.ravel().tolist()))

    @classmethod
    def from_spec(cls, spec: ObjectSpec) -> MeshObject:
        """The MeshObject of a kind "mesh" spec."""
        v = np.asarray(spec.param("vertices", ()), dtype=np.float64).reshape(-1, 3)
        f = np.asarray(spec.param("faces", ()), dtype=np.int32).reshape(-1, 3)
        return cls(Mesh(v, f), pose=spec.pose, center=spec.param("center", "auto"),
                   torque_scale=spec.param("torque_scale"))
