"""Dump the grasp tester's results on a fixed set of grasps to a .npz file, so a change to the tester's
geometry can be checked against the results of the code before it (tests/python/test_tester_equivalence.py).

The set: every 6th grasp of the paper protocol (seed 0) on each of the nine training shapes, 267 a shape,
plus 150 grasps on the rounded diamond (1.0, 0.2), 150 on (0.2, 1.0), and 150 on a bumpy (non-convex)
sphere, all at mesh resolution 25: 2,853 grasps. The requests are stored with the results, so the check
does not depend on the sampling code.

    .venv/bin/python benchmarks/dump_tester_results.py --reference tests/python/data/tester_baseline.npz

(The first version of the file was written by the FCL-only tester before the exact distance queries
existed; it is now written by that same FCL path, kept as TesterOptions.reference_distances.)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import sqgrasp
from sqgrasp import Superquadric


def bumpy_sphere(resolution: int = 25) -> sqgrasp.Mesh:
    """The unit-exponent superquadric with its vertices moved radially by up to 8 %: closed, oriented,
    star-shaped and not convex."""
    m = Superquadric(1.0, 1.0).mesh(resolution)
    v = np.array(m.vertices)
    r = np.linalg.norm(v, axis=1)
    theta = np.arccos(np.clip(v[:, 2] / r, -1, 1))
    phi = np.arctan2(v[:, 1], v[:, 0])
    scale = 1.0 + 0.08 * np.sin(5 * theta) * np.cos(4 * phi)
    return sqgrasp.Mesh(v * scale[:, None], np.array(m.faces))


def shapes_and_requests():
    """[(name, mesh, points, normals, rolls, spreads)] in a fixed order."""
    gs = sqgrasp.paper_protocol().sample()
    out = []
    for e1, e2 in sqgrasp.shapes.paper_training_set():
        idx = np.nonzero((gs.e1 == e1) & (gs.e2 == e2))[0][::6]
        out.append((f"sq_{e1}_{e2}", Superquadric(e1, e2).mesh(25), gs.points[idx], gs.normals[idx], gs.roll[idx],
                    gs.spread[idx]))
    rng = np.random.default_rng(20240601)
    for e1, e2 in ((1.0, 0.2), (0.2, 1.0)):
        sq = Superquadric(e1, e2)
        eta = rng.uniform(-1.5, 1.5, 150)
        omega = rng.uniform(-np.pi, np.pi, 150)
        out.append((f"sq_{e1}_{e2}", sq.mesh(25), sq.surface_point(eta, omega), sq.normal(eta, omega),
                    rng.uniform(0, 2 * np.pi, 150), rng.uniform(0, np.pi / 2, 150)))
    mesh = bumpy_sphere(25)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    tri = rng.choice(len(f), 150, replace=False)
    a, b, c = v[f[tri, 0]], v[f[tri, 1]], v[f[tri, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    out.append(("bumpy", mesh, (a + b + c) / 3.0, n, rng.uniform(0, 2 * np.pi, 150), rng.uniform(0, np.pi / 2, 150)))
    return out


# Dumps written before the hand's parts were called links (the committed tester baseline among them) use
# these keys; `with_current_keys` reads them under today's.
LEGACY_KEYS = {"bodies_in_contact": "link_mask", "contact_body": "contact_link"}


def with_current_keys(dump: dict) -> dict:
    """A loaded dump with any pre-rename key under its current name."""
    return {LEGACY_KEYS.get(k, k): v for k, v in dump.items()}


def run(threads: int = 1, **tester_kwargs):
    """Results of every shape's requests, concatenated, as a dict of arrays."""
    hand = sqgrasp.barrett_hand()
    cols: dict[str, list] = {k: [] for k in (
        "shape", "points", "normals", "rolls", "spreads", "status", "link_mask", "num_contacts", "dofs",
        "joints", "palm_position", "approach_distance", "min_gap", "close_iterations", "distance_queries")}
    con: dict[str, list] = {k: [] for k in ("grasp", "link", "position", "normal", "gap")}
    base = 0
    for shape_id, (_name, mesh, p, n, r, s) in enumerate(shapes_and_requests()):
        t = sqgrasp.GraspTester(hand, mesh, compute_quality=False, **tester_kwargs)
        out = t._core.test_many(np.ascontiguousarray(p), np.ascontiguousarray(n), np.ascontiguousarray(r),
                                np.ascontiguousarray(s), threads, True)
        cols["shape"].append(np.full(len(p), shape_id))
        for k, v in (("points", p), ("normals", n), ("rolls", r), ("spreads", s)):
            cols[k].append(np.asarray(v))
        for k in ("status", "link_mask", "num_contacts", "dofs", "joints", "approach_distance", "min_gap",
                  "close_iterations", "distance_queries"):
            cols[k].append(np.asarray(out[k]))
        cols["palm_position"].append(np.asarray(out["palm_pose"])[:, :3, 3])
        c = out["contacts"]
        con["grasp"].append(np.asarray(c["grasp"]) + base)
        for k in ("link", "position", "normal", "gap"):
            con[k].append(np.asarray(c[k]))
        base += len(p)
    res = {k: np.concatenate(v) for k, v in cols.items()}
    res.update({"contact_" + k: np.concatenate(v) for k, v in con.items()})
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="the .npz file to write")
    ap.add_argument("--reference", action="store_true",
                    help="measure gaps with FCL (TesterOptions.reference_distances), the original path")
    args = ap.parse_args()
    t0 = time.perf_counter()
    res = run(reference_distances=True) if args.reference else run()
    np.savez_compressed(args.out, **res)
    print(f"{len(res['status'])} grasps, {len(res['contact_grasp'])} contacts -> {args.out} "
          f"({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
