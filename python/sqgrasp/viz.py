"""Pictures and scenes of grasps: the hand at a grasp's final pose around the object rendered to PNG
(matplotlib, headless), and the whole scene exported as one mesh file (GLB or PLY through trimesh)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from ._validate import integer, real
from .mesh import Mesh

_HAND_COLORS = {"plastic": (0.55, 0.58, 0.62), "rubber": (0.18, 0.18, 0.2), "wood": (0.6, 0.45, 0.3),
                "metal": (0.7, 0.7, 0.75)}
_OBJECT_COLOR = (0.45, 0.62, 0.85)


def _world_hand_meshes(hand: Any, joints: Any, palm_pose: Any) -> list[Mesh]:
    poses = hand.link_poses_from_joints(joints, palm_pose)
    out = []
    for mesh, pose in zip(hand.link_meshes(), poses):
        out.append(Mesh(mesh.vertices @ pose[:3, :3].T + pose[:3, 3], mesh.faces))
    return out


def _shade(normals: NDArray[np.float64], base: Sequence[float], light: NDArray[np.float64]) -> NDArray[np.float64]:
    lam = np.clip(normals @ light, 0.0, 1.0)
    rgb = np.asarray(base)[None, :] * (0.35 + 0.65 * lam[:, None])
    return np.concatenate([np.clip(rgb, 0, 1), np.ones((len(rgb), 1))], axis=1)


def _draw(meshes: list[tuple[Mesh, Sequence[float]]], path: str | os.PathLike[str], *, points: Any = None,
          width: int, height: int, elev: float, azim: float, title: str | None) -> Path:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    width = integer("width", width, low=16, high=8192)
    height = integer("height", height, low=16, high=8192)
    elev = real("elev", elev, low=-90, high=90)
    azim = real("azim", azim)
    dpi = 100
    fig = plt.figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    ax = fig.add_subplot(111, projection="3d", computed_zorder=False)
    e, a = np.deg2rad(elev), np.deg2rad(azim)
    view = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    light = view + np.array([0.0, 0.0, 0.5])
    light /= np.linalg.norm(light)
    all_v = np.concatenate([m.vertices for m, _ in meshes])
    # Painter's order over all triangles of all meshes, far to near.
    tris, cols, depth = [], [], []
    for m, color in meshes:
        t = m.vertices[m.faces]
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        tris.append(t)
        cols.append(_shade(n, color, light))
        depth.append(t.mean(axis=1) @ view)
    t_all, c_all, d_all = np.concatenate(tris), np.concatenate(cols), np.concatenate(depth)
    order = np.argsort(d_all)
    ax.add_collection3d(Poly3DCollection(t_all[order], facecolors=c_all[order], edgecolors="none", linewidths=0))
    if points is not None and len(points):
        p = np.asarray(points)
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], color="red", s=25, depthshade=False, zorder=10)
    center = (all_v.max(axis=0) + all_v.min(axis=0)) / 2
    r = (all_v.max(axis=0) - all_v.min(axis=0)).max() / 2
    ax.set_xlim(center[0] - r, center[0] + r)
    ax.set_ylim(center[1] - r, center[1] + r)
    ax.set_zlim(center[2] - r, center[2] + r)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=elev, azim=azim)
    ax.set_axis_off()
    if title:
        ax.set_title(title, fontsize=9)
    fig.subplots_adjust(0, 0, 1, 0.93 if title else 1)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, facecolor="white")
    plt.close(fig)
    return out


def render_grasp(result: Any, path: str | os.PathLike[str], *, width: int = 640, height: int = 480,
                 elev: float = 25.0, azim: float = -60.0, title: str | None = None,
                 show_contacts: bool = True) -> Path:
    """A PNG of the hand at `result`'s final pose around the object, contacts marked in red."""
    tester = getattr(result, "tester", None)
    if tester is None:
        raise TypeError("result must be a GraspResult returned by GraspTester.test or test_pose")
    hand = tester.hand
    meshes: list[tuple[Mesh, Sequence[float]]] = [(tester.mesh, _OBJECT_COLOR)]
    for m, mat in zip(_world_hand_meshes(hand, result.joints, result.palm_pose), hand.link_materials):
        meshes.append((m, _HAND_COLORS.get(mat, (0.6, 0.6, 0.6))))
    return _draw(meshes, path, points=result.contact_positions if show_contacts else None, width=width,
                 height=height, elev=elev, azim=azim, title=title)


def render_hand(hand: Any, path: str | os.PathLike[str], dofs: Any = None, *, palm_pose: Any = None,
                width: int = 640, height: int = 480, elev: float = 25.0, azim: float = -60.0,
                title: str | None = None) -> Path:
    """A PNG of the hand alone at DOF values `dofs` (default: open), rigidly coupled."""
    d = np.zeros(len(hand.dof_names)) if dofs is None else np.asarray(dofs, dtype=float)
    joints = hand.joint_values(d)
    pose = np.eye(4) if palm_pose is None else palm_pose
    meshes = [(m, _HAND_COLORS.get(mat, (0.6, 0.6, 0.6)))
              for m, mat in zip(_world_hand_meshes(hand, joints, pose), hand.link_materials)]
    return _draw(meshes, path, width=width, height=height, elev=elev, azim=azim, title=title)


def export_scene(result: Any, path: str | os.PathLike[str]) -> Path:
    """The object and the hand at `result`'s final pose as one mesh file (.glb or .ply via trimesh),
    each body its own colour; opens in any 3-D viewer."""
    import trimesh

    tester = getattr(result, "tester", None)
    if tester is None:
        raise TypeError("result must be a GraspResult returned by GraspTester.test or test_pose")
    p = Path(path)
    if p.suffix.lower() not in (".glb", ".ply"):
        raise ValueError(f"path = {str(path)!r} has an unsupported extension: allowed .glb, .ply")
    hand = tester.hand
    parts = []
    for m, color in [(tester.mesh, _OBJECT_COLOR)] + [
            (m, _HAND_COLORS.get(mat, (0.6, 0.6, 0.6)))
            for m, mat in zip(_world_hand_meshes(hand, result.joints, result.palm_pose), hand.link_materials)]:
        tm = m.to_trimesh()
        tm.visual.face_colors = np.tile((np.array(color) * 255).astype(np.uint8).tolist() + [255], (len(m.faces), 1))
        parts.append(tm)
    scene = trimesh.util.concatenate(parts)
    p.parent.mkdir(parents=True, exist_ok=True)
    scene.export(p)
    return p
