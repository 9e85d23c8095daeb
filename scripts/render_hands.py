"""Draw the best of 300 random grasps of each shipped URDF hand (Panda, Robotiq 2F-85, Allegro) on a
60 mm superquadric (e1 = 1, e2 = 0.3, the paper's test shape at a third of its size) beside the Barrett
on the paper's 180 mm one, and write docs/hands.png. Usage:
.venv/bin/python scripts/render_hands.py [--out docs/hands.png]"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import sqgrasp
from sqgrasp import Superquadric, viz


def best_grasp(name: str, scale: float, n: int = 300, seed: int = 0):
    """The tester and result of the highest-epsilon grasp among `n` random ones."""
    sq = Superquadric(1.0, 0.3)
    tester = sqgrasp.GraspTester(sqgrasp.hand(name), sq.mesh(25).scaled(scale))
    rng = np.random.default_rng(seed)
    eta, omega = rng.uniform(-math.pi / 2, math.pi / 2, n), rng.uniform(-math.pi, math.pi, n)
    p, nrm = scale * sq.surface_point(eta, omega), sq.normal(eta, omega)
    rolls, spreads = rng.uniform(0, 2 * math.pi, n), rng.uniform(0, math.pi / 2, n)
    batch = tester.test_many(p, nrm, rolls, spreads)
    i = int(np.argmax(batch.quality))
    return tester.test(p[i], nrm[i], rolls[i], spreads[i])


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "docs" / "hands.png"))
    args = parser.parse_args()
    cases = [("barrett", 1.0), ("panda", 1 / 3), ("robotiq_2f85", 1 / 3), ("allegro", 1 / 3)]
    fig, axes = plt.subplots(1, len(cases), figsize=(4 * len(cases), 3.4), dpi=110)
    for ax, (name, scale) in zip(axes, cases):
        r = best_grasp(name, scale)
        ax.imshow(viz.grasp_image(r, width=440, height=360).rgb)
        ax.set_title(f"{name}: epsilon {r.quality:.3f}, {r.num_contacts} contacts", fontsize=9)
        ax.axis("off")
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(args.out, facecolor="white")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
