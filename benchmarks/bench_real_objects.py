"""Real objects (issue 16): loading and preparing a ~100k-triangle scanned mesh, and the per-grasp cost on
it beside the paper's 25x25 superquadric, in one run (medians; ratios are what carries across machines).

The scan is the Stanford bunny as pybullet_data ships it (902 triangles), loop-subdivided to 57,728 and
then to ~100k by splitting its largest faces in four (trimesh), written as an OBJ in metres and read back through
`sqgrasp.load_mesh(path, units="m")`, as a user's file would be. Also: every real mesh of the tests, 200
grasps each, status counts and ms a grasp.

    .venv/bin/python benchmarks/bench_real_objects.py [--grasps 200] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import sqgrasp
from sqgrasp.shapes import Superquadric
from sqgrasp.tester import STATUS_NAMES


def _scan(path: Path, target: int) -> int:
    import pybullet_data
    import trimesh

    bunny = trimesh.load(os.path.join(pybullet_data.getDataPath(), "bunny.obj"), force="mesh")
    v, f = np.asarray(bunny.vertices), np.asarray(bunny.faces)
    v, f = trimesh.remesh.subdivide_loop(v, f, iterations=3)
    # each face split in four adds three: split the largest ones until the count reaches the target
    area = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    split = np.argsort(-area)[: max(0, (target - len(f) + 2) // 3)]
    v, f = trimesh.remesh.subdivide(v, f, face_index=split)
    trimesh.Trimesh(v * 0.1, f).export(path)  # 0.1 of the file's size: a ~200 mm bunny, in metres
    return len(f)


def _grasps(obj, count: int, seed: int):
    points, normals = obj.sample_surface(count, seed=seed)
    rng = np.random.default_rng(seed + 1)
    return points, normals, rng.uniform(0, 2 * math.pi, count), rng.uniform(0, math.pi / 2, count)


def _per_grasp_ms(tester, grasps, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        tester.test_many(*grasps, threads=1)
        times.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(times)) / len(grasps[0])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    hand = sqgrasp.barrett_hand()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bunny_scan.obj"
        faces = _scan(path, 100_000)
        loads, builds = [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            obj = sqgrasp.load_mesh(path, units="m")
            t1 = time.perf_counter()
            tester = sqgrasp.GraspTester(hand, obj)
            t2 = time.perf_counter()
            loads.append(t1 - t0)
            builds.append(t2 - t1)
    print(f"scan: {faces} triangles ({obj!r})")
    print(f"load_mesh (read OBJ, check, prepare): median {np.median(loads):.3f} s; GraspTester build (trees): "
          f"median {np.median(builds):.3f} s; together {np.median(loads) + np.median(builds):.3f} s")
    sq = Superquadric(1.0, 1.0)
    sq_tester = sqgrasp.GraspTester(hand, sq.mesh(25))
    rng = np.random.default_rng(3)
    eta, omega = rng.uniform(-math.pi / 2, math.pi / 2, args.grasps), rng.uniform(-math.pi, math.pi, args.grasps)
    sq_grasps = (sq.surface_point(eta, omega), sq.normal(eta, omega), rng.uniform(0, 2 * math.pi, args.grasps),
                 rng.uniform(0, math.pi / 2, args.grasps))
    scan_grasps = _grasps(obj, args.grasps, 5)
    a = _per_grasp_ms(sq_tester, sq_grasps, args.repeats)
    b = _per_grasp_ms(tester, scan_grasps, args.repeats)
    print(f"per grasp, 1 thread, median of {args.repeats}: 25x25 superquadric (1,1) {a:.2f} ms; {faces}-triangle scan "
          f"{b:.2f} ms; ratio {b / a:.2f}")

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
    from test_real_objects import REAL, _pybullet_file

    print(f"\n{'mesh':28s} {'faces':>6s} {'closed':>6s} {'pieces':>6s} {'ms/grasp':>8s}  statuses")
    for name, units, scale in REAL:
        o = sqgrasp.load_mesh(_pybullet_file(name), units=units, scale=scale)
        t = sqgrasp.GraspTester(hand, o)
        g = _grasps(o, args.grasps, 7)
        t0 = time.perf_counter()
        batch = t.test_many(*g, threads=1)
        ms = 1000.0 * (time.perf_counter() - t0) / args.grasps
        counts = np.bincount(batch.status, minlength=len(STATUS_NAMES))
        table = ", ".join(f"{n} {c}" for n, c in zip(STATUS_NAMES, counts) if c)
        print(f"{name:28s} {len(o.mesh().faces):6d} {str(o.is_closed):>6s} {o.input_report.components:6d} {ms:8.2f}  "
              f"{table}; force closure {np.count_nonzero(batch.quality > 0)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
