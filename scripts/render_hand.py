"""Draw the Barrett hand (our primitive geometry, GraspIt!'s kinematics) open and half closed and
write docs/hand.png. Usage: .venv/bin/python scripts/render_hand.py [--out docs/hand.png]"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

import sqgrasp  # noqa: E402

# Colour by material: plastic grey, rubber dark; the palm a little lighter.
COLOURS = {"plastic": "#b8bec8", "rubber": "#3a3f47", "wood": "#c8a165", "metal": "#9aa4b0"}


def draw(ax, hand: sqgrasp.Hand, dofs_deg: list[float], title: str, view: tuple[float, float]) -> None:
    """One subplot: every body's faces, shaded by a fixed light so that the shape reads."""
    meshes = hand.world_meshes(np.radians(dofs_deg))
    light = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    # One collection for every face, so matplotlib depth-sorts faces across bodies.
    tris, colours = [], []
    for name, material, mesh in zip(hand.link_names, hand.link_materials, meshes):
        tri = mesh.vertices[mesh.faces]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        base = np.array(matplotlib.colors.to_rgb("#d9dde3" if name == "palm" else COLOURS.get(material, "#999999")))
        shade = 0.45 + 0.55 * np.clip(n @ light, 0.0, 1.0)
        tris.append(tri)
        colours.append(np.clip(base[None, :] * shade[:, None], 0, 1))
    ax.add_collection3d(Poly3DCollection(np.concatenate(tris), facecolors=np.concatenate(colours),
                                         edgecolors=(0, 0, 0, 0.12), linewidths=0.2))
    pts = np.vstack([m.vertices for m in meshes])
    centre = (pts.max(0) + pts.min(0)) / 2
    half = (pts.max(0) - pts.min(0)).max() / 2
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - half, c + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=view[0], azim=view[1])
    ax.set_xlabel("x (mm)", fontsize=7)
    ax.set_ylabel("y (mm)", fontsize=7)
    ax.set_zlabel("z (mm)", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.set_title(title, fontsize=9)
    if view == (0, 0):  # looking along -x: the x axis is edge-on and its ticks pile up
        ax.set_xticks([])
        ax.set_xlabel("")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "docs" / "hand.png"))
    args = parser.parse_args()
    hand = sqgrasp.barrett_hand()
    fig = plt.figure(figsize=(12, 4.4), dpi=110)
    cases = [
        ([0, 0, 0, 0], "open (spread 0, fingers 0), from above", (55, -70)),
        ([60, 70, 70, 70], "spread 60, fingers 70 deg", (22, -60)),
        ([60, 70, 70, 70], "same, seen from the side (thumb at -y)", (0, 0)),
    ]
    for i, (dofs, title, view) in enumerate(cases):
        draw(fig.add_subplot(1, 3, i + 1, projection="3d"), hand, dofs, title, view)
    fig.suptitle("sqgrasp Barrett hand: palm face z = 0, approach +z; plastic grey, rubber distal links dark", fontsize=10)
    fig.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    print(f"wrote {out} ({out.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
