"""Grasp tester speed on real (flat-faced) objects beside the superquadrics: a box, a cylinder of 48
sections, a CAD-like L-bracket with a rounded corner (built here, no download), and
two paper superquadrics; per grasp median and p99 (ms) with and without the volume, single thread, and
the wall time of 500 grasps on 2 threads (the issue's measurement).

    .venv/bin/python benchmarks/bench_shapes.py            # about 1 minute on 2 cores
    .venv/bin/python benchmarks/bench_shapes.py --quick    # 200 grasps a shape

Grasps: points uniform on the surface (random faces weighted by area, random barycentric point), the
face's normal, roll uniform in [0, 2 pi), spread uniform in [0, pi/2]; seed 0. Sizes in mm. Writes
benchmarks/results/shapes.json.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np
import trimesh

import sqgrasp
from sqgrasp import Superquadric

HERE = pathlib.Path(__file__).resolve().parent


def bracket() -> trimesh.Trimesh:
    """A CAD-like L-bracket: the L profile (80 mm base, 70 mm wall, 8 mm thick) extruded 60 mm, with
    the outer corner rounded (radius 12 mm, 8 segments): flat faces, a curved strip, sharp edges and
    a reflex edge; closed and consistently oriented."""
    r, k = 12.0, 8
    arc = [(r - r * np.cos(t), r - r * np.sin(t)) for t in np.linspace(0, np.pi / 2, k + 1)]  # (0, r) .. (r, 0)
    # counter-clockwise in (x, z): rounded outer corner at the origin, base along +x, wall along +z
    prof = np.array([(80.0, 0.0), (80.0, 8.0), (8.0, 8.0), (8.0, 70.0), (0.0, 70.0)] + arc)
    m = len(prof)
    # caps: a fan from the reflex vertex (8, 8), index 2, which sees every other vertex of this profile
    fan = [(2, (2 + i) % m, (3 + i) % m) for i in range(1, m - 1)]
    v = np.array([(x, y, z) for y in (0.0, 60.0) for x, z in prof])
    faces = [(a, c, b) for a, b, c in fan] + [(a + m, b + m, c + m) for a, b, c in fan]
    for i in range(m):
        j = (i + 1) % m
        faces += [(i, j, j + m), (i, j + m, i + m)]
    tm = trimesh.Trimesh(v, np.array(faces), process=True)
    trimesh.repair.fix_normals(tm)
    tm.apply_translation(-tm.bounds.mean(axis=0))
    return tm


def shapes() -> dict[str, sqgrasp.Mesh]:
    out = {}
    for name, tm in (("box 80x60x120", trimesh.creation.box(extents=(80.0, 60.0, 120.0))),
                     ("cylinder r40 h120, 48 sections", trimesh.creation.cylinder(radius=40.0, height=120.0, sections=48)),
                     ("L-bracket, rounded corner", bracket())):
        out[name] = sqgrasp.Mesh(np.asarray(tm.vertices, dtype=float), np.asarray(tm.faces))
    out["superquadric (1.0, 0.3)"] = Superquadric(1.0, 0.3).mesh(25)
    out["superquadric (0.1, 1.0)"] = Superquadric(0.1, 1.0).mesh(25)
    return out


def surface_grasps(mesh: sqgrasp.Mesh, n: int, seed: int = 0):
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cr = np.cross(b - a, c - a)
    area = np.linalg.norm(cr, axis=1)
    rng = np.random.default_rng(seed)
    tri = rng.choice(len(f), n, p=area / area.sum())
    w = rng.dirichlet([1.0, 1.0, 1.0], n)
    p = w[:, :1] * a[tri] + w[:, 1:2] * b[tri] + w[:, 2:] * c[tri]
    nrm = cr[tri] / area[tri, None]
    return p, nrm, rng.uniform(0, 2 * np.pi, n), rng.uniform(0, np.pi / 2, n)


def measure(hand, mesh, grasps, volume: bool, threads: int) -> dict:
    t = sqgrasp.GraspTester(hand, mesh, compute_volume=volume)
    p, n, r, s = (np.ascontiguousarray(x) for x in grasps)
    t0 = time.perf_counter()
    out = t._core.test_many(p, n, r, s, threads, False)
    wall = time.perf_counter() - t0
    total = np.asarray(out["times"]).sum(axis=1) * 1e3
    q = np.asarray(out["times"])[:, 4] * 1e3
    return {"wall_s": wall, "median_ms": float(np.median(total)), "p99_ms": float(np.percentile(total, 99)),
            "max_ms": float(total.max()), "quality_max_ms": float(q.max()),
            "contacts_median": float(np.median(out["num_contacts"])), "contacts_max": int(np.max(out["num_contacts"]))}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="200 grasps a shape instead of 500")
    ap.add_argument("--out", default=str(HERE / "results" / "shapes.json"))
    args = ap.parse_args(argv)
    n = 200 if args.quick else 500
    hand = sqgrasp.barrett_hand()
    rows = {}
    print(f"{'shape':<32} {'tris':>5} {'contacts med/max':>16} {'1 thread, ms: median / p99 (max)':>44} "
          f"{f'{n} grasps, 2 threads':>22}")
    print(f"{'':<32} {'':>5} {'':>16} {'epsilon only':>22} {'with volume':>21} {'eps only':>10} {'volume':>11}")
    for name, mesh in shapes().items():
        g = surface_grasps(mesh, n)
        e1 = measure(hand, mesh, g, False, 1)
        v1 = measure(hand, mesh, g, True, 1)
        e2 = measure(hand, mesh, g, False, 2)
        v2 = measure(hand, mesh, g, True, 2)
        rows[name] = {"triangles": len(mesh.faces), "grasps": n, "epsilon_only": e1, "with_volume": v1,
                      "wall_2_threads_s": {"epsilon_only": e2["wall_s"], "with_volume": v2["wall_s"]}}
        print(f"{name:<32} {len(mesh.faces):>5} {v1['contacts_median']:>8.0f} / {v1['contacts_max']:<5} "
              f"{e1['median_ms']:>7.2f} / {e1['p99_ms']:>5.2f} ({e1['max_ms']:>5.1f}) "
              f"{v1['median_ms']:>6.2f} / {v1['p99_ms']:>5.2f} ({v1['max_ms']:>5.1f}) "
              f"{e2['wall_s']:>8.2f} s {v2['wall_s']:>9.2f} s")
    res = {"grasps_per_shape": n, "shapes": rows}
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    print(f"wrote {out}")
    return res


if __name__ == "__main__":
    main()
