"""Grasp tester speed on the paper's protocol: the exact convex-part distance path against the FCL path
(TesterOptions.reference_distances), side by side in one run.

    .venv/bin/python benchmarks/bench_tester.py            # about 2 minutes on 2 cores
    .venv/bin/python benchmarks/bench_tester.py --quick    # a smaller sample, about 30 s

Rows: single-threaded per-stage medians (place, approach, close, contacts, and their sum per grasp) and
grasps/s on the 14,400 grasps of `sqgrasp.paper_protocol()` grouped by shape (quality off; a second
row with quality on); the FCL path on every `--fcl-stride`-th grasp (it is about 30x slower), with the
fast path on the same subset for the ratio; threads 1 vs 2; mesh resolution 25/50/100; memory per
tester (RSS growth per tester built). Writes benchmarks/results/tester.json.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import pathlib
import platform
import time

import numpy as np

import sqgrasp
from sqgrasp import Superquadric

HERE = pathlib.Path(__file__).resolve().parent
STAGES = ("place", "approach", "close", "contacts", "quality")
GRASPIT_MS = {"total": 19.4, "approach": 3.7, "close": 9.4, "quality": 6.0}  # dependencies.md, this machine


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def by_shape(gs, stride: int = 1):
    """[(e1, e2, idx)] of the grasp set, every stride-th grasp of each shape."""
    out = []
    for e1, e2 in sqgrasp.paper_training_set():
        idx = np.nonzero((gs.e1 == e1) & (gs.e2 == e2))[0][::stride]
        out.append((e1, e2, idx))
    return out


def run_set(hand, gs, groups, resolution: int = 25, threads: int = 1, meshes=None, **kw):
    """Test every group with its own tester; per-grasp stage times (N, 5) s, wall time s, and counts."""
    times, wall, cpu, queries, iters, status = [], 0.0, 0.0, [], [], []
    for e1, e2, idx in groups:
        mesh = meshes[(e1, e2)] if meshes else Superquadric(e1, e2).mesh(resolution)
        t = sqgrasp.GraspTester(hand, mesh, **kw)
        p, n = np.ascontiguousarray(gs.points[idx]), np.ascontiguousarray(gs.normals[idx])
        r, s = np.ascontiguousarray(gs.roll[idx]), np.ascontiguousarray(gs.spread[idx])
        t0, c0 = time.perf_counter(), time.process_time()
        out = t._core.test_many(p, n, r, s, threads, False)
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
        times.append(np.asarray(out["times"]))
        queries.append(np.asarray(out["distance_queries"]))
        iters.append(np.asarray(out["close_iterations"]))
        status.append(np.asarray(out["status"]))
    times = np.concatenate(times)
    return {
        "grasps": int(len(times)),
        "wall_s": wall,
        "cpu_s": cpu,
        "grasps_per_s": len(times) / wall,
        "median_ms": {k: float(1e3 * np.median(times[:, i])) for i, k in enumerate(STAGES)},
        "median_total_ms": float(1e3 * np.median(times.sum(axis=1))),
        "mean_total_ms": float(1e3 * np.mean(times.sum(axis=1))),
        "p90_total_ms": float(1e3 * np.percentile(times.sum(axis=1), 90)),
        "median_distance_queries": float(np.median(np.concatenate(queries))),
        "median_close_iterations": float(np.median(np.concatenate(iters))),
        "ok_fraction": float(np.mean(np.concatenate(status) == 0)),
    }


def memory_per_tester(hand, resolution: int, reference: bool, count: int = 8) -> float:
    """RSS growth per tester (bytes), building `count` testers on the sphere mesh and keeping them."""
    mesh = Superquadric(1.0, 1.0).mesh(resolution)
    gc.collect()
    before = rss_bytes()
    keep = [sqgrasp.GraspTester(hand, mesh, compute_quality=False, reference_distances=reference) for _ in range(count)]
    after = rss_bytes()
    del keep
    return (after - before) / count


def fmt_row(name: str, r: dict, width: int = 34) -> str:
    m = r["median_ms"]
    return (f"{name:<{width}} {r['grasps']:>6} {m['place']:>7.3f} {m['approach']:>8.3f} {m['close']:>7.3f} "
            f"{m['contacts']:>8.3f} {r['median_total_ms']:>8.3f} {r['grasps_per_s']:>9.0f} "
            f"{r['median_distance_queries']:>6.0f} {r['median_close_iterations']:>5.0f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="every 4th grasp for the fast path, fewer for the rest")
    ap.add_argument("--fcl-stride", type=int, default=None, help="FCL path on every n-th grasp (default 12; 48 quick)")
    ap.add_argument("--out", default=str(HERE / "results" / "tester.json"))
    args = ap.parse_args()
    stride = 4 if args.quick else 1
    fcl_stride = args.fcl_stride or (48 if args.quick else 12)

    hand = sqgrasp.barrett_hand()
    gs = sqgrasp.paper_protocol().sample()
    meshes = {(e1, e2): Superquadric(e1, e2).mesh(25) for e1, e2 in sqgrasp.paper_training_set()}
    res: dict = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "node": platform.node()},
                 "protocol": f"paper_protocol(): {len(gs.e1)} grasps, 9 shapes, mesh resolution 25",
                 "graspit_ms": GRASPIT_MS}
    header = (f"{'single thread, medians in ms':<34} {'grasps':>6} {'place':>7} {'approach':>8} {'close':>7} "
              f"{'contacts':>8} {'total':>8} {'grasps/s':>9} {'dist.q':>6} {'iter':>5}")
    print(header)
    print("-" * len(header))

    # 1. Paper protocol, single thread: fast path on the whole protocol (quality off, then on), and the
    # FCL path against the fast path on the same subset, interleaved so both see the same machine load.
    full = by_shape(gs, stride)
    res["fast"] = run_set(hand, gs, full, meshes=meshes, compute_quality=False)
    print(fmt_row("exact distance, quality off", res["fast"]))
    res["fast_quality"] = run_set(hand, gs, full, meshes=meshes, compute_quality=True)
    print(fmt_row("exact distance, quality on", res["fast_quality"]))
    sub = by_shape(gs, fcl_stride)
    res["fcl_subset"] = run_set(hand, gs, sub, meshes=meshes, compute_quality=False, reference_distances=True)
    res["fast_subset"] = run_set(hand, gs, sub, meshes=meshes, compute_quality=False)
    print(fmt_row(f"FCL path (1/{fcl_stride} subset)", res["fcl_subset"]))
    print(fmt_row("exact distance (same subset)", res["fast_subset"]))
    f, s = res["fcl_subset"], res["fast_subset"]
    res["speedup_subset"] = {
        "median_total": f["median_total_ms"] / s["median_total_ms"],
        "grasps_per_s": s["grasps_per_s"] / f["grasps_per_s"],
        **{k: f["median_ms"][k] / max(s["median_ms"][k], 1e-12) for k in ("approach", "close", "contacts")},
    }
    print(f"{'GraspIt! 4.0 (dependencies.md)':<34} {'':>6} {'':>7} {GRASPIT_MS['approach']:>8.3f} "
          f"{GRASPIT_MS['close']:>7.3f} {'':>8} {GRASPIT_MS['total'] - GRASPIT_MS['quality']:>8.3f}  (no quality)")
    sp = res["speedup_subset"]
    print(f"speed-up over the FCL path: median grasp {sp['median_total']:.1f}x, grasps/s {sp['grasps_per_s']:.1f}x "
          f"(approach {sp['approach']:.1f}x, close {sp['close']:.1f}x, contacts {sp['contacts']:.1f}x); "
          f"over GraspIt! (13.4 ms without quality): {(GRASPIT_MS['total'] - GRASPIT_MS['quality']) / res['fast']['median_total_ms']:.0f}x")

    # 2. Threads: the fast path, test_many with 1 and 2 threads (wall time).
    print()
    tgroups = by_shape(gs, max(stride, 2))
    res["threads"] = {}
    for nt in (1, 2):
        r = run_set(hand, gs, tgroups, meshes=meshes, threads=nt, compute_quality=False)
        res["threads"][str(nt)] = {"grasps": r["grasps"], "wall_s": r["wall_s"], "cpu_s": r["cpu_s"],
                                   "grasps_per_s": r["grasps_per_s"]}
        print(f"threads {nt}: {r['grasps']} grasps in {r['wall_s']:.2f} s wall, {r['cpu_s']:.2f} s CPU, "
              f"{r['grasps_per_s']:.0f} grasps/s")
    load = os.getloadavg()[0]
    res["threads"]["load_average"] = load
    print(f"  2 threads / 1 thread: {res['threads']['2']['grasps_per_s'] / res['threads']['1']['grasps_per_s']:.2f}x "
          f"wall; CPU per grasp x{res['threads']['2']['cpu_s'] / res['threads']['1']['cpu_s']:.2f} "
          f"({os.cpu_count()} cores, load average {load:.1f} from other work)")

    # 3. Mesh resolution: both paths on a subset of every shape, and memory per tester.
    print()
    print(f"{'resolution':<11} {'triangles':>9} {'exact: approach':>15} {'close':>6} {'contacts':>8} {'total':>6}   "
          f"{'FCL: total':>10} {'ratio':>6} {'MB/tester':>9}")
    res["resolution"] = {}
    rgroups_fast = by_shape(gs, 8 if not args.quick else 32)
    rgroups_fcl = by_shape(gs, fcl_stride * 2)
    for resolution in (25, 50, 100):
        tris = len(Superquadric(1.0, 1.0).mesh(resolution).faces)
        fast = run_set(hand, gs, rgroups_fast, resolution=resolution, compute_quality=False)
        fcl = run_set(hand, gs, rgroups_fcl, resolution=resolution, compute_quality=False, reference_distances=True)
        mem = memory_per_tester(hand, resolution, False)
        res["resolution"][str(resolution)] = {"triangles": tris, "fast": fast, "fcl": fcl, "rss_per_tester_bytes": mem}
        m = fast["median_ms"]
        print(f"{resolution:<11} {tris:>9} {m['approach']:>15.3f} {m['close']:>6.3f} {m['contacts']:>8.3f} "
              f"{fast['median_total_ms']:>6.3f}   {fcl['median_total_ms']:>10.3f} "
              f"{fcl['median_total_ms'] / fast['median_total_ms']:>6.1f} {mem / 2**20:>9.2f}")
    r25, r100 = res["resolution"]["25"], res["resolution"]["100"]
    print(f"  25 -> 100: triangles x{r100['triangles'] / r25['triangles']:.1f}, exact median grasp "
          f"x{r100['fast']['median_total_ms'] / r25['fast']['median_total_ms']:.1f}, FCL "
          f"x{r100['fcl']['median_total_ms'] / r25['fcl']['median_total_ms']:.1f}; memory: RSS growth per tester "
          f"built (FCL BVH, box tree and the exact-distance tree; medians in ms)")

    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    print(f"\nwrote {out}")


if __name__ == "__main__":
    main()
