"""Resident memory over 100,000 grasps in one process (issue 10): the tester must not grow.

    .venv/bin/python benchmarks/memory_soak.py [--grasps 100000] [--json benchmarks/results/memory.json]

Prints RSS after every 10,000 grasps; the growth after the first batch is what matters.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

import numpy as np

import sqgrasp
from sqgrasp import Superquadric


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grasps", type=int, default=100_000)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    hand = sqgrasp.barrett_hand()
    shapes = sqgrasp.paper_training_set()
    testers = [sqgrasp.GraspTester(hand, Superquadric(*s).mesh()) for s in shapes]
    rng = np.random.default_rng(0)
    rows, done, t0 = [], 0, time.perf_counter()
    while done < a.grasps:
        k = (done // 1000) % len(shapes)
        sq = Superquadric(*shapes[k])
        eta, omega = rng.uniform(-1.5, 1.5, 1000), rng.uniform(-np.pi, np.pi, 1000)
        testers[k].test_many(sq.surface_point(eta, omega), sq.normal(eta, omega), rng.uniform(0, 2 * np.pi, 1000),
                             rng.uniform(0, np.pi / 2, 1000), threads=2, contacts=True)
        done += 1000
        if done % 10_000 == 0:
            rows.append({"grasps": done, "rss_mb": round(rss_mb(), 1), "s": round(time.perf_counter() - t0, 1)})
            print(rows[-1], flush=True)
    growth = rows[-1]["rss_mb"] - rows[0]["rss_mb"]
    print(f"RSS growth from {rows[0]['grasps']:,} to {rows[-1]['grasps']:,} grasps: {growth:+.1f} MB")
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps({"rows": rows, "growth_mb": growth}, indent=2))


if __name__ == "__main__":
    main()
