"""Planning the best grasp of any object (issue 18): random vs search vs learned vs learned+search, measured
against the best of many random grasps, in one run.

Objects: the paper's three test shapes, (1, 0.3), (0.6, 0.5), (1.3, 0.2), and real meshes from pybullet_data
(loaded as the real-object tests load them). For each object and budget (25, 50, 100, 200, 400 simulations)
the simulated quality of the returned grasp, median over `--seeds` seeds, for:

- random: uniform grasps on the surface (a budget's grasps are a prefix of the largest budget's, so one
  run per seed gives every budget);
- search: sqgrasp.search_grasps alone;
- learned: the shipped prior's candidates as sqgrasp.plan takes them (the paper-layout GP's 5 on the
  paper's shapes; on a mesh the geometry prior's best 10 on the mesh itself, sqgrasp.geometry_prior),
  simulated, median over the seeds; it spends 5 or 10 simulations whatever the budget;
- learned+search: the learned grasps seed the search, and on a mesh the geometry prior screens its
  generations (sqgrasp.plan's default);
- on meshes, at 200 simulations only: the search seeded by the fitted superquadric's GP prior (the any-axes
  GP, sqgrasp.shape_prior, transferred both ways, 10 grasps): plan's default before the geometry prior.

The reference "optimum" is the best of `--optimum` random grasps (10,000 by default). Also measured: the
quality the transfer loses (the candidates' best on the fitted superquadric against their best on the
mesh, per transfer mode), how extreme the reference is (its second and tenth best as shares of its best,
and what another `--optimum` random grasps of another seed reach: the same effort run again), and the
time of one sqgrasp.plan call at 200 simulations (fit and model load
included; the priors loaded once before), median of `--timing-repeats` in this (warm) process, and the
cold start: a fresh Python process importing sqgrasp and planning the first mesh once (`--cold`).

    .venv/bin/python benchmarks/bench_plan.py [--seeds 10] [--seed-offset 0] [--optimum 10000] [--meshes 20]
        [--threads 2] [--no-independent] [--json benchmarks/results/bench_plan.json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

import sqgrasp
from sqgrasp.planning import _prior_for, learned_seeds, prepare_object, prior_seeds
from sqgrasp.search import random_grasps, search_grasps, surface_pool

BUDGETS = (25, 50, 100, 200, 400)
PAPER_SHAPES = ((1.0, 0.3), (0.6, 0.5), (1.3, 0.2))
MESHES = [  # (file, units, scale), as tests/python/test_real_objects.py loads them, then more URDF objects
    ("duck.obj", "m", 0.1), ("bunny.obj", "m", 0.1), ("soccerball.obj", "m", 0.2), ("lego/lego.obj", "m", 0.5),
    ("torus/torus_textured.obj", "m", 0.1), ("objects/mug.obj", "m", 1.0), ("sphere_smooth.obj", "m", 0.05),
    ("teddy_vhacd.urdf", None, None), ("duck_vhacd.urdf", None, None), ("cube.obj", "m", 0.08),
] + [(f"random_urdfs/{i:03d}/{i:03d}.urdf", None, None) for i in range(20)]


def _objects(n_meshes: int) -> list[tuple[str, object]]:
    import pybullet_data

    out: list[tuple[str, object]] = [(f"sq({a:g}, {b:g})", sqgrasp.Superquadric(a, b)) for a, b in PAPER_SHAPES]
    for name, units, scale in MESHES[:n_meshes]:
        obj = sqgrasp.load_mesh(os.path.join(pybullet_data.getDataPath(), name), units=units, scale=scale)
        out.append((name.split("/")[-1], obj))
    return out


def _one_object(label: str, obj: object, args: argparse.Namespace, hand: object) -> dict:
    t0 = time.perf_counter()
    target, shape, fit = prepare_object(obj, 0, True)
    # what plan itself does: a superquadric is planned on by its shipped GP prior; a mesh by the geometry
    # prior on the mesh (its seeds, and its screen of the search's generations), no fit
    plan_shape = shape if target is shape else None
    tester = sqgrasp.GraspTester(hand, target)
    reference = random_grasps(tester, args.optimum, seed=10**6, threads=args.threads)
    optimum = reference.quality
    row: dict = {"object": label, "optimum": optimum}
    if args.independent and optimum > 0:  # how far the reference sits above what the same effort finds again
        ranked = np.sort(reference.evaluated.quality)[::-1]
        again = random_grasps(tester, args.optimum, seed=10**6 + 1, threads=args.threads).quality
        row["reference"] = {"second": float(ranked[min(1, len(ranked) - 1)] / optimum),
                            "tenth": float(ranked[min(9, len(ranked) - 1)] / optimum),
                            "independent": float(again / optimum)}
    fseeds = None
    if fit is not None:  # what the transfer loses: the candidates on the fitted superquadric, then on the mesh
        fseeds, _ = learned_seeds(_prior_for(shape), target, shape, 5)  # the same for every seed
        q = tester.test_many(fseeds.points, fseeds.normals, fseeds.rolls, fseeds.spreads, threads=args.threads).quality
        on_sq = sqgrasp.GraspTester(hand, shape)
        k = len(q) // 2
        q_sq = on_sq.test_many(fseeds.points[:k], fseeds.normals[:k], fseeds.rolls[:k], fseeds.spreads[:k]).quality
        row["transfer"] = {"on_fit": float(q_sq.max()), "keep": float(q[:k].max()), "project": float(q[k:].max()),
                           "fit_residual_mm": fit.residual, "fit_e": [fit.shape.e1, fit.shape.e2]}
    curves = {s: {b: [] for b in BUDGETS} for s in ("random", "search", "learned+search")}
    learned, fitted = [], []
    for s in range(args.seed_offset, args.seed_offset + args.seeds):
        pool = surface_pool(tester, seed=s)
        rnd = random_grasps(tester, max(BUDGETS), seed=s, threads=args.threads, pool=pool)
        seeds, _, screen = prior_seeds(None, target, plan_shape, 5, tester=tester, pool=pool, seed=s)
        q = tester.test_many(seeds.points, seeds.normals, seeds.rolls, seeds.spreads, threads=args.threads).quality
        learned.append(float(q.max()))
        row["learned_simulations"] = len(q)
        for b in BUDGETS:
            curves["random"][b].append(float(rnd.history[b - 1]))
            curves["search"][b].append(search_grasps(tester, b, s, threads=args.threads, pool=pool).quality)
            curves["learned+search"][b].append(
                search_grasps(tester, b, s, seeds[:b], threads=args.threads, pool=pool, screen=screen).quality)
        if fseeds is not None:  # the fitted superquadric's prior as plan ran it before the geometry prior, at 200
            fitted.append(search_grasps(tester, 200, s, fseeds, threads=args.threads, pool=pool).quality)
    row["learned"] = float(np.median(learned))
    if fitted:
        row["fitted_prior_search_200"] = float(np.median(fitted))
    row["median"] = {k: {b: float(np.median(v)) for b, v in c.items()} for k, c in curves.items()}
    times, cpu = [], []
    for _ in range(args.timing_repeats):
        t, c = time.perf_counter(), time.process_time()
        sqgrasp.plan(obj, hand, budget=200, seed=0, threads=args.threads)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    row["plan_200_s"] = float(np.median(times))
    row["plan_200_cpu_s"] = float(np.median(cpu))  # all threads' CPU: what a shared machine cannot inflate
    row["bench_s"] = time.perf_counter() - t0
    return row


def _table(rows: list[dict], n_opt: int) -> str:
    lines = ["| budget | random | search | learned (5-10 sims) | learned+search | learned+search > random |",
             "|---|---|---|---|---|---|"]
    for b in BUDGETS:
        ratio = {k: [r["median"][k][b] / r["optimum"] for r in rows if r["optimum"] > 0]
                 for k in ("random", "search", "learned+search")}
        learned = [r["learned"] / r["optimum"] for r in rows if r["optimum"] > 0]
        beats = sum(r["median"]["learned+search"][b] > r["median"]["random"][b] for r in rows)
        lines.append(f"| {b} | {np.median(ratio['random']):.3f} | {np.median(ratio['search']):.3f} | "
                     f"{np.median(learned):.3f} | {np.median(ratio['learned+search']):.3f} | {beats}/{len(rows)} |")
    at200 = [r["median"]["learned+search"][200] / r["optimum"] for r in rows if r["optimum"] > 0]
    lines.append("")
    lines.append(f"learned+search at 200 simulations is >= 0.97 of the optimum on {sum(a >= 0.97 for a in at200)}/"
                 f"{len(at200)} objects.")
    fitted = [r for r in rows if "fitted_prior_search_200" in r and r["optimum"] > 0]
    if fitted:
        old_prior = [r["fitted_prior_search_200"] / r["optimum"] for r in fitted]
        new_prior = [r["median"]["learned+search"][200] / r["optimum"] for r in fitted]
        lines.append(f"On the {len(fitted)} meshes at 200 simulations: seeded by the geometry prior and screened "
                     f"(plan's default) {np.median(new_prior):.3f} of the optimum on the median mesh, seeded by the "
                     f"fitted superquadric's GP prior instead {np.median(old_prior):.3f} (better on "
                     f"{sum(a > b for a, b in zip(new_prior, old_prior))}/{len(fitted)}).")
    lines.append("")
    lines.append(f"Per object at 200 simulations (median over seeds; optimum = best of {n_opt:,} random):")
    lines.append("")
    lines.append("| object | optimum | random | search | learned | learned+search | plan(200) s |")
    lines.append("|---|---|---|---|---|---|---|")
    for r in rows:
        m = r["median"]
        lines.append(f"| {r['object']} | {r['optimum']:.3f} | {m['random'][200]:.3f} | {m['search'][200]:.3f} | "
                     f"{r['learned']:.3f} | {m['learned+search'][200]:.3f} | {r['plan_200_s']:.3f} |")
    ref = [r["reference"] for r in rows if "reference" in r]
    if ref:
        again = [x["independent"] for x in ref]
        lines.append("")
        lines.append(f"The reference itself (median over {len(ref)} objects): the second best of the {n_opt:,} random grasps is "
                     f"{np.median([x['second'] for x in ref]):.3f} of the best, the tenth {np.median([x['tenth'] for x in ref]):.3f}; "
                     f"another {n_opt:,} random grasps (another seed) reach {np.median(again):.3f} of it "
                     f"(>= 0.97 on {sum(a >= 0.97 for a in again)}/{len(ref)} objects).")
    tr = [r["transfer"] for r in rows if "transfer" in r]
    if tr:
        lines.append("")
        lines.append(f"Transfer (best of the 5 learned candidates, median over {len(tr)} meshes): on the fitted "
                     f"superquadric {np.median([t['on_fit'] for t in tr]):.3f}, on the mesh with the palm pose kept "
                     f"{np.median([t['keep'] for t in tr]):.3f}, moved along the normal "
                     f"{np.median([t['project'] for t in tr]):.3f}; keep >= project on "
                     f"{sum(t['keep'] >= t['project'] for t in tr)}/{len(tr)}.")
    lines.append(f"Time of sqgrasp.plan at 200 simulations: median {np.median([r['plan_200_s'] for r in rows]):.3f} s "
                 f"(max {max(r['plan_200_s'] for r in rows):.3f} s) over {len(rows)} objects; CPU time (all threads) "
                 f"median {np.median([r['plan_200_cpu_s'] for r in rows]):.3f} s.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--seed-offset", type=int, default=0, help="the seeds are seed_offset .. seed_offset + seeds - 1")
    p.add_argument("--no-independent", dest="independent", action="store_false",
                   help="skip the second reference-sized random run (how far the optimum sits above a rerun)")
    p.add_argument("--optimum", type=int, default=10_000, help="random grasps for the reference optimum")
    p.add_argument("--meshes", type=int, default=20, help=f"real meshes (at most {len(MESHES)})")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--timing-repeats", type=int, default=3)
    p.add_argument("--json", default=None, help="also write the rows here")
    p.add_argument("--cold", type=int, default=3, help="fresh processes timing import + a first plan (0: none)")
    args = p.parse_args(argv)
    hand = sqgrasp.barrett_hand()
    cold = [_cold_start(args.threads) for _ in range(args.cold)]
    rows = []
    for label, obj in _objects(args.meshes):
        rows.append(_one_object(label, obj, args, hand))
        r = rows[-1]
        print(f"{label}: optimum {r['optimum']:.3f}, at 200: random {r['median']['random'][200]:.3f}, search "
              f"{r['median']['search'][200]:.3f}, learned {r['learned']:.3f}, learned+search "
              f"{r['median']['learned+search'][200]:.3f}; plan(200) {r['plan_200_s']:.3f} s ({r['bench_s']:.0f} s)",
              file=sys.stderr, flush=True)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump({"args": vars(args), "rows": rows}, fh, indent=1)
    print(f"bench_plan: {len(rows)} objects, {args.seeds} seeds, optimum = best of {args.optimum:,} random, "
          f"{args.threads} threads")
    print(_table(rows, args.optimum))
    if cold:
        print(f"Cold start (a fresh process: import sqgrasp, load duck.obj, one sqgrasp.plan at 200 simulations), "
              f"median of {len(cold)}: import {np.median([c['import_s'] for c in cold]):.2f} s, first plan "
              f"{np.median([c['plan_s'] for c in cold]):.2f} s.")
    return 0


_COLD = """
import time
t0 = time.perf_counter()
import os, sqgrasp, pybullet_data
t1 = time.perf_counter()
duck = sqgrasp.load_mesh(os.path.join(pybullet_data.getDataPath(), "duck.obj"), units="m", scale=0.1)
t2 = time.perf_counter()
sqgrasp.plan(duck, budget=200, seed=0, threads={threads})
print(t1 - t0, time.perf_counter() - t2)
"""


def _cold_start(threads: int) -> dict:
    import subprocess

    out = subprocess.run([sys.executable, "-c", _COLD.format(threads=threads)], check=True, capture_output=True,
                         text=True).stdout.split()
    return {"import_s": float(out[0]), "plan_s": float(out[1])}


if __name__ == "__main__":
    raise SystemExit(main())
