"""Learners, cross-validated hyper-parameters, all-data training and active learning (issue 21), measured on
the paper's dataset (`sqgrasp reproduce` writes it to report/data/paper; `--data` for another).

    .venv/bin/python benchmarks/bench_learners.py            # the modest default, ~10 minutes on 2 cores
    .venv/bin/python benchmarks/bench_learners.py --full     # 10,000 random grasps a shape for the optimum,
                                                             # the full grids, active learning to 3,600

Sections (each a table, all in benchmarks/results/learners.json):
1. paper split (best 150 a shape, 135 train / 15 test, seed 0): per learner the test error (std, the paper's
   measure; RMSE; Spearman), fit time, predict time per 10,000 grasps (medians of --repeats runs);
2. shape-grouped CV (GroupKFold, 3 folds over the 9 shapes) on the same 150 a shape: the error on shapes
   never seen in training;
3. hyper-parameters by grouped CV (sqgrasp.model_selection; the paper's SVR values are a candidate): what is
   picked and what it gains, and the picked SVR on the paper split;
4. planning: each learner's planned grasp (sqgrasp.learners.plan_grasp_any: for svr and gp the paper's
   ascent, no candidate search) simulated on the paper's three test shapes and on 10 more held-out
   superquadrics, against the best of --random-grasps random grasps of each shape (the "random optimum");
5. all data (selection "all", zero-quality grasps included): gbt and the two-stage model, test error on the
   paper's test grasps and planned quality, beside the paper-selection models;
6. active learning (sqgrasp.active, GP-UCB on force-closure grasps, the GP kernel learned on the first random
   draw and kept) against random sampling at equal
   numbers of simulations from a pool of the dataset minus the paper's test grasps (each label revealed is
   one simulation already run): the test error on the paper's test grasps and the planned quality on the
   three test shapes against simulations spent.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import sys
import time
import warnings
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from sqgrasp import learn, learners, model_selection
from sqgrasp._rng import stable_rng

HERE = pathlib.Path(__file__).resolve().parent
PAPER_SHAPES = ((1.0, 0.3), (0.6, 0.5), (1.3, 0.2))
PAPER_PLANNED = {"1.0,0.3": 0.405, "0.6,0.5": 0.277, "1.3,0.2": 0.383}  # the paper's SVR, planned grasps
LEARNER_PARAMS = {"svr": {}, "gp": {}, "gbt": {}, "mlp": {}}


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def held_out_shapes(n: int, seed: int = 0) -> list[tuple[float, float]]:
    """n superquadrics (e1, e2) in [0.2, 1.8]^2 at least 0.15 from the nine training shapes and the three test
    shapes (in max-norm), two decimals, from a fixed stream."""
    rng = stable_rng(seed, "bench_learners|held_out")
    taken = [(a, b) for a in (0.3, 1.0, 1.7) for b in (0.3, 1.0, 1.7)] + list(PAPER_SHAPES)
    out: list[tuple[float, float]] = []
    while len(out) < n:
        a, b = (round(float(v), 2) for v in rng.uniform(0.2, 1.8, 2))
        if all(max(abs(a - c), abs(b - d)) >= 0.15 for c, d in taken + out):
            out.append((a, b))
    return out


class Simulator:
    """A cached tester per shape; simulate planned grasps and random ones."""

    def __init__(self) -> None:
        from sqgrasp.hand import barrett_hand

        self.hand = barrett_hand()
        self.testers: dict[tuple[float, float], Any] = {}

    def tester(self, shape: tuple[float, float]) -> Any:
        from sqgrasp.shapes import Superquadric
        from sqgrasp.tester import GraspTester

        if shape not in self.testers:
            self.testers[shape] = GraspTester(self.hand, Superquadric(*shape).mesh(), object_material="metal")
        return self.testers[shape]

    def planned(self, model: Any, shape: tuple[float, float]) -> dict[str, float]:
        t0 = time.perf_counter()
        g = learners.plan_grasp_any(model, *shape)
        plan_s = time.perf_counter() - t0
        r = self.tester(shape).test(g.point, g.normal, g.roll, g.spread)
        return {"predicted": float(g.predicted_quality), "simulated": float(r.quality), "plan_s": plan_s}

    def random_optimum(self, shape: tuple[float, float], n: int) -> float:
        from sqgrasp.active import SimulatorPool

        pool = SimulatorPool([shape], n_per_shape=n, seed=0)
        pool._testers[shape] = self.tester(shape)
        return float(pool(np.arange(len(pool))).max())


def timed_fit(name: str, params: dict[str, Any], X: np.ndarray, y: np.ndarray, repeats: int) -> tuple[Any, float]:
    times, model = [], None
    for _ in range(repeats):
        model = learn.make_learner(name, **params)
        t0 = time.perf_counter()
        model.fit(X, y)
        times.append(time.perf_counter() - t0)
    return model, float(np.median(times))


def predict_time(model: Any, X: np.ndarray, repeats: int) -> float:
    rows = np.resize(X, (10_000, X.shape[1]))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.predict(rows)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def table(title: str, header: list[str], rows: list[list[Any]]) -> None:
    def cell(v: Any) -> str:
        return f"{v:.4f}" if isinstance(v, float) else str(v)

    cells = [[cell(v) for v in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(header)]
    print(f"\n{title}")
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    for r in cells:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default="report/data/paper", help="the paper dataset folder (sqgrasp reproduce)")
    ap.add_argument("--learners", default="svr,gp,gbt,mlp", help="comma-separated learner names")
    ap.add_argument("--repeats", type=int, default=3, help="timing repeats (medians)")
    ap.add_argument("--random-grasps", type=int, default=1600, help="random grasps a shape for the optimum")
    ap.add_argument("--held-out", type=int, default=10, help="extra held-out superquadrics for planning")
    ap.add_argument("--grid", choices=("small", "default"), default="small",
                    help="hyper-parameter candidates: small (a few a learner) or model_selection.DEFAULT_GRIDS")
    ap.add_argument("--active-budget", type=int, default=1200, help="simulations active learning may spend")
    ap.add_argument("--active-batch", type=int, default=150, help="grasps simulated per active round")
    ap.add_argument("--active-initial", type=int, default=300, help="random grasps active learning starts from")
    ap.add_argument("--active-train-on", choices=("positive", "all"), default="positive",
                    help="active learning fits the GP on the force-closure grasps (default) or on all simulated")
    ap.add_argument("--active-beta", type=float, default=2.0, help="GP-UCB's beta (mean + beta std)")
    ap.add_argument("--active-balance", action="store_true", help="split each active batch evenly over the shapes")
    ap.add_argument("--active-kernel-refit-max", type=int, default=0,
                    help="re-learn the GP kernel while at most this many grasps are fitted (default 0: the kernel "
                         "learned on the first random draw is kept; re-learned on UCB's clustered picks its length "
                         "scales shrink and the test error grows)")
    ap.add_argument("--skip", default="", help="comma-separated sections to skip (1-6)")
    ap.add_argument("--full", action="store_true", help="--random-grasps 10000 --grid default --active-budget 3600 "
                                                        "--active-batch 300")
    ap.add_argument("--out", default=str(HERE / "results" / "learners.json"))
    args = ap.parse_args()
    if args.full:
        args.random_grasps, args.grid, args.active_budget, args.active_batch = 10_000, "default", 3600, 300
    skip = {s for s in args.skip.split(",") if s}
    names = [n for n in args.learners.split(",") if n]
    warnings.simplefilter("ignore")  # ConvergenceWarnings of the MLP and GP bounds
    t_start = time.perf_counter()
    X, y, digest = learn.read_grasp_table(args.data)
    sel = learn.select_paper(y, X, seed=0)
    best = np.sort(np.concatenate([sel.train, sel.test]))
    results: dict[str, Any] = {"machine": {"cpu": cpu_model(), "cores": len(os.sched_getaffinity(0)),
                                           "python": platform.python_version(),
                                           "date": time.strftime("%Y-%m-%d", time.gmtime())},
                               "data": {"path": args.data, "rows": int(len(y)), "sha256": digest},
                               "args": vars(args)}
    sim = Simulator()
    models: dict[str, Any] = {}

    # 1. paper split
    rows = []
    results["paper_split"] = {}
    for name in names:
        model, fit_s = timed_fit(name, LEARNER_PARAMS.get(name, {}), X[sel.train], y[sel.train],
                                 1 if name == "gp" else args.repeats)
        models[name] = model
        m = learn.regression_metrics(y[sel.test], model.predict(X[sel.test]))
        pred_s = predict_time(model, X, args.repeats)
        results["paper_split"][name] = {**m, "fit_s": fit_s, "predict_10k_s": pred_s}
        rows.append([name, m["error_std"], m["rmse"], m["spearman"], fit_s, pred_s])
        say(f"1 paper split {name}: {m['error_std']:.4f}")
    table("1. paper split (135/15 of the best 150 a shape; the paper: error std 0.0412)",
          ["learner", "error_std", "rmse", "spearman", "fit_s", "predict_10k_s"], rows)

    # 2. grouped CV
    if "2" not in skip:
        rows = []
        results["grouped_cv"] = {}
        for name in names:
            cv = model_selection.grouped_cv(learn.make_learner(name, **LEARNER_PARAMS.get(name, {})), X[best], y[best],
                                            n_splits=3)
            results["grouped_cv"][name] = {"metrics": cv["metrics"], "folds": cv["folds"], "fit_s": cv["fit_s"]}
            m = cv["metrics"]
            rows.append([name, m["error_std"], m["rmse"], m["spearman"], cv["fit_s"]])
            say(f"2 grouped CV {name}: {m['error_std']:.4f}")
        table("2. shape-grouped CV (3 folds over the 9 shapes, best 150 a shape): the error on unseen shapes",
              ["learner", "error_std", "rmse", "spearman", "fit_s (3 folds)"], rows)

    # 3. hyper-parameters by grouped CV
    if "3" not in skip:
        small = {"svr": {"gamma": [0.1, 0.3, 1.0], "C": [100.0, 600.0], "epsilon": [0.02]},
                 "gbt": {"learning_rate": [0.05, 0.1], "min_samples_leaf": [10, 30]},
                 "mlp": {"alpha": [1e-4, 1e-2]}}
        rows = []
        results["cv_selection"] = {}
        for name in [n for n in names if n in small]:
            grid = small[name] if args.grid == "small" else None
            res = model_selection.select_hyperparameters(name, X[best], y[best], grid=grid, n_splits=3)
            picked = learn.make_learner(name, **res.best_params).fit(X[sel.train], y[sel.train])
            pm = learn.regression_metrics(y[sel.test], picked.predict(X[sel.test]))
            results["cv_selection"][name] = {"best_params": res.best_params, "best_cv": res.best_metrics,
                                             "reference_params": res.reference_params,
                                             "reference_cv": res.reference_metrics, "rmse_gain": res.rmse_gain,
                                             "paper_split_with_best": pm,
                                             "candidates": [{"params": c["params"], "cv_rmse": c["metrics"]["rmse"],
                                                             "cv_error_std": c["metrics"]["error_std"]}
                                                            for c in res.candidates]}
            if name == "svr":
                models["svr_cv"] = picked
            rows.append([name, json.dumps(res.best_params), res.reference_metrics["rmse"], res.best_metrics["rmse"],
                         res.rmse_gain, pm["error_std"], len(res.candidates)])
            say(f"3 CV selection {name}: {res.best_params}")
        table("3. hyper-parameters by shape-grouped CV (reference: the paper's SVR values / the defaults)",
              ["learner", "picked", "ref_cv_rmse", "best_cv_rmse", "gain", "paper_split_error_std", "candidates"],
              rows)

    # 5. all data (before planning, so its models are planned too)
    if "5" not in skip:
        rows = []
        results["all_data"] = {}
        train_all = np.setdiff1d(np.arange(len(y)), sel.test)  # every grasp but the paper's test grasps
        allsel = learn.Selection(train_all, sel.test, {"kind": "all_but_paper_test"})
        for label, name, params in (("gbt_all", "gbt", {}),
                                    ("two_stage_all", "two_stage", {"regressor": "mlp"})):
            t0 = time.perf_counter()
            r = learn.train_model(X, y, selection=allsel, learner=name, learner_params=params)
            fit_s = time.perf_counter() - t0
            models[label] = r.model
            m = r.test_metrics
            results["all_data"][label] = {"learner": name, "params": params, "n_train": int(len(train_all)),
                                          **m, "fit_s": fit_s}
            rows.append([label, len(train_all), m["error_std"], m["rmse"], m["spearman"], fit_s])
            say(f"5 all data {label}: {m['error_std']:.4f}")
        table("5. all data (14,265 grasps, zeros included) scored on the paper's 135 test grasps",
              ["model", "n_train", "error_std", "rmse", "spearman", "fit_s"], rows)

    # 4. planning on the three test shapes and held-out superquadrics
    if "4" not in skip:
        shapes = list(PAPER_SHAPES) + held_out_shapes(args.held_out)
        t0 = time.perf_counter()
        optimum = {f"{a:g},{b:g}": sim.random_optimum((a, b), args.random_grasps) for a, b in shapes}
        say(f"4 random optimum over {len(shapes)} shapes x {args.random_grasps}: {time.perf_counter() - t0:.0f} s")
        results["planning"] = {"shapes": [list(s) for s in shapes], "random_optimum": optimum,
                               "random_grasps": args.random_grasps, "models": {}}
        rows = []
        for label, model in models.items():
            per = {}
            for a, b in shapes:
                per[f"{a:g},{b:g}"] = sim.planned(model, (a, b))
            ratio = {k: per[k]["simulated"] / optimum[k] if optimum[k] > 0 else float("nan") for k in per}
            held = [ratio[f"{a:g},{b:g}"] for a, b in shapes[3:]]
            results["planning"]["models"][label] = {"per_shape": per, "ratio_to_random_optimum": ratio,
                                                    "held_out_median_ratio": float(np.median(held)) if held else None}
            rows.append([label] + [per[f"{a:g},{b:g}"]["simulated"] for a, b in PAPER_SHAPES]
                        + [float(np.median(held)) if held else float("nan"),
                           float(np.mean([r >= 0.9 for r in held])) if held else float("nan")])
            say(f"4 planning {label}: done")
        rows.append(["random optimum"] + [optimum[f"{a:g},{b:g}"] for a, b in PAPER_SHAPES] + ["", ""])
        rows.append(["paper's SVR"] + [PAPER_PLANNED[f"{a:.1f},{b:.1f}"] for a, b in PAPER_SHAPES] + ["", ""])
        table(f"4. planned grasps simulated (no candidate search); optimum = best of {args.random_grasps} random",
              ["model", "1.0,0.3", "0.6,0.5", "1.3,0.2", f"held-out ({args.held_out}) median ratio",
               "share >= 0.9"], rows)

    # 6. active learning against random
    if "6" not in skip:
        from sqgrasp import active

        pool = np.setdiff1d(np.arange(len(y)), sel.test)
        Xp, yp, Xt, yt = X[pool], y[pool], X[sel.test], y[sel.test]

        def evaluate(model: Any, n: int) -> dict[str, Any]:
            m = learn.regression_metrics(yt, model.predict(Xt))
            out: dict[str, Any] = {"error_std": m["error_std"], "rmse": m["rmse"]}
            for a, b in PAPER_SHAPES:
                out[f"planned {a:g},{b:g}"] = sim.planned(model, (a, b))["simulated"]
            return out

        results["active"] = {"reference_paper_svr_error_std": results["paper_split"].get("svr", {}).get("error_std"),
                             "reference_simulations": int(len(y)), "curves": {}}
        for strategy in ("ucb", "random"):
            t0 = time.perf_counter()
            r = active.active_learning(Xp, active.dataset_pool(yp), strategy=strategy, learner="gp",
                                       initial=args.active_initial, batch=args.active_batch,
                                       budget=args.active_budget, train_on=args.active_train_on,
                                       beta=args.active_beta, kernel_refit_max=args.active_kernel_refit_max,
                                       balance_shapes=args.active_balance,
                                       evaluate=evaluate, seed=0)
            results["active"]["curves"][strategy] = {"curve": r.curve, "time_s": time.perf_counter() - t0,
                                                     "settings": r.settings}
            say(f"6 active {strategy}: {time.perf_counter() - t0:.0f} s")
        rows = []
        cu, cr = results["active"]["curves"]["ucb"]["curve"], results["active"]["curves"]["random"]["curve"]
        for a, b in zip(cu, cr):
            rows.append([a["n_simulated"], a["error_std"], b["error_std"]]
                        + [a[f"planned {s:g},{t:g}"] for s, t in PAPER_SHAPES]
                        + [b[f"planned {s:g},{t:g}"] for s, t in PAPER_SHAPES])
        table(f"6. active (GP-UCB, beta {args.active_beta:g}) vs random, GP on {args.active_train_on} simulated grasps; "
              f"error on the paper's test grasps, planned quality",
              ["simulations", "ucb error_std", "random error_std", "ucb 1,0.3", "ucb 0.6,0.5", "ucb 1.3,0.2",
               "rand 1,0.3", "rand 0.6,0.5", "rand 1.3,0.2"], rows)

    results["total_s"] = time.perf_counter() - t_start
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1, default=float))
    print(f"\ntotal {results['total_s']:.0f} s; wrote {out}")
    return 0


if __name__ == "__main__":
    with threadpool_limits(1):  # 2 shared cores: no oversubscription
        sys.exit(main())
