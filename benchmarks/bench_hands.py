"""Every shipped hand side by side (issue 19), in one run: ms a grasp on one thread on the paper's 25x25
sphere and on a real mesh (the duck of pybullet_data at 83 x 77 x 58 mm), and the force-closure rate and mean
epsilon of 1,000 random grasps on each of the paper's nine shapes, at the paper's size (180 mm, the
Barrett's) and at 60 mm (what a parallel jaw with 80-85 mm of opening can hold). Medians of `--repeats`.

    .venv/bin/python benchmarks/bench_hands.py [--grasps 1000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import os

import numpy as np

import sqgrasp
from sqgrasp.shapes import Superquadric, paper_training_set

from bench_real_objects import _per_grasp_ms as _ms  # the same timer: median ms a grasp, one thread


def _grasps(sq: Superquadric, n: int, seed: int, scale: float):
    rng = np.random.default_rng(seed)
    eta, omega = rng.uniform(-math.pi / 2, math.pi / 2, n), rng.uniform(-math.pi, math.pi, n)
    return (scale * sq.surface_point(eta, omega), sq.normal(eta, omega), rng.uniform(0, 2 * math.pi, n),
            rng.uniform(0, math.pi / 2, n))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    import pybullet_data

    duck = sqgrasp.load_mesh(os.path.join(pybullet_data.getDataPath(), "duck.obj"), units="m", scale=0.05)
    rows = []
    for name in ("barrett", "panda", "robotiq_2f85", "allegro"):
        hand = sqgrasp.hand(name)
        sphere = Superquadric(1.0, 1.0)
        t_sphere = sqgrasp.GraspTester(hand, sphere.mesh(25))
        ms_sphere = _ms(t_sphere, _grasps(sphere, 200, 1, 1.0), args.repeats)
        t_duck = sqgrasp.GraspTester(hand, duck)
        p, n = duck.sample_surface(200, seed=2)
        rng = np.random.default_rng(3)
        ms_duck = _ms(t_duck, (p, n, rng.uniform(0, 2 * math.pi, 200), rng.uniform(0, math.pi / 2, 200)), args.repeats)
        stats = {}
        for size, scale in (("180 mm", 1.0), ("60 mm", 1.0 / 3.0)):
            fc, eps = [], []
            for e1, e2 in paper_training_set():
                sq = Superquadric(e1, e2)
                mesh = sq.mesh(25).scaled(scale)
                batch = sqgrasp.GraspTester(hand, mesh).test_many(*_grasps(sq, args.grasps, 4, scale))
                fc.append(float(np.mean(batch.quality > 0)))
                eps.append(float(np.mean(batch.quality)))
            stats[size] = (float(np.mean(fc)), float(np.mean(eps)))
        rows.append((name, hand.num_dofs, hand.num_links, ms_sphere, ms_duck, stats))
        print(f"{name}: done", flush=True)
    print("\n| hand | DOFs | links | ms/grasp sphere 25x25 | ms/grasp duck | force closure, 9 shapes 180 mm | "
          "mean epsilon 180 mm | force closure 60 mm | mean epsilon 60 mm |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, dofs, links, a, b, st in rows:
        print(f"| {name} | {dofs} | {links} | {a:.2f} | {b:.2f} | {100 * st['180 mm'][0]:.1f} % | {st['180 mm'][1]:.4f} | "
              f"{100 * st['60 mm'][0]:.1f} % | {st['60 mm'][1]:.4f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
