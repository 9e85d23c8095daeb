"""The grasp tester: GraspIt!'s kinematic test of a Barrett-hand grasp on any triangle mesh.

Place the palm on the surface (approach = -normal), back off until the open hand is clear, approach
until the first contact, close the fingers with breakaway until each is stopped, collect the contacts
and score them with the Ferrari-Canny L1 epsilon. One C++ call per batch; the GIL is released.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import LENGTH_UNITS, as_float, as_int, available_cores, finite_array, integer, length_factor, real
from .mesh import Mesh, as_mesh, require_surface

STATUS_NAMES: tuple[str, ...] = tuple(
    name for name, _ in sorted(_core.GraspStatus.__members__.items(), key=lambda kv: int(kv[1])))
"""Status code -> name, as stored in datasets and batch results (the core's GraspStatus, in code order):
ok, no_contact (the approach missed the object), start_in_collision, invalid_input, step_limit, and
no_finger_contact (the hand closed on nothing graspable: only the palm touches)."""

MATERIALS: tuple[str, ...] = tuple(_core.material_names())
"""GraspIt!'s materials, in its friction table's order (from the core)."""

_CORE_DEFAULTS = _core.TesterOptions()


def _renamed(old: str, new: str) -> None:
    warnings.warn(f"{old} is deprecated: use {new} (the hand's rigid parts are links)", DeprecationWarning,
                  stacklevel=3)


@dataclass(frozen=True)
class TesterOptions:
    """The grasp tester's options, mirroring the C++ struct sqgrasp::TesterOptions; every default is read
    from it, so C++ and Python cannot disagree. Lengths in mm. `core()` validates and converts."""

    contact_threshold: float = _CORE_DEFAULTS.contact_threshold  # links closer than this touch
    start_distance: float = _CORE_DEFAULTS.start_distance  # the palm starts this far out along the normal
    backoff_step: float = _CORE_DEFAULTS.backoff_step  # per back-off step when the start pose collides
    max_backoff: float = _CORE_DEFAULTS.max_backoff  # beyond it: start_in_collision
    merge_distance: float = _CORE_DEFAULTS.merge_distance  # GraspIt!'s duplicate-contact radius
    cone_edges: int = _CORE_DEFAULTS.cone_edges  # friction pyramid edges
    compute_quality: bool = _CORE_DEFAULTS.compute_quality
    compute_volume: bool = _CORE_DEFAULTS.compute_volume
    max_iterations: int = _CORE_DEFAULTS.max_iterations  # cap per sweep
    reference_distances: bool = _CORE_DEFAULTS.reference_distances  # FCL's distances (the slow reference)

    def core(self) -> Any:
        """The validated _core.TesterOptions: types are converted here, ranges are the core's rules
        (`sqgrasp::validate(TesterOptions)`), so C++ and Python accept the same options."""
        opt = _core.TesterOptions()
        for name in ("contact_threshold", "start_distance", "backoff_step", "max_backoff", "merge_distance"):
            setattr(opt, name, as_float(name, getattr(self, name)))
        for name in ("cone_edges", "max_iterations"):
            setattr(opt, name, as_int(name, getattr(self, name)))
        for name in ("compute_quality", "compute_volume", "reference_distances"):
            setattr(opt, name, bool(getattr(self, name)))
        opt.validate()
        return opt


@dataclass(frozen=True)
class GraspResult:
    """One grasp's outcome. Contacts lie on the object (object frame, mm) with normals into it."""

    status: str
    quality: float
    volume: float
    contact_positions: NDArray[np.float64]
    contact_normals: NDArray[np.float64]
    contact_mu: NDArray[np.float64]
    contact_links: NDArray[np.int32]
    links_in_contact: tuple[str, ...]
    dofs: NDArray[np.float64]
    joints: NDArray[np.float64]
    breakaway: NDArray[np.bool_]
    palm_pose: NDArray[np.float64]
    approach_distance: float
    backoff: float
    min_gap: float
    times: dict[str, float] = field(default_factory=dict)
    spread: float = 0.0
    tester: Any = field(default=None, repr=False, compare=False)  # the GraspTester that produced it

    @property
    def contact_bodies(self) -> NDArray[np.int32]:
        """Deprecated name of `contact_links` (sqgrasp says "link" for a hand's rigid parts)."""
        _renamed("GraspResult.contact_bodies", "contact_links")
        return self.contact_links

    @property
    def status_code(self) -> int:
        """The status as its code into STATUS_NAMES, as a BatchResult's `status` holds it."""
        return STATUS_NAMES.index(self.status)

    @property
    def ok(self) -> bool:
        """True when the grasp ran to the end (approach touched, fingers closed, a finger touches)."""
        return self.status == "ok"

    @property
    def num_contacts(self) -> int:
        """Number of contact points."""
        return len(self.contact_positions)


@dataclass(frozen=True)
class BatchResult:
    """Results of `GraspTester.test_many` as arrays over the N grasps (row i is grasp i).

    - status (N,) int32: codes into STATUS_NAMES (0 ok, 1 no_contact, 2 start_in_collision, 3 invalid_input,
      4 step_limit, 5 no_finger_contact); `status_names` gives them as names. A bad request is recorded as
      invalid_input and the batch goes on.
    - quality (N,) epsilon and volume (N,) (0 where the grasp is not force closure; volume 0 unless the
      tester computes it).
    - num_contacts (N,); link_mask (N,) uint64, a bit per hand link: bit b set when link b
      (`hand.link_names[b]`, the palm is 0) touches; `links_in_contact(i)` gives grasp i's names.
    - dofs (N, D) final DOF values, joints (N, J) joint values, breakaway (N, chains): rad (mm for a DOF in
      mm, `hand.dof_units`, and a prismatic joint, `hand.joint_types`).
    - palm_pose (N, 4, 4) final palm pose in the object frame (mm); approach_distance (N,) mm travelled;
      min_gap (N,) mm; times (N, stages) seconds per stage.
    - contacts: only with `test_many(..., contacts=True)` (None otherwise): flat arrays over all the
      batch's contacts, "grasp" (which row), "position" (M, 3) mm on the object, "normal" (M, 3) into the
      object, "mu", "gap" mm and "link" (hand link index).
    - held (N,) bool, dyn_outcome (N,) str (sqgrasp.dynamics.OUTCOME_NAMES: held, slipped, lost_contact,
      unstable_start, not_run) and dyn_displacement (N,) mm: only with `test_many(..., validate=...)`
      (None otherwise): the dynamic validation of the ok grasps (the others False, "not_run" and NaN);
      `dynamics` is the whole sqgrasp.dynamics.DynamicsResult (phases, rotations, options).
    """

    status: NDArray[np.int32]
    quality: NDArray[np.float64]
    volume: NDArray[np.float64]
    num_contacts: NDArray[np.int32]
    link_mask: NDArray[np.uint64]
    dofs: NDArray[np.float64]
    joints: NDArray[np.float64]
    breakaway: NDArray[np.bool_]
    palm_pose: NDArray[np.float64]
    approach_distance: NDArray[np.float64]
    min_gap: NDArray[np.float64]
    times: NDArray[np.float64]
    contacts: dict[str, NDArray[Any]] | None = None
    link_names: tuple[str, ...] = ()
    held: NDArray[np.bool_] | None = None
    dyn_outcome: NDArray[np.str_] | None = None
    dyn_displacement: NDArray[np.float64] | None = None
    dynamics: Any = None  # the sqgrasp.dynamics.DynamicsResult behind held / dyn_* (None without validate)
    tester: Any = field(default=None, repr=False, compare=False)  # the GraspTester that produced it

    def __len__(self) -> int:
        return len(self.status)

    def links_in_contact(self, i: int) -> tuple[str, ...]:
        """Names of the hand links grasp i touches (decoded from link_mask[i])."""
        i = integer("i", i, low=-len(self), high=len(self) - 1)
        mask = int(self.link_mask[i])
        return tuple(name for b, name in enumerate(self.link_names) if (mask >> b) & 1)

    @property
    def bodies_in_contact(self) -> NDArray[np.uint64]:
        """Deprecated name of `link_mask` (sqgrasp says "link" for a hand's rigid parts)."""
        _renamed("BatchResult.bodies_in_contact", "link_mask")
        return self.link_mask

    @property
    def status_names(self) -> list[str]:
        """Status of each grasp as a name."""
        return [STATUS_NAMES[s] for s in self.status]

    def row(self, i: int) -> Any:
        """Grasp i as a `sqgrasp.viz.GraspView` (the hand, object, final pose, contacts when the batch has
        them): pictures and scenes take it, and in Jupyter it shows its 3-D scene by itself."""
        from .viz import grasp_view

        return grasp_view(self, i)


class GraspTester:
    """A grasp tester bound to one hand and one object (collision structures built once).

    Parameters
    ----------
    hand : sqgrasp.Hand (e.g. `sqgrasp.barrett_hand()`)
    mesh : the object: a GraspObject (a Superquadric, a MeshObject from `sqgrasp.load_mesh`, ...), or a bare
        Mesh, (vertices, faces) pair, trimesh.Trimesh or mesh file path. Any triangle mesh works (open, a
        soup, several pieces): the core prepares its surface (`mesh_report` is what it was, `repairs` what
        changed). A bare mesh is GraspIt!'s object: torques about its area-weighted surface centroid.
    units : the bare mesh's length unit, "mm" (default), "cm" or "m"; a GraspObject is in mm already.
        A warning says when the object's largest extent is outside what the hand can grasp (10-1,000 mm for
        the Barrett hand), with the units that would fix it.
    object_material : one of MATERIALS (the paper: "metal").
    contact_threshold : mm; links closer than this touch (GraspIt!'s 0.2).
    start_distance : mm the palm starts out along the normal (50, as the GraspIt! reference runs).
    compute_volume : also compute the wrench-space volume (a full 6-D hull; slower).
    reference_distances : measure gaps with FCL's mesh distance (the original, slower path) instead of
        the exact convex-part queries; the results agree (benchmarks and equivalence tests use it).
    """

    def __init__(self, hand: Any, mesh: Any, object_material: str = "metal", *, units: str = "mm",
                 contact_threshold: float = TesterOptions.contact_threshold,
                 start_distance: float = TesterOptions.start_distance,
                 max_backoff: float = TesterOptions.max_backoff, cone_edges: int = TesterOptions.cone_edges,
                 compute_quality: bool = TesterOptions.compute_quality,
                 compute_volume: bool = TesterOptions.compute_volume,
                 reference_distances: bool = TesterOptions.reference_distances) -> None:
        opt = TesterOptions(contact_threshold=contact_threshold, start_distance=start_distance, max_backoff=max_backoff,
                            cone_edges=cone_edges, compute_quality=compute_quality, compute_volume=compute_volume,
                            reference_distances=reference_distances)
        from .objects import GraspObject

        factor = length_factor(units)
        if isinstance(mesh, GraspObject):
            if factor != 1.0:
                raise ValueError(f"units = {units!r} does not apply to a GraspObject (already in mm): give the "
                                 "units where the object is made (MeshObject(..., units=...), load_mesh(..., units=...))")
            self._setup(hand, mesh.mesh(), object_material, opt, mesh)
        else:
            self._setup(hand, as_mesh(mesh).scaled(factor), object_material, opt, None)

    def _setup(self, hand: Any, mesh: Mesh, object_material: str, options: TesterOptions, obj: Any,
               resolution: int = 25) -> None:
        core_hand = getattr(hand, "_core", None)
        if core_hand is None:
            raise TypeError(f"hand must be a sqgrasp.Hand (e.g. sqgrasp.barrett_hand()), got {type(hand).__name__}")
        if not isinstance(object_material, str) or object_material not in MATERIALS:
            raise ValueError(f"object_material = {object_material!r} is not a material: allowed {', '.join(MATERIALS)}")
        self.hand = hand
        self.mesh: Mesh = mesh
        self.object: Any = obj  # the GraspObject (None when built from a bare mesh)
        report = self.mesh.check()
        require_surface(report)
        self.mesh_report: Any = getattr(obj, "input_report", report)
        """What the object's mesh was when it came in (the core's MeshReport)."""
        opt = options.core()
        self.object_material = object_material
        self._core = _core.GraspTester(core_hand, _core_object(mesh, obj, object_material, resolution), opt)
        self.repairs: Any = self._core.object.repairs
        """What preparing the surface changed (the core's SurfaceRepairs; all zero for a closed, outward mesh)."""
        if not report.ok and obj is None:  # the core prepared the surface: this is the mesh it uses
            self.mesh = Mesh(self._core.object.vertices, self._core.object.faces)
        _warn_if_out_of_scale(hand, self.mesh)

    @classmethod
    def for_object(cls, hand: Any, obj: Any, resolution: int = 25, object_material: str = "metal",
                   **options: Any) -> GraspTester:
        """A tester on the GraspObject `obj` (sqgrasp.objects): its mesh at `resolution`, its centre of mass
        and torque scale R; `options` are the keyword options of GraspTester. For a superquadric this is
        GraspTester(hand, obj.mesh(resolution), ...) exactly (the same centre and R, bit for bit)."""
        from .objects import GraspObject

        if not isinstance(obj, GraspObject):
            raise TypeError(f"obj must be a sqgrasp.objects.GraspObject (e.g. a Superquadric or a MeshObject), "
                            f"got {type(obj).__name__}")
        resolution = integer("resolution", resolution, low=4, high=4096)
        unknown = sorted(set(options) - set(TesterOptions.__dataclass_fields__))
        if unknown:
            raise TypeError(f"GraspTester.for_object got unknown options {unknown}: allowed "
                            f"{', '.join(TesterOptions.__dataclass_fields__)}")
        self = cls.__new__(cls)
        self._setup(hand, obj.mesh(resolution), object_material, TesterOptions(**options), obj, resolution)
        return self

    @property
    def object_is_solid(self) -> bool:
        """True when the surface used is closed and outward; on any other, contact normals are taken from the
        side the hand touches."""
        return bool(self._core.object.solid)

    @property
    def distance_backend(self) -> str:
        """Which distances the tester measures: 'exact_parts' (GJK on each convex part of a link against the
        object's box tree, the default) or 'fcl_reference' (FCL's mesh distance, reference_distances=True)."""
        return str(self._core.distance_backend)

    @property
    def object_center(self) -> NDArray[np.float64]:
        """The object's centre of mass torques are taken about (default: the area-weighted surface
        centroid), mm."""
        return np.asarray(self._core.object.center)

    @property
    def object_max_radius(self) -> float:
        """The torque scale R (default: the largest centre-to-vertex distance), mm."""
        return float(self._core.object.torque_scale)

    def _wrap(self, r: Any, spread: float) -> GraspResult:
        c = r.contacts
        names = self.hand.link_names
        links = np.asarray(c["link"], dtype=np.int32)
        in_contact = tuple(names[b] for b in range(len(names)) if (int(r.link_mask) >> b) & 1)
        return GraspResult(
            status=r.status_name, quality=float(r.quality), volume=float(r.volume),
            contact_positions=np.asarray(c["position"]), contact_normals=np.asarray(c["normal"]),
            contact_mu=np.asarray(c["mu"]), contact_links=links, links_in_contact=in_contact,
            dofs=np.asarray(r.dofs), joints=np.asarray(r.joints), breakaway=np.asarray(r.breakaway, dtype=bool),
            palm_pose=np.asarray(r.palm_pose), approach_distance=float(r.approach_distance),
            backoff=float(r.backoff), min_gap=float(r.min_gap), times=dict(r.times), spread=spread, tester=self)

    def test(self, point: Any, normal: Any, roll: float, spread: float) -> GraspResult:
        """Test one grasp at surface `point` with outward unit `normal`, `roll` and `spread` (rad)."""
        p = finite_array("point", point, shape=(3,))
        n = finite_array("normal", normal, shape=(3,))
        norm = float(np.linalg.norm(n))
        if abs(norm - 1.0) > 1e-6:
            raise ValueError(f"normal must be a unit vector, got |normal| = {norm:g}")
        roll = real("roll", roll)
        spread = real("spread", spread, low=-np.pi, high=np.pi)
        return self._wrap(self._core.test(p, n, roll, spread), spread)

    def test_pose(self, palm_pose: Any, spread: float) -> GraspResult:
        """Test a grasp from a palm pose (4x4, object frame, mm): approach along its +z, then close."""
        pose = finite_array("palm_pose", palm_pose, shape=(4, 4))
        spread = real("spread", spread, low=-np.pi, high=np.pi)
        return self._wrap(self._core.test_pose(pose, spread), spread)

    def test_many(self, points: Any, normals: Any, rolls: Any, spreads: Any, *, threads: int | None = None,
                  contacts: bool = False, validate: Any = None) -> BatchResult:
        """Test N grasps in one C++ call on `threads` threads (None: all cores); identical results for
        any thread count. With `contacts=True` the contact points come back flat, with a `grasp` index.

        validate : None (the default: the kinematic test only, results exactly as without it), a protocol
            name ("six_axis", "lift" or "shake", see `validate`), a sqgrasp.dynamics.DynamicsOptions or a dict of its fields:
            the ok grasps are then validated in Bullet on the same threads and the batch's `held`,
            `dyn_outcome` and `dyn_displacement` are filled in (False, "not_run", NaN for the others).
            Checked before any grasp is tested.
        """
        from .dynamics import OUTCOME_NAMES, as_options, validate_arrays

        dyn_options = as_options(validate, "validate")
        p = finite_array("points", points, shape=(None, 3))
        n = finite_array("normals", normals, shape=(len(p), 3))
        r = finite_array("rolls", rolls, shape=(len(p),))
        s = finite_array("spreads", spreads, shape=(len(p),))
        if len(p):
            norms = np.linalg.norm(n, axis=1)
            bad = np.abs(norms - 1.0) > 1e-6
            if np.any(bad):
                i = int(np.argmax(bad))
                raise ValueError(f"normals must be unit vectors, got |normals[{i}]| = {norms[i]:g}")
            if np.any(np.abs(s) > np.pi):
                i = int(np.argmax(np.abs(s) > np.pi))
                raise ValueError(f"spreads[{i}] = {s[i]!r} is out of range: allowed -pi <= spread <= pi")
        t = 0 if threads is None else integer("threads", threads, low=1, high=1024)
        out = self._core.test_many(p, n, r, s, t, bool(contacts))
        dyn: dict[str, Any] = {}
        if dyn_options is not None:
            v = validate_arrays(self, np.asarray(out["status"]) == 0, out["palm_pose"], out["joints"], dyn_options, t)
            ran = v.outcome != OUTCOME_NAMES.index("not_run")
            dyn = {"held": v.held, "dyn_outcome": np.asarray(v.outcome_names, dtype=str).reshape(-1),
                   "dyn_displacement": np.where(ran, v.displacement, np.nan), "dynamics": v}
        return BatchResult(
            status=out["status"], quality=out["quality"], volume=out["volume"], num_contacts=out["num_contacts"],
            link_mask=out["link_mask"], dofs=out["dofs"], joints=out["joints"],
            breakaway=out["breakaway"], palm_pose=out["palm_pose"], approach_distance=out["approach_distance"],
            min_gap=out["min_gap"], times=out["times"], contacts=out.get("contacts"),
            link_names=tuple(self.hand.link_names), tester=self, **dyn)

    def validate(self, result_or_batch: Any, protocol: str = "six_axis", threads: int | None = None,
                 **params: Any) -> Any:
        """Validate grasps of this tester dynamically in Bullet (sqgrasp.dynamics): `result_or_batch` is a
        GraspResult or BatchResult from this tester; grasps whose status is not ok come back "not_run".

        protocol : "six_axis" (the default): no gravity; squeeze for `settle_time` (0.3 s) with no load,
            then the object's weight along +x, -x, +y, -y, +z, -z of the object's frame for `phase_time`
            (0.5 s) each; slipped beyond `max_displacement` (20 mm) or `max_rotation` (30 deg, in rad) from
            the settled pose relative to the palm. "lift": the same settle, then gravity along -z of the
            object's frame and the palm lifted 100 mm along +z (200 mm/s, 4,000 mm/s^2 ramps), held 0.5 s;
            the same thresholds; phases "lift" and "hold". "shake": the lift and hold, then the palm shaken
            vertically (25 mm at 3 Hz, 2 cycles) and twisted about the world x axis through the object (15 deg,
            the same cycles); phases "shake" and "twist" after them.
        threads : None for all cores; the results are identical for any count (one Bullet world per grasp).
        params : any field of sqgrasp.dynamics.DynamicsOptions (density kg/m^3, finger_torque N mm,
            finger_force N (prismatic jaws), time_step s, solver_iterations, friction_scale, rest_time s
            (0: no phase ends early at rest), ...); a bad value raises ValueError naming it. Any hand:
            revolute joints are hinges, prismatic ones sliders; a hand whose closing DOF drives joints
            both ways (the Robotiq 2F-85's four-bar) raises ValueError.

        Returns a sqgrasp.dynamics.DynamicsResult: held, outcome names, phase, displacement (mm) and
        rotation (deg) at the end, the object's mass.
        """
        from .dynamics import validate

        return validate(self, result_or_batch, protocol=protocol, threads=threads, **params)


def default_threads() -> int:
    """Cores available to this process (test_many's default thread count)."""
    return available_cores()


def _core_object(mesh: Mesh, obj: Any, material: str, resolution: int) -> Any:
    """The core's GraspObject for a bare mesh or a GraspObject at a resolution, made once per material and
    kept on the Python object: every tester on it, whatever its options, shares its collision trees."""
    holder = mesh if obj is None else obj
    cache = holder.__dict__.setdefault("_core_objects", {})
    key = (material, resolution)
    if key not in cache:
        from .objects import MeshObject

        if obj is None:
            cache[key] = _core.GraspObject(mesh.vertices, mesh.faces, material)
        else:
            center = finite_array("center_of_mass", obj.center_of_mass(resolution), shape=(3,))
            scale = real("torque_scale", obj.torque_scale(resolution), low=0.0, low_open=True)
            if isinstance(obj, MeshObject):  # its surface is prepared already: the core need not again
                cache[key] = _core.GraspObject.from_prepared(mesh.vertices, mesh.faces, obj.input_report, obj.repairs,
                                                             obj.is_closed, material, center, scale)
            else:
                cache[key] = _core.GraspObject(mesh.vertices, mesh.faces, material, center, scale)
    return cache[key]


def graspable_extent(hand: Any) -> tuple[float, float]:
    """The range of object sizes (largest bounding-box extent, mm) a hand can sensibly grasp: 10-1,000 mm
    for the Barrett hand, scaled by the open hand's size for any other."""
    span = _open_hand_span(hand)
    return 10.0 * span / _BARRETT_SPAN, 1000.0 * span / _BARRETT_SPAN


_BARRETT_SPAN = 366.875  # the open Barrett hand's bounding-box diagonal, mm (graspable_extent's unit)


def _open_hand_span(hand: Any) -> float:
    # posing every link costs more than the check it serves: measured once per hand, kept on it
    span = hand.__dict__.get("_open_span")
    if span is None:
        v = np.concatenate([m.vertices for m in hand.world_meshes(np.zeros(hand.num_dofs))])
        span = hand.__dict__["_open_span"] = float(np.linalg.norm(np.ptp(v, axis=0)))
    return span


def _warn_if_out_of_scale(hand: Any, mesh: Mesh) -> None:
    import warnings

    extent = float(mesh.extents.max())
    low, high = graspable_extent(hand)
    if low <= extent <= high:
        return
    fixes = [f"units={u!r} (-> {extent * LENGTH_UNITS[u]:.4g} mm)" for u in LENGTH_UNITS if u != "mm"
             and low <= extent * LENGTH_UNITS[u] <= high]
    hint = ("if the mesh is not in mm, pass " + " or ".join(fixes)) if fixes else "check the mesh's units"
    warnings.warn(f"the object's largest extent is {extent:.4g} mm, outside the {low:.4g}-{high:.4g} mm the hand "
                  f"{hand.name!r} can grasp: {hint}", UserWarning, stacklevel=4)
