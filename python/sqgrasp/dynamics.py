"""Dynamic validation in Bullet (issue 20): does a kinematic grasp hold when its fingers squeeze with a
limited torque and the object's weight pulls along each world axis in turn?

The C++ core (`sqgrasp::DynamicValidator`) builds one Bullet world per grasp from the tester's final palm
pose and joint values: the object a free rigid body (mass from its closed mesh's volume and a density,
inertia by exact polyhedral integrals; a convex hull shape when the mesh is convex, a GImpact mesh
otherwise), the palm, the knuckles (the spread holds) and the proximal links (where the tester stopped
them: the Barrett's worm drives) fixed, and each finger's motor pushes its distal joint closed on a
hinge (velocity `finger_speed`, torque limit `finger_torque`). Any hand: a revolute joint is a hinge, a
prismatic one a slider (`finger_linear_speed`, force limit `finger_force`), and the joints one closing
DOF drives in several fingers (a parallel gripper's jaws) are coupled in their ratios, as a linkage
couples them; a DOF driving joints both ways (a four-bar cut open into a tree) is refused. Protocol
"six_axis" (the default): no gravity; `settle_time` of squeezing with no load, then the object's weight
along +x, -x, +y, -y, +z, -z of the world (the object's frame) for `phase_time` each. Protocol "lift":
the same settle, then gravity along -z of the world and the palm (with the links fixed to it) moving +z
`lift_height` (100 mm) at `lift_speed` (200 mm/s, reached and left at `lift_acceleration`, 4,000
mm/s^2: 0.55 s), then held still for `hold_time` (0.5 s). Protocol "shake": the lift and hold, then the
palm shaken vertically (`shake_amplitude` 25 mm at `shake_frequency` 3 Hz, `shake_cycles` 2) and twisted
about the world x axis through the object (`shake_angle` 15 deg, the same cycles). A phase under a
constant load (the settle, each direction, the hold) ends once every body has been still for `rest_time`
(0.02 s at `rest_speed` 1 mm/s and `rest_spin` 0.01 rad/s; 0: every phase in full). Every moving link
weighs at least `link_mass_ratio` (1) x the object's mass and feels no gravity: a geared finger drive's
reflected inertia, and the mass ratio Bullet's iterative solver converges on (with the links' own 0.1 kg
against a 3 kg object the held rate depended on the time step by 20 points). Use it through `GraspTester.validate`,
`GraspTester.test_many(validate=...)` or `sqgrasp.generate(validate=...)`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import as_float, as_int, integer

OUTCOME_NAMES: tuple[str, ...] = tuple(_core.dynamic_outcome_names())
"""Outcome code -> name: held, slipped, lost_contact, unstable_start, not_run (the kinematic grasp did not
end ok, so there was nothing to validate)."""

PROTOCOLS: tuple[str, ...] = tuple(_core.dynamics_protocol_names())
"""The protocols the core runs ("six_axis", "lift", "shake")."""

PHASE_NAMES: tuple[str, ...] = ("settle", "+x", "-x", "+y", "-y", "+z", "-z")
"""six_axis's phase code -> name: 0 the settle (squeeze, no load), 1..6 the load directions in the order
applied."""

PROTOCOL_PHASES: dict[str, tuple[str, ...]] = {"six_axis": PHASE_NAMES, "lift": ("settle", "lift", "hold"),
                                               "shake": ("settle", "lift", "hold", "shake", "twist")}
"""Each protocol's phase code -> name (lift: 0 the settle, 1 the climb, 2 the hold at the top; shake: then 3
the vertical shake, 4 the twist)."""

_CORE_DEFAULTS = _core.DynamicsOptions()
_FLOAT_OPTIONS = ("density", "hand_density", "finger_torque", "finger_speed", "finger_force", "finger_linear_speed", "time_step", "settle_time", "phase_time", "gravity",
                  "max_displacement", "max_rotation", "settle_displacement", "settle_rotation", "friction_scale",
                  "contact_distance", "margin", "convex_tolerance", "lift_height", "lift_speed", "lift_acceleration",
                  "hold_time", "link_mass_ratio", "shake_amplitude", "shake_angle", "shake_frequency", "rest_time",
                  "rest_speed", "rest_spin")
_INT_OPTIONS = ("solver_iterations", "shake_cycles")


@dataclass(frozen=True)
class DynamicsOptions:
    """The validation's options, mirroring sqgrasp::DynamicsOptions (every default read from it). Lengths
    in mm, angles in rad, time in s, density kg/m^3, torque N mm, gravity m/s^2."""

    protocol: str = _CORE_DEFAULTS.protocol
    density: float = _CORE_DEFAULTS.density  # object, kg/m^3 (1,000: water, a plastic)
    hand_density: float = _CORE_DEFAULTS.hand_density  # links, kg/m^3 (2,700: aluminium)
    finger_torque: float = _CORE_DEFAULTS.finger_torque  # N mm, each finger motor's limit (2,000 = 2 N m)
    finger_speed: float = _CORE_DEFAULTS.finger_speed  # rad/s, each finger motor's closing speed
    finger_force: float = _CORE_DEFAULTS.finger_force  # N, a prismatic joint's (jaw's) motor limit
    finger_linear_speed: float = _CORE_DEFAULTS.finger_linear_speed  # mm/s, a prismatic joint's closing speed
    non_backdrivable: bool = _CORE_DEFAULTS.non_backdrivable  # proximal links fixed, a motor on the distal joint only
    time_step: float = _CORE_DEFAULTS.time_step  # s
    solver_iterations: int = _CORE_DEFAULTS.solver_iterations
    settle_time: float = _CORE_DEFAULTS.settle_time  # s, squeeze with no load
    phase_time: float = _CORE_DEFAULTS.phase_time  # s per load direction
    gravity: float = _CORE_DEFAULTS.gravity  # m/s^2: load = mass x gravity
    max_displacement: float = _CORE_DEFAULTS.max_displacement  # mm from the settled pose: slipped beyond
    max_rotation: float = _CORE_DEFAULTS.max_rotation  # rad from the settled pose: slipped beyond
    settle_displacement: float = _CORE_DEFAULTS.settle_displacement  # mm in the settle: unstable start beyond
    settle_rotation: float = _CORE_DEFAULTS.settle_rotation  # rad in the settle: unstable start beyond
    friction_scale: float = _CORE_DEFAULTS.friction_scale  # times every link's friction
    contact_distance: float = _CORE_DEFAULTS.contact_distance  # mm: closer than this touches
    margin: float = _CORE_DEFAULTS.margin  # mm, Bullet's collision margin
    convex_tolerance: float = _CORE_DEFAULTS.convex_tolerance  # mm: hull shape when the mesh is this convex
    lift_height: float = _CORE_DEFAULTS.lift_height  # mm the palm rises in "lift"
    lift_speed: float = _CORE_DEFAULTS.lift_speed  # mm/s while rising
    lift_acceleration: float = _CORE_DEFAULTS.lift_acceleration  # mm/s^2 to reach lift_speed and to stop
    hold_time: float = _CORE_DEFAULTS.hold_time  # s held still at the top
    link_mass_ratio: float = _CORE_DEFAULTS.link_mass_ratio  # moving links weigh >= this x the object
    shake_amplitude: float = _CORE_DEFAULTS.shake_amplitude  # mm, the vertical shake's travel ("shake")
    shake_angle: float = _CORE_DEFAULTS.shake_angle  # rad, the twist's largest turn ("shake")
    shake_frequency: float = _CORE_DEFAULTS.shake_frequency  # Hz of the shake and the twist
    shake_cycles: int = _CORE_DEFAULTS.shake_cycles  # cycles of each
    rest_time: float = _CORE_DEFAULTS.rest_time  # s at rest that ends a constant-load phase early (0: never)
    rest_speed: float = _CORE_DEFAULTS.rest_speed  # mm/s: every dynamic body slower than this is at rest
    rest_spin: float = _CORE_DEFAULTS.rest_spin  # rad/s: ... and turning slower than this

    def normalized(self) -> DynamicsOptions:
        """The same options with every value of its canonical type (float, int, bool): equal options then
        record the same JSON (a dataset's configuration digest) whether given as 1000 or 1000.0."""
        values = {n: float(getattr(self, n)) for n in _FLOAT_OPTIONS}
        values.update({n: int(getattr(self, n)) for n in _INT_OPTIONS})
        return DynamicsOptions(protocol=str(self.protocol), non_backdrivable=bool(self.non_backdrivable), **values)

    def core(self) -> Any:
        """The validated _core.DynamicsOptions (types converted here, ranges checked by the core)."""
        if not isinstance(self.protocol, str) or self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol = {self.protocol!r} is not a protocol: allowed {', '.join(PROTOCOLS)}")
        opt = _core.DynamicsOptions()
        opt.protocol = self.protocol
        for name in _FLOAT_OPTIONS:
            setattr(opt, name, as_float(name, getattr(self, name)))
        for name in _INT_OPTIONS:
            setattr(opt, name, as_int(name, getattr(self, name)))
        opt.non_backdrivable = bool(self.non_backdrivable)
        opt.validate()
        return opt


OPTION_NAMES: tuple[str, ...] = tuple(f.name for f in fields(DynamicsOptions))


@dataclass(frozen=True)
class DynamicsResult:
    """Validation outcomes over N grasps (row i is grasp i).

    - held (N,) bool; outcome (N,) int32 codes into OUTCOME_NAMES (`outcome_names` gives names).
    - phase (N,) where each run ended: 0 the settle; six_axis 1..6 the load directions +x, -x, +y, -y,
      +z, -z (6 when held); lift 1 the climb, 2 the hold (2 when held); -1 not run (PROTOCOL_PHASES).
    - displacement (N,) mm and rotation_deg (N,) degrees: the object's centre of mass and orientation
      relative to the palm, from its settled pose, at the end (a run stops at the first failure).
    - settle_displacement (N,) mm, settle_rotation_deg (N,): how far the squeeze alone moved it.
    - mass: the object's, kg; steps (N,) simulation steps run.
    """

    held: NDArray[np.bool_]
    outcome: NDArray[np.int32]
    phase: NDArray[np.int32]
    displacement: NDArray[np.float64]
    rotation_deg: NDArray[np.float64]
    settle_displacement: NDArray[np.float64]
    settle_rotation_deg: NDArray[np.float64]
    steps: NDArray[np.int32]
    mass: float
    options: DynamicsOptions

    def __len__(self) -> int:
        return len(self.held)

    @property
    def outcome_names(self) -> list[str]:
        """Each grasp's outcome as a name."""
        return [OUTCOME_NAMES[o] for o in self.outcome]

    @property
    def phase_names(self) -> list[str]:
        """Each grasp's last phase as a name ("" where not run)."""
        names = PROTOCOL_PHASES[self.options.protocol]
        return [names[p] if p >= 0 else "" for p in self.phase]


def as_options(value: Any, name: str = "validate") -> DynamicsOptions | None:
    """`value` as DynamicsOptions: None (no validation), a protocol name (its defaults), a DynamicsOptions,
    or a dict of DynamicsOptions fields (`protocol` among them, default six_axis). The options are checked
    here (the core's ranges), so a bad one fails before any grasp is tested; errors name `name`."""
    if value is None:
        return None
    if isinstance(value, DynamicsOptions):
        options = value
    elif isinstance(value, str):
        if value not in PROTOCOLS:
            raise ValueError(f"{name} = {value!r} is not a protocol: allowed None, {', '.join(map(repr, PROTOCOLS))}, "
                             "a sqgrasp.dynamics.DynamicsOptions or a dict of its fields")
        options = DynamicsOptions(protocol=value)
    elif isinstance(value, dict):
        unknown = sorted(str(k) for k in value if k not in OPTION_NAMES)
        if unknown:
            raise ValueError(f"{name} = {value!r} has unknown fields {unknown}: allowed {', '.join(OPTION_NAMES)}")
        options = DynamicsOptions(**value)
    else:
        raise TypeError(f"{name} must be None, a protocol name ({', '.join(PROTOCOLS)}), a sqgrasp.dynamics."
                        f"DynamicsOptions or a dict of its fields, got {type(value).__name__} {value!r}")
    try:
        options.core()
    except (ValueError, TypeError) as exc:
        raise type(exc)(f"{name} = {value!r}: {exc}") from None
    return options


def validate(tester: Any, result_or_batch: Any, *, protocol: str = "six_axis", threads: int | None = None,
             **params: Any) -> DynamicsResult:
    """Validate a GraspResult or BatchResult of `tester` dynamically; see `GraspTester.validate`."""
    from .tester import BatchResult, GraspResult

    unknown = sorted(set(params) - set(OPTION_NAMES) - {"protocol"})
    if unknown:
        raise TypeError(f"validate got unknown parameters {unknown}: allowed {', '.join(OPTION_NAMES[1:])}")
    options = DynamicsOptions(protocol=protocol, **params)
    t = 0 if threads is None else integer("threads", threads, low=1, high=1024)
    if isinstance(result_or_batch, GraspResult):
        ok = np.array([result_or_batch.ok], dtype=np.int32)
        poses = np.asarray(result_or_batch.palm_pose, dtype=np.float64)[None]
        joints = np.asarray(result_or_batch.joints, dtype=np.float64)[None]
    elif isinstance(result_or_batch, BatchResult):
        ok = (np.asarray(result_or_batch.status) == 0).astype(np.int32)
        poses = np.asarray(result_or_batch.palm_pose, dtype=np.float64)
        joints = np.asarray(result_or_batch.joints, dtype=np.float64)
    else:
        raise TypeError(f"result_or_batch must be a GraspResult or BatchResult of this tester, got "
                        f"{type(result_or_batch).__name__}")
    owner = getattr(result_or_batch, "tester", None)
    if owner is not None and owner is not tester:
        raise ValueError("result_or_batch comes from another GraspTester: validate it with the tester that made it")
    return validate_arrays(tester, ok, poses, joints, options, t)


def _validator(tester: Any, options: DynamicsOptions) -> Any:
    """The core's DynamicValidator of `tester` for `options`, built once and kept on the tester."""
    core_options = options.core()
    cache = tester.__dict__.setdefault("_dynamic_validators", {})
    key = tuple(getattr(options, n) for n in OPTION_NAMES)
    if key not in cache:
        cache[key] = _core.DynamicValidator(tester._core, core_options)
    return cache[key]


def validate_arrays(tester: Any, ok: Any, poses: Any, joints: Any, options: DynamicsOptions,
                    threads: int = 0) -> DynamicsResult:
    """The batch call behind `validate`: grasp i (palm pose `poses[i]` (4, 4) in the object frame, mm, and
    joint values `joints[i]`, rad) is validated where `ok[i]` is true, "not_run" elsewhere; `threads` 0
    for all cores. The validator is built once per tester and options and kept on the tester."""
    v = _validator(tester, options)
    ok = np.ascontiguousarray(np.asarray(ok).astype(np.int32).reshape(-1))
    poses = np.ascontiguousarray(np.asarray(poses, dtype=np.float64).reshape(len(ok), 4, 4))
    joints = np.ascontiguousarray(np.asarray(joints, dtype=np.float64))
    out = v.validate_many(ok, poses, joints, int(threads))
    outcome = np.asarray(out["outcome"], dtype=np.int32)
    return DynamicsResult(
        held=outcome == OUTCOME_NAMES.index("held"), outcome=outcome, phase=np.asarray(out["phase"], dtype=np.int32),
        displacement=np.asarray(out["displacement"]), rotation_deg=np.degrees(out["rotation"]),
        settle_displacement=np.asarray(out["settle_displacement"]),
        settle_rotation_deg=np.degrees(out["settle_rotation"]), steps=np.asarray(out["steps"], dtype=np.int32),
        mass=float(v.object_mass), options=options)


EPSILON_BINS: tuple[tuple[str, float, float], ...] = (
    ("0", 0.0, 0.0), ("0-0.1", 0.0, 0.1), ("0.1-0.2", 0.1, 0.2), ("0.2-0.3", 0.2, 0.3), (">=0.3", 0.3, float("inf")))
"""The epsilon bins held rates are reported in: (label, low, high); "0" is epsilon exactly 0 (not force
closure), "0-0.1" is 0 < epsilon < 0.1, the others low <= epsilon < high."""


def held_by_epsilon(quality: Any, held: Any, validated: Any,
                    bins: tuple[tuple[str, float, float], ...] = EPSILON_BINS) -> list[dict[str, Any]]:
    """Held rate per epsilon bin over the validated grasps: for each bin its label, the validated grasps
    in it, how many held and their share (None when the bin is empty). `quality` (N,) epsilon, `held` (N,)
    bool, `validated` (N,) bool (the grasps that were run: the kinematic test ended ok); `bins` as
    EPSILON_BINS: (label, low, high), high 0 is epsilon exactly 0, low 0 is 0 < epsilon < high, the
    others low <= epsilon < high."""
    q, h, v = _proxy_arrays(quality, held, validated)
    rows = []
    for label, low, high in bins:
        in_bin = q == 0.0 if high == 0.0 else ((q > 0.0) & (q < high) if low == 0.0 else (q >= low) & (q < high))
        n = int(np.count_nonzero(in_bin & v))
        k = int(np.count_nonzero(in_bin & v & h))
        rows.append({"bin": label, "grasps": n, "held": k, "rate": k / n if n else None})
    return rows


def _proxy_arrays(quality: Any, held: Any, validated: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = np.asarray(quality, dtype=np.float64)
    h = np.asarray(held, dtype=bool)
    v = np.asarray(validated, dtype=bool)
    if not q.shape == h.shape == v.shape or q.ndim != 1:
        raise ValueError(f"quality, held and validated must be 1-D arrays of one length, got shapes {q.shape}, "
                         f"{h.shape}, {v.shape}")
    return q, h, v


def epsilon_as_proxy(quality: Any, held: Any, validated: Any) -> dict[str, Any]:
    """How well epsilon predicts holding, over the validated grasps (arguments as held_by_epsilon):
    `force_closure` and `zero_epsilon` (epsilon > 0 and == 0), `force_closure_failed` and `zero_epsilon_held`,
    `by_epsilon` (held_by_epsilon) and the point-biserial `correlation` of epsilon with holding (None when
    either is constant)."""
    q, h, v = _proxy_arrays(quality, held, validated)
    fc = q > 0.0
    qv, hv = q[v], h[v]
    corr = float(np.corrcoef(qv, hv.astype(float))[0, 1]) if hv.std() > 0 and qv.std() > 0 else None
    return {"force_closure": int(np.count_nonzero(fc & v)), "force_closure_failed": int(np.count_nonzero(fc & v & ~h)),
            "zero_epsilon": int(np.count_nonzero(~fc & v)), "zero_epsilon_held": int(np.count_nonzero(~fc & v & h)),
            "by_epsilon": held_by_epsilon(q, h, v), "correlation": corr}


@dataclass(frozen=True)
class Trajectory:
    """One grasp's validation with the object's motion recorded (`trajectory`).

    - time (K,) s and phase (K,) codes (PROTOCOL_PHASES[options.protocol]) of each recorded state: the
      start, every `every` steps, the end.
    - object_in_palm (K, 4, 4): the object's pose relative to the palm (palm^-1 x object, mm).
    - palm_pose (4, 4) and joints: the kinematic grasp's final state it started from (object frame).
    - result: the run's DynamicsResult (one row; the same bits as `validate` gives).
    """

    time: NDArray[np.float64]
    phase: NDArray[np.int32]
    object_in_palm: NDArray[np.float64]
    palm_pose: NDArray[np.float64]
    joints: NDArray[np.float64]
    result: DynamicsResult
    tester: Any = None

    def __len__(self) -> int:
        return len(self.time)

    @property
    def phase_names(self) -> list[str]:
        """Each recorded state's phase as a name."""
        names = PROTOCOL_PHASES[self.result.options.protocol]
        return [names[p] for p in self.phase]

    def object_poses(self) -> NDArray[np.float64]:
        """(K, 4, 4): the object's pose in the object frame with the palm held where the kinematic grasp
        left it (palm_pose x object_in_palm): how the object moves in a picture of the hand at rest. The
        first is the identity (up to rounding)."""
        return np.asarray(self.palm_pose)[None] @ self.object_in_palm

    def displacement(self) -> NDArray[np.float64]:
        """(K,) mm: how far the object's frame origin has moved relative to the palm since the start."""
        p = self.object_in_palm[:, :3, 3]
        return np.linalg.norm(p - p[0], axis=1)


def trajectory(tester: Any, result: Any, index: int | None = None, *, protocol: str = "six_axis",
               every: int = 25, **params: Any) -> Trajectory:
    """Validate one grasp of `tester` (a GraspResult, or row `index` of a BatchResult) as `validate` does,
    recording the object's pose relative to the palm every `every` simulation steps (25: 50 ms at the
    default 2 ms step); `protocol` and `params` as `GraspTester.validate`. The grasp must be ok."""
    from .tester import BatchResult, GraspResult

    unknown = sorted(set(params) - set(OPTION_NAMES) - {"protocol"})
    if unknown:
        raise TypeError(f"trajectory got unknown parameters {unknown}: allowed {', '.join(OPTION_NAMES[1:])}")
    every = integer("every", every, low=1, high=10**6)
    if isinstance(result, GraspResult):
        if index is not None:
            raise TypeError(f"index = {index!r} is only for a BatchResult; result is one GraspResult")
        ok, pose, joints = result.ok, np.asarray(result.palm_pose), np.asarray(result.joints)
    elif isinstance(result, BatchResult):
        if index is None:
            raise TypeError(f"index is required with a BatchResult: an integer, 0 <= index < {len(result)}")
        i = integer("index", index, low=0, high=len(result) - 1)
        ok, pose, joints = int(result.status[i]) == 0, np.asarray(result.palm_pose[i]), np.asarray(result.joints[i])
    else:
        raise TypeError(f"result must be a GraspResult or BatchResult of this tester, got {type(result).__name__}")
    owner = getattr(result, "tester", None)
    if owner is not None and owner is not tester:
        raise ValueError("result comes from another GraspTester: record it with the tester that made it")
    if not ok:
        raise ValueError("the grasp's kinematic test did not end ok: there is nothing to validate")
    options = DynamicsOptions(protocol=protocol, **params)
    v = _validator(tester, options)
    out = v.validate_trajectory(np.ascontiguousarray(pose, dtype=np.float64),
                                np.ascontiguousarray(joints, dtype=np.float64), every)
    one = lambda name, dtype=np.float64: np.array([out[name]], dtype=dtype)  # noqa: E731
    outcome = one("outcome", np.int32)
    res = DynamicsResult(held=outcome == OUTCOME_NAMES.index("held"), outcome=outcome, phase=one("phase", np.int32),
                         displacement=one("displacement"), rotation_deg=np.degrees(one("rotation")),
                         settle_displacement=one("settle_displacement"),
                         settle_rotation_deg=np.degrees(one("settle_rotation")), steps=one("steps", np.int32),
                         mass=float(v.object_mass), options=options)
    return Trajectory(np.asarray(out["time"]), np.asarray(out["trajectory_phase"], dtype=np.int32),
                      np.asarray(out["object_in_palm"]), pose.copy(), joints.copy(), res, tester)
