"""How good must the learned prior be for the planner's goal (issue 18)? learned+search at 200 simulations,
seeded with the superquadric prior (the GP on the shape, or on a mesh's fitted superquadric), with "oracle"
seeds of known quality and (on meshes) with the geometry prior as sqgrasp.plan runs it (its seeds drawn
per seed, its screen), on bench_plan's objects.

bench_plan measures learned+search at 200 simulations at 0.939 of the optimum on the median object, against
a goal of 0.97. This asks where the shortfall comes from: the search, or the prior that seeds it. For each
object the oracle seeds are 5 grasps of an independent run of `--pool` random grasps (another seed than the
reference's) whose simulated quality lies in a band of the optimum (`--bands`, e.g. 0.80-0.88), spread over
the band by rank. The search is sqgrasp.search_grasps exactly as sqgrasp.plan runs it (the seeds count against
the budget and give way when they are not the best found), median over `--seeds` seeds. The optimum is the
best of `--optimum` random grasps with bench_plan's seed, so the shares read as bench_plan's.

    .venv/bin/python benchmarks/bench_plan_prior.py [--bands 0.5-0.6,0.7-0.8,0.8-0.88] [--seeds 10]
        [--meshes 20] [--optimum 10000] [--pool 10000] [--threads 2] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

import sqgrasp
from bench_plan import _objects
from sqgrasp.planning import _prior_for, learned_seeds, prepare_object, prior_seeds
from sqgrasp.search import GraspCandidates, SearchResult, random_grasps, search_grasps, surface_pool

BUDGET = 200
N_SEEDS = 5  # as many as the prior's candidates on a superquadric


def _band(arg: str) -> tuple[float, float]:
    lo, hi = (float(v) for v in arg.split("-"))
    if not 0.0 <= lo <= hi:
        raise argparse.ArgumentTypeError(f"band {arg!r}: allowed LOW-HIGH with 0 <= LOW <= HIGH")
    return lo, hi


def oracle_seeds(pool_run: SearchResult, optimum: float, lo: float, hi: float) -> GraspCandidates | None:
    """N_SEEDS grasps of `pool_run` (a SearchResult of random grasps) with quality in [lo, hi] x optimum,
    spread over the band by rank (the best first); None when the band holds none."""
    ev = pool_run.evaluated
    share = ev.quality / optimum
    inside = np.flatnonzero((share >= lo) & (share <= hi))
    if len(inside) == 0:
        return None
    inside = inside[np.argsort(-share[inside], kind="stable")]
    pick = inside[np.unique(np.linspace(0, len(inside) - 1, N_SEEDS).round().astype(int))]
    return GraspCandidates(ev.points[pick], ev.normals[pick], ev.rolls[pick], ev.spreads[pick])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bands", default="0.5-0.6,0.7-0.8,0.8-0.88",
                    help="comma-separated LOW-HIGH shares of the optimum for the oracle seeds")
    ap.add_argument("--seeds", type=int, default=10, help="search seeds (medians)")
    ap.add_argument("--meshes", type=int, default=20, help="pybullet_data meshes after the three test shapes")
    ap.add_argument("--optimum", type=int, default=10_000, help="random grasps for the reference optimum")
    ap.add_argument("--pool", type=int, default=10_000, help="random grasps the oracle seeds are drawn from")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args(argv)
    bands = [_band(b) for b in args.bands.split(",") if b]
    hand = sqgrasp.barrett_hand()
    rows = []
    t0 = time.perf_counter()
    for label, obj in _objects(args.meshes):
        target, shape, _ = prepare_object(obj, 0, True)
        tester = sqgrasp.GraspTester(hand, target)
        optimum = random_grasps(tester, args.optimum, seed=10**6, threads=args.threads).quality
        pool_run = random_grasps(tester, args.pool, seed=10**6 + 2, threads=args.threads)
        prior, _ = learned_seeds(_prior_for(shape), target, shape, N_SEEDS)
        arms: dict[str, GraspCandidates | None] = {"superquadric prior": prior}
        arms.update({f"oracle {lo:g}-{hi:g}": oracle_seeds(pool_run, optimum, lo, hi) for lo, hi in bands})
        row: dict = {"object": label, "optimum": optimum, "arms": {}}
        if target is not shape:  # plan's default on a mesh: the geometry prior's seeds (per seed) and screen
            runs = []
            for s in range(args.seeds):
                pool = surface_pool(tester, seed=s)
                seeds, _, screen = prior_seeds(None, target, None, N_SEEDS, tester=tester, pool=pool, seed=s)
                runs.append(search_grasps(tester, BUDGET, s, seeds, threads=args.threads, pool=pool, screen=screen))
            row["arms"]["geometry prior"] = {"best_seed": float(np.median([r.best_seed_quality for r in runs])) / optimum,
                                             "found": float(np.median([r.quality for r in runs])) / optimum,
                                             "seeds": 2 * N_SEEDS}
        for name, seeds in arms.items():
            if seeds is None:
                row["arms"][name] = None
                continue
            runs = [search_grasps(tester, BUDGET, s, seeds, threads=args.threads, pool=surface_pool(tester, seed=s))
                    for s in range(args.seeds)]
            best_seed = runs[0].best_seed_quality  # the seeds are simulated as given, the same in every run
            row["arms"][name] = {"best_seed": best_seed / optimum,
                                 "found": float(np.median([r.quality for r in runs])) / optimum, "seeds": len(seeds)}
        rows.append(row)
        print(label, " | ".join(f"{k}: -" if v is None else f"{k}: {v['best_seed']:.3f} -> {v['found']:.3f}"
                                for k, v in row["arms"].items()), flush=True)
    print(f"\nlearned+search at {BUDGET} simulations, median over {args.seeds} seeds, as shares of the best of "
          f"{args.optimum} random grasps; medians over the objects ({time.perf_counter() - t0:.0f} s)")
    print(f"{'seeds':<22} {'objects':>7} {'best seed':>10} {'found':>7} {'>= 0.97':>8}")
    for name in dict.fromkeys(k for r in rows for k in r["arms"]):
        got = [r["arms"][name] for r in rows if r["arms"].get(name) is not None]
        if not got:
            print(f"{name:<22} {0:>7} (no object has grasps in this band)")
            continue
        seed_q = np.array([g["best_seed"] for g in got])
        found = np.array([g["found"] for g in got])
        print(f"{name:<22} {len(got):>7} {np.median(seed_q):>10.3f} {np.median(found):>7.3f} "
              f"{int((found >= 0.97).sum()):>4}/{len(got)}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"args": vars(args), "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
