"""Dynamic validation (issue 20) on a sample of the paper's grasps: time per validation and the held
fraction against the paper's epsilon quality.

    .venv/bin/python benchmarks/bench_dynamics.py              # 500 grasps, a few minutes on 2 cores
    .venv/bin/python benchmarks/bench_dynamics.py --n 100      # quicker
    .venv/bin/python benchmarks/bench_dynamics.py --protocol lift --n 120 --seed 1 --sensitivity

Draws `--n` grasps at random (seed `--seed`) from the 14,400 of `sqgrasp.paper_protocol()`, tests them
kinematically (one tester per shape), validates the ok ones with `GraspTester.validate` (`--protocol`,
six_axis, lift or shake, at its defaults) on `--threads` threads, and prints: the median single-thread time per validation
(`--timed` grasps spread over the shapes, each timed alone; and the held ones, which run every
phase), the outcome counts, and the held fraction in epsilon bins; with --sensitivity also the held
rate with the time step halved, iterations doubled, friction -/+25 % and every phase run in full
(rest_time 0: no phase ends early at rest). Writes benchmarks/results/dynamics.json (dynamics_lift.json for --protocol lift).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import platform
import time

import numpy as np

import sqgrasp
from sqgrasp import Superquadric
from sqgrasp.dynamics import OUTCOME_NAMES, epsilon_as_proxy, held_by_epsilon

HERE = pathlib.Path(__file__).resolve().parent
BINS = (("0 (no FC)", 0.0, 0.0), ("(0, 0.05)", 0.0, 0.05), ("[0.05, 0.1)", 0.05, 0.1), ("[0.1, 0.2)", 0.1, 0.2),
        ("[0.2, 0.3)", 0.2, 0.3), ("[0.3, 1)", 0.3, 1.0))
"""Epsilon bins as sqgrasp.dynamics.EPSILON_BINS (epsilon exactly 0 is no force closure, as everywhere in
sqgrasp), with the low end split at 0.05."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500, help="grasps drawn from the paper's 14,400")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--timed", type=int, default=40, help="grasps timed one at a time, single thread")
    ap.add_argument("--protocol", choices=("six_axis", "lift", "shake"), default="six_axis")
    ap.add_argument("--sensitivity", action="store_true",
                    help="also the held rate with the time step halved, iterations doubled, friction -/+25 %%, phases in full")
    args = ap.parse_args()

    hand = sqgrasp.barrett_hand()
    gs = sqgrasp.paper_protocol().sample()
    pick = np.sort(np.random.default_rng(args.seed).choice(len(gs), size=min(args.n, len(gs)), replace=False))
    eps, held, outcome, ok_all, times, timed_held, timed_steps = [], [], [], [], [], [], []
    variants = {"time step / 2": {"time_step": 0.001}, "iterations x 2": {"solver_iterations": 100},
                "friction -25 %": {"friction_scale": 0.75}, "friction +25 %": {"friction_scale": 1.25},
                "phases in full": {"rest_time": 0.0}}
    variant_held: dict[str, list] = {k: [] for k in variants}
    per_shape = -(-args.timed // len(sqgrasp.paper_training_set()))  # the timed grasps spread over the shapes
    wall = 0.0
    for e1, e2 in sqgrasp.paper_training_set():
        idx = pick[(gs.e1[pick] == e1) & (gs.e2[pick] == e2)]
        if not len(idx):
            continue
        t = sqgrasp.GraspTester(hand, Superquadric(e1, e2).mesh(), compute_volume=False)
        b = t.test_many(gs.points[idx], gs.normals[idx], gs.roll[idx], gs.spread[idx], threads=args.threads)
        t0 = time.perf_counter()
        v = t.validate(b, protocol=args.protocol, threads=args.threads)
        wall += time.perf_counter() - t0
        ok = b.status == 0
        if args.sensitivity:
            for name, kw in variants.items():
                variant_held[name].append(t.validate(b, protocol=args.protocol, threads=args.threads, **kw).held[ok])
        eps.append(b.quality[ok])
        held.append(v.held[ok])
        outcome.append(v.outcome[ok])
        ok_all.append(ok)
        for i in np.nonzero(ok)[0][:per_shape]:
            g = t.test(gs.points[idx[i]], gs.normals[idx[i]], float(gs.roll[idx[i]]), float(gs.spread[idx[i]]))
            t0 = time.perf_counter()
            one = t.validate(g, protocol=args.protocol, threads=1)
            times.append(time.perf_counter() - t0)
            timed_held.append(bool(one.held[0]))
            timed_steps.append(int(one.steps[0]))
    eps, held, outcome = np.concatenate(eps), np.concatenate(held), np.concatenate(outcome)
    n_ok = len(eps)

    print(f"dynamic validation ({args.protocol}), {len(pick)} grasps of paper_protocol() (seed {args.seed}), "
          f"{n_ok} kinematically ok")
    print(f"time per validation, single thread: median {1e3 * np.median(times):.1f} ms "
          f"(p90 {1e3 * np.percentile(times, 90):.1f} ms, {len(times)} grasps)")
    times, timed_held, timed_steps = np.asarray(times), np.asarray(timed_held), np.asarray(timed_steps)
    full = float(np.median(times[timed_held])) if timed_held.any() else float("nan")
    per_step = float(np.sum(times) / np.sum(timed_steps))
    print(f"  held grasps (every phase run, to rest or in full; {int(timed_held.sum())} timed): median {1e3 * full:.1f} ms; "
          f"{1e6 * per_step:.0f} us a simulation step (a run stops at its first failure)")
    print(f"batch wall time on {args.threads} threads: {wall:.1f} s ({1e3 * wall / max(n_ok, 1):.1f} ms a grasp)")
    counts = {name: int(np.sum(outcome == k)) for k, name in enumerate(OUTCOME_NAMES)}
    print("outcomes:", ", ".join(f"{k} {v}" for k, v in counts.items()))
    print(f"held overall: {held.mean():.3f}")
    print(f"{'epsilon':>14} {'grasps':>7} {'held':>6} {'fraction':>8}")
    validated = np.ones(len(eps), dtype=bool)  # every grasp here was validated
    rows = []
    for b in held_by_epsilon(eps, held, validated, bins=BINS):
        frac = float("nan") if b["rate"] is None else b["rate"]
        rows.append({"bin": b["bin"], "grasps": b["grasps"], "held": b["held"], "fraction": frac})
        print(f"{b['bin']:>14} {b['grasps']:7d} {b['held']:6d} {frac:8.3f}")
    proxy = epsilon_as_proxy(eps, held, validated)
    corr = float("nan") if proxy["correlation"] is None else proxy["correlation"]
    print(f"force-closure grasps that fail: {proxy['force_closure_failed']} of {proxy['force_closure']}; "
          f"zero-epsilon grasps that hold: {proxy['zero_epsilon_held']} of {proxy['zero_epsilon']}; "
          f"point-biserial correlation {corr:.3f}")
    sensitivity = {}
    if args.sensitivity:
        for name in variants:
            h = np.concatenate(variant_held[name])
            sensitivity[name] = float(h.mean())
            print(f"{name:>15}: held {h.mean():.3f} (defaults {held.mean():.3f}), same outcome on "
                  f"{np.mean(h == held):.3f} of the grasps")
    out = {"date": time.strftime("%Y-%m-%d"), "machine": platform.platform(), "n": len(pick), "n_ok": n_ok,
           "seed": args.seed, "threads": args.threads, "protocol": args.protocol, "median_ms": 1e3 * float(np.median(times)),
           "p90_ms": 1e3 * float(np.percentile(times, 90)),
           "held_median_ms": 1e3 * full, "us_per_step": 1e6 * per_step, "batch_wall_s": wall, "outcomes": counts,
           "held_fraction": float(held.mean()), "bins": rows, "correlation": corr,
           "fc_fail": proxy["force_closure_failed"], "fc": proxy["force_closure"], "zero_hold": proxy["zero_epsilon_held"],
           "zero": proxy["zero_epsilon"], "sensitivity": sensitivity}
    (HERE / "results").mkdir(exist_ok=True)
    name = "dynamics.json" if args.protocol == "six_axis" else f"dynamics_{args.protocol}.json"
    (HERE / "results" / name).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
