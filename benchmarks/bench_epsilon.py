"""Epsilon speed: the fast expanding-polytope method against CGAL's hull and scipy's qhull on the same
grasp wrench sets, in the same run.

    .venv/bin/python benchmarks/bench_epsilon.py [--sets 300] [--repeats 5] [--out benchmarks/results/epsilon.json]

Sets: 3, 4, 6 and 8 contacts on random superellipsoids (normals into the object, mu uniform in
0.2..1.0, 8 pyramid edges, torques about the centre over R = |semi-axes|). The C++ methods are timed
inside C++ (sqgrasp._core.quality_batch, std::chrono per evaluation, so Python's overhead is not in
them); qhull through scipy.spatial.ConvexHull with default options, timed per call with
time.perf_counter. Each fast set is run `repeats` times and its median kept. Medians and p99 are over
the sets; ratios are of medians measured side by side. Prints a table and writes JSON (the results
folder is git-ignored: numbers belong to the machine that made them).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from sqgrasp import Superquadric, _core, quality

FAST, HULL = _core.QualityMethod.Fast, _core.QualityMethod.Hull


def grasp_sets(contacts: int, count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """`count` wrench arrays of `contacts` random contacts each."""
    out = []
    for _ in range(count):
        sq = Superquadric(rng.uniform(0.2, 1.8), rng.uniform(0.2, 1.8), a=rng.uniform(0.5, 1.0, 3))
        eta = rng.uniform(-np.pi / 2, np.pi / 2, contacts)
        omega = rng.uniform(-np.pi, np.pi, contacts)
        out.append(quality.wrenches(sq.surface_point(eta, omega), -sq.normal(eta, omega),
                                    rng.uniform(0.2, 1.0, contacts), torque_scale=float(np.linalg.norm(sq.semi_axes))))
    return out


def qhull_epsilon(w: np.ndarray) -> tuple[float, float]:
    """(epsilon, seconds) from scipy's qhull; "QJ" only when the default options raise."""
    t0 = time.perf_counter()
    try:
        hull = ConvexHull(w)
    except QhullError:
        hull = ConvexHull(w, qhull_options="QJ")
    eps = max(0.0, float(np.min(-hull.equations[:, -1])))
    return eps, time.perf_counter() - t0


def us(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q) * 1e6)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", type=int, default=300, help="wrench sets per contact count (default 300)")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs of each fast evaluation (default 5)")
    ap.add_argument("--contacts", type=int, nargs="+", default=[3, 4, 6, 8])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "epsilon.json")
    args = ap.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    rows: list[dict[str, Any]] = []
    header = (f"{'contacts':>8} {'sets':>5} {'FC %':>5} | {'fast med':>9} {'p99':>8} | {'hull med':>9} {'p99':>8} | "
              f"{'qhull med':>9} {'p99':>8} | {'qhull/fast':>10} {'hull/fast':>9} | {'fast+vol med':>12} | {'max |fast-qhull|':>16}")
    print("epsilon, microseconds per evaluation (same sets, same run)")
    print(header)
    print("-" * len(header))
    for k in args.contacts:
        sets = grasp_sets(k, args.sets, rng)
        fast = _core.quality_batch(sets, FAST, False, repeats=args.repeats)
        fast_s = np.median(fast["seconds"], axis=0)
        fast_vol = _core.quality_batch(sets, FAST, True)
        hull = _core.quality_batch(sets, HULL, False)
        hull_s = hull["seconds"][0]
        q = np.array([qhull_epsilon(w) for w in sets])
        err = float(np.max(np.abs(fast["epsilon"] - q[:, 0])))
        err_hull = float(np.max(np.abs(fast["epsilon"] - hull["epsilon"])))
        row = {
            "contacts": k, "sets": len(sets), "wrenches": 8 * k, "force_closure_rate": float(fast["force_closure"].mean()),
            "fast_us": {"median": us(fast_s, 50), "p99": us(fast_s, 99), "max": us(fast_s, 100)},
            "fast_with_volume_us": {"median": us(fast_vol["seconds"][0], 50), "p99": us(fast_vol["seconds"][0], 99)},
            "hull_us": {"median": us(hull_s, 50), "p99": us(hull_s, 99)},
            "qhull_us": {"median": us(q[:, 1], 50), "p99": us(q[:, 1], 99)},
            "ratio_qhull_over_fast": float(np.median(q[:, 1]) / np.median(fast_s)),
            "ratio_hull_over_fast": float(np.median(hull_s) / np.median(fast_s)),
            "max_abs_fast_minus_qhull": err, "max_abs_fast_minus_hull": err_hull,
            "fast_fallbacks_to_hull": int((fast["method"] == 1).sum()),
            "fast_with_volume_fallbacks_to_hull": int((fast_vol["method"] == 1).sum()),
        }
        rows.append(row)
        print(f"{k:>8} {len(sets):>5} {100 * row['force_closure_rate']:>5.0f} | {row['fast_us']['median']:>9.1f} "
              f"{row['fast_us']['p99']:>8.1f} | {row['hull_us']['median']:>9.0f} {row['hull_us']['p99']:>8.0f} | "
              f"{row['qhull_us']['median']:>9.0f} {row['qhull_us']['p99']:>8.0f} | {row['ratio_qhull_over_fast']:>9.0f}x "
              f"{row['ratio_hull_over_fast']:>8.0f}x | {row['fast_with_volume_us']['median']:>12.0f} | {err:>16.2e}")
    result = {
        "benchmark": "epsilon", "command": "benchmarks/bench_epsilon.py " + " ".join(argv or []),
        "machine": {"node": platform.node(), "processor": platform.processor(), "python": platform.python_version()},
        "repeats": args.repeats, "seed": args.seed, "rows": rows,
        "notes": "fast and hull timed in C++ (std::chrono per evaluation); qhull = scipy ConvexHull default "
                 "options incl. Python call overhead; fast+vol = fast epsilon, its polytope grown on into the whole hull (quickhull)",
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
