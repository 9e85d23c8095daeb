"""Robot hands read from hand files (JSON, read by the C++ core): the Barrett hand shipped with
sqgrasp, or any serial-chain hand described in the same format (version 2 adds URDF-style revolute
and prismatic joints and DOFs in mm). Forward kinematics, rigid DOF coupling, link geometry (convex
parts, in each link's frame) and materials; mm and radians (a DOF is in rad or mm, `Hand.dof_units`).

Links are in the hand file's order with the palm first: for the Barrett hand `palm`,
then `finger1_knuckle`, `finger1_proximal`, `finger1_distal`, the same for `finger2`, then
`thumb_proximal` and `thumb_distal` (the thumb's knuckle is part of the palm).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import finite_array
from .mesh import Mesh

#: The materials of GraspIt!'s friction table, in table order.
MATERIALS: tuple[str, ...] = tuple(_core.material_names())


def hands_dir() -> Path:
    """The folder of the hand files shipped with the package."""
    return Path(__file__).resolve().parent / "data" / "hands"


def static_friction(a: str, b: str) -> float:
    """Static friction coefficient between materials `a` and `b` (names from MATERIALS)."""
    for name, value in (("a", a), ("b", b)):
        if not isinstance(value, str):
            raise TypeError(f"{name} must be a material name (str), got {type(value).__name__} {value!r}")
    return float(_core.static_friction(a, b))


def rigid_transform(name: str, value: Any, tol: float = 1e-6) -> NDArray[np.float64]:
    """Return `value` as a (4, 4) rigid transform (rotation with det +1, last row 0 0 0 1), or raise
    ValueError naming `name`."""
    t = finite_array(name, value, shape=(4, 4))
    if not np.allclose(t[3], [0.0, 0.0, 0.0, 1.0], atol=tol, rtol=0.0):
        raise ValueError(f"{name} must be a rigid 4x4 transform: its last row is {t[3].tolist()}, allowed [0, 0, 0, 1]")
    r = t[:3, :3]
    err = float(np.abs(r.T @ r - np.eye(3)).max())
    if err > tol or np.linalg.det(r) <= 0.0:
        raise ValueError(f"{name} must be a rigid 4x4 transform: its rotation part is not a proper rotation "
                         f"(|R^T R - I| = {err:.3g}, det = {np.linalg.det(r):.6g}; allowed an orthonormal R with det +1)")
    return t


class Hand:
    """A serial-chain robot hand: DOFs coupled to joints (revolute DH joints like the Barrett's, or
    URDF-style revolute and prismatic joints), one rigid link after each joint, and the palm.
    Immutable; `_core` is the C++ HandModel the grasp tester takes."""

    def __init__(self, core: Any, hand_file: str | None = None) -> None:
        if not isinstance(core, _core.HandModel):
            raise TypeError(f"core must be a sqgrasp._core.HandModel, got {type(core).__name__}; "
                            "use sqgrasp.load_hand(path) or sqgrasp.barrett_hand()")
        self._core = core
        self._hand_file = hand_file  # the hand file's text when it was made in memory (a URDF's conversion)
        limits = np.asarray(core.dof_limits, dtype=np.float64)
        limits.setflags(write=False)
        self._dof_limits = limits
        self._meshes: list[Mesh] | None = None
        self._parts: list[list[Mesh]] | None = None

    def __repr__(self) -> str:
        return f"Hand({self.name!r}, {self.num_dofs} DOFs, {self.num_links} links incl. palm)"

    name = property(lambda self: self._core.name, doc="The hand's name from its file.")
    source = property(lambda self: self._core.source, doc="The file it was read from.")
    num_dofs = property(lambda self: self._core.num_dofs, doc="Number of DOFs (motors).")
    num_joints = property(lambda self: self._core.num_joints, doc="Number of joints.")
    num_links = property(lambda self: self._core.num_links, doc="Number of links, the palm included.")

    @property
    def dof_names(self) -> list[str]:
        """DOF names in order (the Barrett: spread, finger1, finger2, thumb)."""
        return list(self._core.dof_names)

    @property
    def dof_types(self) -> list[str]:
        """"rigid" or "breakaway" per DOF."""
        return list(self._core.dof_types)

    @property
    def dof_units(self) -> list[str]:
        """"rad" or "mm" per DOF: the unit of its value, limits and close velocity."""
        return list(self._core.dof_units)

    @property
    def joint_names(self) -> list[str]:
        """Joint names in joint order (the file's, or "<chain>_joint<k>" with k from 1)."""
        return list(self._core.joint_names)

    @property
    def joint_types(self) -> list[str]:
        """"dh", "revolute" or "prismatic" per joint (a prismatic joint's value is mm, the others' rad)."""
        return list(self._core.joint_types)

    @property
    def dof_limits(self) -> NDArray[np.float64]:
        """(D, 2) [min, max] per DOF in its unit (dof_units: rad or mm; read-only): the tightest of the
        DOF's own limits and its joints' limits divided by their coupling ratios."""
        return self._dof_limits

    @property
    def close_velocities(self) -> NDArray[np.float64]:
        """(D,) closing speed per DOF relative to the others (the Barrett: 0 for the spread, 1 for fingers)."""
        return np.asarray(self._core.dof_close_velocities, dtype=np.float64)

    @property
    def link_names(self) -> list[str]:
        """Link names, palm first, in the order of link_poses and link_meshes."""
        return list(self._core.link_names)

    @property
    def link_materials(self) -> list[str]:
        """Material name per link (palm first)."""
        return list(self._core.link_materials)

    @property
    def approach_direction(self) -> NDArray[np.float64]:
        """Unit approach direction in the palm frame (the Barrett: +z)."""
        return np.asarray(self._core.approach_direction, dtype=np.float64)

    @property
    def approach_point(self) -> NDArray[np.float64]:
        """Where the approach starts in the palm frame, mm (the Barrett: the palm face centre)."""
        return np.asarray(self._core.approach_point, dtype=np.float64)

    @property
    def self_collision_pairs(self) -> list[tuple[int, int]]:
        """Link index pairs (i < j) whose collisions count; all other pairs are ignored."""
        return [tuple(p) for p in self._core.self_collision_pairs]

    def friction(self, material: str) -> NDArray[np.float64]:
        """(B,) static friction of each link against an object of `material` (a name from MATERIALS)."""
        if not isinstance(material, str):
            raise TypeError(f"material must be a material name (str), got {type(material).__name__} {material!r}")
        return np.array([self._core.friction(b, material) for b in range(self.num_links)])

    def _dofs(self, dofs: Any) -> NDArray[np.float64]:
        q = finite_array("dofs", dofs, shape=(self.num_dofs,))
        lo, hi = self._dof_limits[:, 0], self._dof_limits[:, 1]
        bad = np.flatnonzero((q < lo - 1e-9) | (q > hi + 1e-9))
        if bad.size:
            i = int(bad[0])
            if self._core.dof_units[i] == "mm":
                raise ValueError(f"dofs[{i}] ({self.dof_names[i]}) = {q[i]:g} mm is out of range: "
                                 f"allowed {lo[i]:g} <= dofs[{i}] <= {hi[i]:g} mm")
            raise ValueError(f"dofs[{i}] ({self.dof_names[i]}) = {q[i]:g} rad ({np.degrees(q[i]):g} deg) is out of "
                             f"range: allowed {lo[i]:g} <= dofs[{i}] <= {hi[i]:g} rad "
                             f"({np.degrees(lo[i]):g} to {np.degrees(hi[i]):g} deg)")
        return np.clip(q, lo, hi)

    def joint_values(self, dofs: Any) -> NDArray[np.float64]:
        """(J,) joint values (rad, mm for prismatic joints) for DOF values `dofs` (D,) with the joints
        rigidly coupled (no contact): each joint = its coupling ratio x its DOF, within its limits."""
        return np.asarray(self._core.initial_state(self._dofs(dofs)).joints, dtype=np.float64)

    def link_poses(self, dofs: Any, palm_pose: Any = None) -> NDArray[np.float64]:
        """(B, 4, 4) pose of every link, palm first, for DOF values `dofs` (D,) in their units (rad or mm,
        dof_units) and the palm's pose (a rigid (4, 4) transform, mm; default identity, i.e. the palm frame)."""
        palm = np.eye(4) if palm_pose is None else rigid_transform("palm_pose", palm_pose)
        return np.asarray(self._core.link_poses(palm, self.joint_values(dofs)))

    def link_poses_from_joints(self, joints: Any, palm_pose: Any = None) -> NDArray[np.float64]:
        """(B, 4, 4) pose of every link for joint values `joints` (J,) (rad, mm for prismatic joints), e.g.
        a grasp's final joints with breakaway, and the palm's pose (default identity)."""
        q = finite_array("joints", joints, shape=(self.num_joints,))
        palm = np.eye(4) if palm_pose is None else rigid_transform("palm_pose", palm_pose)
        return np.asarray(self._core.link_poses(palm, q))

    def link_meshes(self) -> list[Mesh]:
        """One closed, outward Mesh per link (all its parts), each in its own link frame."""
        if self._meshes is None:
            self._meshes = [Mesh(*self._core.link_mesh(b)) for b in range(self.num_links)]
        return list(self._meshes)

    def link_parts(self) -> list[list[Mesh]]:
        """Per link, its convex parts as Meshes in the link frame (their union is link_meshes()[b])."""
        if self._parts is None:
            self._parts = [[Mesh(v, f) for v, f in self._core.link_parts(b)] for b in range(self.num_links)]
        return [list(p) for p in self._parts]

    def hand_file(self) -> str:
        """The hand file (JSON text) this hand was built from: the converted file of a URDF hand, else the
        text of the file it was read from."""
        if self._hand_file is not None:
            return self._hand_file
        if self.source == "<embedded barrett.json>":  # HandModel::kEmbeddedBarrettSource: the shipped file's copy
            return (hands_dir() / "barrett.json").read_text()
        return Path(self.source).read_text()

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Writes `hand_file()` to `path` (a hand file that `load_hand` reads back to the same hand)."""
        if not isinstance(path, (str, os.PathLike)):
            raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
        out = Path(path)
        out.write_text(self.hand_file())
        return out

    def world_meshes(self, dofs: Any, palm_pose: Any = None) -> list[Mesh]:
        """link_meshes() moved to their poses for `dofs` and `palm_pose` (for pictures and checks)."""
        poses = self.link_poses(dofs, palm_pose)
        return [Mesh(m.vertices @ T[:3, :3].T + T[:3, 3], m.faces) for m, T in zip(self.link_meshes(), poses)]


def load_hand(path: str | os.PathLike[str], *, base_link: str | None = None, config: Any = None) -> Hand:
    """Read a hand: a hand file (JSON, the format of data/hands/barrett.json), or a URDF (`.urdf`) with its
    side file (`config`: a dict, a path, or None for `<stem>.sqgrasp.json` beside it; see
    sqgrasp.urdf_hand) taking the subtree from `base_link`. A bad file raises ValueError naming the field
    ('chains[1].joints[0].a: expected a number, got "x"') or the URDF element ("joint 'j2': its child
    link 'l9' is not a link of the URDF")."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    p = Path(path)
    if p.suffix.lower() == ".urdf":
        import json

        from .urdf_hand import hand_file_from_urdf

        text = json.dumps(hand_file_from_urdf(p, base_link=base_link, config=config), indent=1)
        return Hand(_core.HandModel.from_json_text(text, str(p)), hand_file=text)
    if base_link is not None or config is not None:
        raise ValueError(f"base_link and config are for URDF hands; {str(p)!r} is a hand file (.json)")
    if p.suffix.lower() in (".xml", ".mjcf"):
        raise ValueError(f"path {str(p)!r}: MJCF hands are not read yet; convert the hand to URDF (allowed: "
                         "a sqgrasp hand file .json or a URDF .urdf)")
    return Hand(_core.HandModel.load(os.fspath(p)))


HANDS_DIR_ENV = "SQGRASP_HANDS_DIR"
"""An environment variable naming a folder whose barrett.json replaces the shipped one (as in C++)."""


def barrett_file() -> Path:
    """The Barrett hand file in use: $SQGRASP_HANDS_DIR/barrett.json when that file exists (the same rule as
    the C++ HandModel::barrett()), else the one shipped with the package."""
    override = os.environ.get(HANDS_DIR_ENV)
    if override and (Path(override) / "barrett.json").is_file():
        return Path(override) / "barrett.json"
    return hands_dir() / "barrett.json"


@functools.cache
def _cached_hand(path: str) -> Hand:
    return load_hand(path)


def barrett_hand() -> Hand:
    """The Barrett hand (GraspIt!'s kinematics, our own geometry) from `barrett_file()`; loaded once per file."""
    return _cached_hand(str(barrett_file().resolve()))


def _hand_files() -> dict[str, Path]:
    files = {p.stem: p for p in sorted(hands_dir().glob("*.json"))}
    override = os.environ.get(HANDS_DIR_ENV)
    if override and Path(override).is_dir():
        files.update({p.stem: p for p in sorted(Path(override).glob("*.json"))})
    return files


def hands() -> list[str]:
    """Names of the hands `hand(name)` loads: those shipped with sqgrasp (barrett, panda, robotiq_2f85,
    allegro; the last three converted from the URDFs in the repository's third_party/hands) and the hand
    files in $SQGRASP_HANDS_DIR, which override a shipped one of the same name."""
    return sorted(_hand_files())


def hand(name: str) -> Hand:
    """The hand called `name` (one of `hands()`), loaded once; "barrett" is `barrett_hand()`."""
    if not isinstance(name, str):
        raise TypeError(f"name must be a hand name (str), got {type(name).__name__} {name!r}")
    files = _hand_files()
    if name not in files:
        raise ValueError(f"name = {name!r} is not a known hand: allowed {', '.join(map(repr, sorted(files)))} "
                         "(or sqgrasp.load_hand(path) for a hand file or URDF)")
    return barrett_hand() if name == "barrett" else _cached_hand(str(files[name].resolve()))
