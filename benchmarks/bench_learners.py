"""Learners, cross-validated hyper-parameters, all-data training and active learning (issue 21), measured on
the paper's dataset (`sqgrasp reproduce` writes it to report/data/paper; `--data` for another).

    .venv/bin/python benchmarks/bench_learners.py            # the modest default
    .venv/bin/python benchmarks/bench_learners.py --full     # 10,000 random grasps a shape for the optimum,
                                                             # the full grids, active learning to 3,600

Measured on 2 cores shared with five other jobs (2026-12-21): `--random-grasps 10000 --repeats 1 --skip 2,3,6`
took 1,165 s, `--learners svr --skip 2,3,4,5 --active-budget 3600 --active-batch 600 --active-initial 600`
496 s (the README has their numbers). Results are written after each section, so a run cut short keeps
what it has.

Sections (each a table, all in benchmarks/results/learners.json):
1. paper split (best 150 a shape, 135 train / 15 test, seed 0): per learner the test error (std, the paper's
   measure; RMSE; Spearman), fit time, predict time per 10,000 grasps (medians of --repeats runs);
2. shape-grouped CV (GroupKFold, 3 folds over the 9 shapes) on the same 150 a shape: the error on shapes
   never seen in training;
3. hyper-parameters by grouped CV (sqgrasp.model_selection; the paper's SVR values are a candidate): what is
   picked and what it gains, and the picked SVR on the paper split;
4. planning: each model's planned grasp simulated on the paper's three test shapes and on 10 more held-out
   superquadrics, against the best of --random-grasps random grasps of each shape (the "random optimum"), two
   ways, neither of which lets a simulation choose: the single ascent (sqgrasp.plan_grasp; for svr and gp the
   paper's planner) and the best predicted of --plan-candidates distinct maxima (sqgrasp.plan_grasps(...)[0]);
   the models are section 1's, section 3's CV-picked ones and section 5's all-data ones;
5. all data (every grasp but the paper's test grasps, zero-quality ones included): gbt and the two-stage
   model (an MLP and a GP regressor), test error on the paper's test grasps;
6. active learning (sqgrasp.active with a GP, its kernel learned on the first random draw and kept) against
   random sampling at equal numbers of simulations, from one initial draw, out of a pool of the dataset minus
   the paper's test grasps (each label revealed is one simulation already run); strategies --active-strategies
   (random, GP-UCB, expected improvement over the best grasp of each shape); against simulations spent: the
   GP's test error on the paper's test grasps, the test error of the paper's SVR trained on the paper's rule
   (the best 150 of each shape) applied to the grasps simulated so far, and the planned quality on the
   three test shapes;
7. the grasp library: learner nearest_shape on a 10 x 10 grid of shapes with the same 400 grasps on each
   (sqgrasp.sampling.shape_grid_protocol, 40,000 simulations, generated into --library-data), its planned
   grasps simulated on the paper's test shapes and on three sets of 10 held-out shapes, as in section 4.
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

from sqgrasp import learn, model_selection
from sqgrasp._rng import stable_rng

HERE = pathlib.Path(__file__).resolve().parent
PAPER_SHAPES = ((1.0, 0.3), (0.6, 0.5), (1.3, 0.2))
PAPER_PLANNED = {"1.0,0.3": 0.405, "0.6,0.5": 0.277, "1.3,0.2": 0.383}  # the paper's SVR, planned grasps
LEARNER_PARAMS = {"svr": {}, "gp": {}, "gbt": {}, "mlp": {}, "nearest_shape": {}}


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

    def planned(self, model: Any, shape: tuple[float, float], candidates: int = 1) -> dict[str, float]:
        """The planned grasp simulated: with candidates=1 the single ascent (the paper's planner), else the
        best predicted of `candidates` distinct maxima (sqgrasp.plan_grasps(...)[0]): no simulation chooses."""
        from sqgrasp.planner import plan_grasps

        t0 = time.perf_counter()
        g = plan_grasps(model, *shape, candidates)[0]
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


class Run:
    """What the sections share: the data, the paper's split, the simulator, the models fitted so far, results."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.X, self.y, digest = learn.read_grasp_table(args.data)
        self.sel = learn.select_paper(self.y, self.X, seed=0)
        self.best = np.sort(np.concatenate([self.sel.train, self.sel.test]))
        self.names = [n for n in args.learners.split(",") if n]
        self.sim = Simulator()
        self.models: dict[str, Any] = {}
        self.results: dict[str, Any] = {"machine": {"cpu": cpu_model(), "cores": len(os.sched_getaffinity(0)),
                                                    "python": platform.python_version(),
                                                    "date": time.strftime("%Y-%m-%d", time.gmtime())},
                                        "data": {"path": args.data, "rows": int(len(self.y)), "sha256": digest},
                                        "args": vars(args)}


def section_paper_split(run: Run) -> None:
    X, y, sel, args = run.X, run.y, run.sel, run.args
    rows = []
    run.results["paper_split"] = {}
    for name in run.names:
        model, fit_s = timed_fit(name, LEARNER_PARAMS.get(name, {}), X[sel.train], y[sel.train],
                                 1 if name == "gp" else args.repeats)
        run.models[name] = model
        m = learn.regression_metrics(y[sel.test], model.predict(X[sel.test]))
        pred_s = predict_time(model, X, args.repeats)
        run.results["paper_split"][name] = {**m, "fit_s": fit_s, "predict_10k_s": pred_s}
        rows.append([name, m["error_std"], m["rmse"], m["spearman"], fit_s, pred_s])
        say(f"1 paper split {name}: {m['error_std']:.4f}")
    table("1. paper split (135/15 of the best 150 a shape; the paper: error std 0.0412)",
          ["learner", "error_std", "rmse", "spearman", "fit_s", "predict_10k_s"], rows)


def section_grouped_cv(run: Run) -> None:
    rows = []
    run.results["grouped_cv"] = {}
    for name in run.names:
        cv = model_selection.grouped_cv(learn.make_learner(name, **LEARNER_PARAMS.get(name, {})), run.X[run.best],
                                        run.y[run.best], n_splits=3)
        run.results["grouped_cv"][name] = {"metrics": cv["metrics"], "folds": cv["folds"], "fit_s": cv["fit_s"]}
        m = cv["metrics"]
        rows.append([name, m["error_std"], m["rmse"], m["spearman"], cv["fit_s"]])
        say(f"2 grouped CV {name}: {m['error_std']:.4f}")
    table("2. shape-grouped CV (3 folds over the 9 shapes, best 150 a shape): the error on unseen shapes",
          ["learner", "error_std", "rmse", "spearman", "fit_s (3 folds)"], rows)


def section_cv_selection(run: Run) -> None:
    X, y, sel, best = run.X, run.y, run.sel, run.best
    small = {"svr": {"gamma": [0.1, 0.3, 1.0], "C": [100.0, 600.0], "epsilon": [0.02]},
             "gbt": {"learning_rate": [0.05, 0.1], "min_samples_leaf": [10, 30]},
             "mlp": {"alpha": [1e-4, 1e-2]}}
    rows = []
    run.results["cv_selection"] = {}
    for name in [n for n in run.names if n in small]:
        grid = small[name] if run.args.grid == "small" else None
        res = model_selection.select_hyperparameters(name, X[best], y[best], grid=grid, n_splits=3)
        picked = learn.make_learner(name, **res.best_params).fit(X[sel.train], y[sel.train])
        pm = learn.regression_metrics(y[sel.test], picked.predict(X[sel.test]))
        run.results["cv_selection"][name] = {"best_params": res.best_params, "best_cv": res.best_metrics,
                                             "reference_params": res.reference_params,
                                             "reference_cv": res.reference_metrics, "rmse_gain": res.rmse_gain,
                                             "paper_split_with_best": pm,
                                             "candidates": [{"params": c["params"], "cv_rmse": c["metrics"]["rmse"],
                                                             "cv_error_std": c["metrics"]["error_std"]}
                                                            for c in res.candidates]}
        run.models[f"{name}_cv"] = picked  # planned in section 4: do CV-picked values plan better?
        rows.append([name, json.dumps(res.best_params), res.reference_metrics["rmse"], res.best_metrics["rmse"],
                     res.rmse_gain, pm["error_std"], len(res.candidates)])
        say(f"3 CV selection {name}: {res.best_params}")
    table("3. hyper-parameters by shape-grouped CV (reference: the paper's SVR values / the defaults)",
          ["learner", "picked", "ref_cv_rmse", "best_cv_rmse", "gain", "paper_split_error_std", "candidates"], rows)


ALL_DATA = (("gbt_all", "gbt", {}), ("two_stage_all", "two_stage", {"regressor": "mlp"}),
            ("two_stage_gp_all", "two_stage", {"regressor": "gp"}))
"""Models trained on every grasp but the paper's test grasps (label, learner, parameters)."""


def section_all_data(run: Run) -> None:
    X, y, sel = run.X, run.y, run.sel
    rows = []
    run.results["all_data"] = {}
    train_all = np.setdiff1d(np.arange(len(y)), sel.test)  # every grasp but the paper's test grasps
    allsel = learn.Selection(train_all, sel.test, {"kind": "all_but_paper_test"})
    for label, name, params in [m for m in ALL_DATA if m[0] in run.args.all_data.split(",")]:
        t0 = time.perf_counter()
        r = learn.train_model(X, y, selection=allsel, learner=name, learner_params=params)
        fit_s = time.perf_counter() - t0
        run.models[label] = r.model
        m = r.test_metrics
        run.results["all_data"][label] = {"learner": name, "params": params, "n_train": int(len(train_all)),
                                          **m, "fit_s": fit_s}
        rows.append([label, len(train_all), m["error_std"], m["rmse"], m["spearman"], fit_s])
        say(f"5 all data {label}: {m['error_std']:.4f} ({fit_s:.0f} s)")
    table(f"5. all data ({len(train_all):,} grasps, zeros included) scored on the paper's {len(sel.test)} test grasps",
          ["model", "n_train", "error_std", "rmse", "spearman", "fit_s"], rows)


def section_planning(run: Run) -> None:
    args, sim = run.args, run.sim
    shapes = list(PAPER_SHAPES) + held_out_shapes(args.held_out)
    t0 = time.perf_counter()
    optimum = {f"{a:g},{b:g}": sim.random_optimum((a, b), args.random_grasps) for a, b in shapes}
    say(f"4 random optimum over {len(shapes)} shapes x {args.random_grasps}: {time.perf_counter() - t0:.0f} s")
    k = args.plan_candidates
    run.results["planning"] = {"shapes": [list(s) for s in shapes], "random_optimum": optimum,
                               "random_grasps": args.random_grasps, "candidates": k, "models": {}}
    rows = []
    for label, model in run.models.items():
        entry: dict[str, Any] = {}
        for plan, c in (("one_ascent", 1), (f"best_predicted_of_{k}", k)):
            per = {f"{a:g},{b:g}": sim.planned(model, (a, b), c) for a, b in shapes}
            ratio = {key: per[key]["simulated"] / optimum[key] if optimum[key] > 0 else float("nan") for key in per}
            held = [ratio[f"{a:g},{b:g}"] for a, b in shapes[3:]]
            med = float(np.median(held)) if held else float("nan")
            entry[plan] = {"per_shape": per, "ratio_to_random_optimum": ratio, "held_out_median_ratio": med,
                           "held_out_share_ge_0.9": float(np.mean([r >= 0.9 for r in held])) if held else None,
                           "plan_s_median": float(np.median([v["plan_s"] for v in per.values()]))}
            rows.append([label, plan] + [per[f"{a:g},{b:g}"]["simulated"] for a, b in PAPER_SHAPES]
                        + [med, entry[plan]["held_out_share_ge_0.9"] if held else float("nan"),
                           entry[plan]["plan_s_median"]])
        run.results["planning"]["models"][label] = entry
        say(f"4 planning {label}: one ascent {entry['one_ascent']['held_out_median_ratio']:.3f}, "
            f"best of {k} {entry[f'best_predicted_of_{k}']['held_out_median_ratio']:.3f}")
    rows.append(["random optimum", ""] + [optimum[f"{a:g},{b:g}"] for a, b in PAPER_SHAPES] + ["", "", ""])
    rows.append(["paper's SVR", "best simulated of 5"] + [PAPER_PLANNED[f"{a:.1f},{b:.1f}"] for a, b in PAPER_SHAPES]
                + ["", "", ""])
    table(f"4. planned grasps simulated (no simulation chooses); optimum = best of {args.random_grasps} random",
          ["model", "plan", "1.0,0.3", "0.6,0.5", "1.3,0.2", f"held-out ({args.held_out}) median ratio",
           "share >= 0.9", "plan_s"], rows)


def section_active(run: Run) -> None:
    """Strategies at equal simulations from one initial draw. Each round is scored twice on the paper's test
    grasps: the acquisition GP itself, and the paper's SVR trained on the paper's selection rule (the best
    --active-n-best of each shape) applied to the grasps simulated so far: which grasps to simulate, with the
    learner and the selection held fixed."""
    from sqgrasp import active

    args, X, y, sel, sim = run.args, run.X, run.y, run.sel, run.sim
    pool = np.setdiff1d(np.arange(len(y)), sel.test)
    Xp, yp, Xt, yt = X[pool], y[pool], X[sel.test], y[sel.test]
    shape = np.unique(Xp[:, :2], axis=0, return_inverse=True)[1].ravel()
    seen: list[int] = []
    reveal = active.dataset_pool(yp)

    def simulate(idx: np.ndarray) -> np.ndarray:
        seen.extend(int(i) for i in idx)
        return reveal(idx)

    def evaluate(model: Any, n: int) -> dict[str, Any]:
        out: dict[str, Any] = {"error_std": learn.regression_metrics(yt, model.predict(Xt))["error_std"]}
        rows = np.array(seen[:n])
        top = np.concatenate([r[np.lexsort((r, -yp[r]))[:args.active_n_best]]
                              for s in np.unique(shape[rows]) for r in [rows[shape[rows] == s]]])
        svr = learn.make_learner("svr").fit(Xp[top], yp[top])
        out["svr_best_error_std"] = learn.regression_metrics(yt, svr.predict(Xt))["error_std"]
        out["svr_best_n_train"] = int(len(top))
        for a, b in PAPER_SHAPES:
            out[f"planned {a:g},{b:g}"] = sim.planned(model, (a, b))["simulated"]
        return out

    run.results["active"] = {"reference_paper_svr_error_std": run.results.get("paper_split", {}).get("svr", {}).get("error_std"),
                             "reference_simulations": int(len(y)), "curves": {}}
    strategies = [s for s in args.active_strategies.split(",") if s]
    for strategy in strategies:
        seen.clear()
        t0 = time.perf_counter()
        r = active.active_learning(Xp, simulate, strategy=strategy, learner="gp",
                                   initial=args.active_initial, batch=args.active_batch,
                                   budget=args.active_budget, train_on=args.active_train_on, n_best=args.active_n_best,
                                   beta=args.active_beta, kernel_refit_max=args.active_kernel_refit_max,
                                   balance_shapes=args.active_balance, diversity=args.active_diversity,
                                   evaluate=evaluate, seed=0)
        run.results["active"]["curves"][strategy] = {"curve": r.curve, "time_s": time.perf_counter() - t0,
                                                     "settings": r.settings,
                                                     "share_above_0.3": float(np.mean(r.labels > 0.3))}
        say(f"6 active {strategy}: {time.perf_counter() - t0:.0f} s, final GP {r.curve[-1]['error_std']:.4f}, "
            f"SVR on the best {r.curve[-1]['svr_best_error_std']:.4f}")
    curves = [run.results["active"]["curves"][s]["curve"] for s in strategies]
    rows = []
    for i in range(min(len(c) for c in curves)):
        rows.append([curves[0][i]["n_simulated"]]
                    + [c[i][key] for c in curves for key in ("error_std", "svr_best_error_std")]
                    + [c[i][f"planned {a:g},{b:g}"] for c in curves for a, b in PAPER_SHAPES])
    head = (["simulations"] + [f"{s} {m}" for s in strategies for m in ("gp", "svr_best")]
            + [f"{s} plan {a:g},{b:g}" for s in strategies for a, b in PAPER_SHAPES])
    table(f"6. active vs random (GP on {args.active_train_on} simulated grasps; error std on the paper's test grasps of "
          f"the GP and of the paper's SVR on the best {args.active_n_best} a shape simulated; planned quality); the "
          f"paper's SVR on all {len(y):,}: {run.results['active']['reference_paper_svr_error_std']}", head, rows)


def section_library(run: Run) -> None:
    """The grasp library: learner nearest_shape on a shape_grid dataset (generated into --library-data, or
    resumed there), each planned grasp simulated on the paper's three test shapes and on held-out shapes of
    every seed in --library-held-out-seeds, against the best of --random-grasps random grasps (no simulation
    chooses; the library plans the best grasps simulated on the nearest grid shapes)."""
    import sqgrasp
    from sqgrasp.planner import plan_grasps
    from sqgrasp.sampling import shape_grid_protocol

    args, sim = run.args, run.sim
    proto = shape_grid_protocol(args.library_grid, n_per_position=args.library_per_position)
    t0 = time.perf_counter()
    sqgrasp.generate(proto, args.library_data, workers=args.library_workers, progress=False)
    gen_s = time.perf_counter() - t0
    X, y, digest = learn.read_grasp_table(args.library_data)
    say(f"7 library data: {len(y)} grasps on {len(proto.shapes)} shapes ({gen_s:.0f} s, resumed where it was)")
    seeds = [int(v) for v in args.library_held_out_seeds.split(",") if v]
    sets = {sd: (list(PAPER_SHAPES) if sd == 0 else []) + held_out_shapes(args.held_out, seed=sd) for sd in seeds}
    grid = np.array(proto.shapes)
    optimum: dict[str, float] = {}
    for shapes in sets.values():
        for a, b in shapes:
            if f"{a:g},{b:g}" not in optimum:
                optimum[f"{a:g},{b:g}"] = sim.random_optimum((a, b), args.random_grasps)
    out: dict[str, Any] = {"grid": args.library_grid, "per_position": args.library_per_position,
                           "simulations": int(len(y)), "generate_s": gen_s, "sha256": digest,
                           "random_grasps": args.random_grasps, "random_optimum": optimum,
                           "nearest_grid_distance": {f"{a:g},{b:g}": float(np.min(np.hypot(*(grid - (a, b)).T)))
                                                     for shapes in sets.values() for a, b in shapes},
                           "variants": {}}
    rows = []
    for n_shapes in [int(v) for v in args.library_shapes.split(",") if v]:
        t0 = time.perf_counter()
        model = learn.make_learner("nearest_shape", n_shapes=n_shapes).fit(X, y)
        entry: dict[str, Any] = {"fit_s": time.perf_counter() - t0, "sets": {}}
        for sd, shapes in sets.items():
            per = {}
            for a, b in shapes:
                t1 = time.perf_counter()
                g = plan_grasps(model, a, b, 1)[0]
                plan_s = time.perf_counter() - t1
                q = float(sim.tester((a, b)).test(g.point, g.normal, g.roll, g.spread).quality)
                per[f"{a:g},{b:g}"] = {"predicted": g.predicted_quality, "simulated": q, "plan_s": plan_s,
                                       "ratio": q / optimum[f"{a:g},{b:g}"]}
            held = [per[f"{a:g},{b:g}"]["ratio"] for a, b in shapes[3 if sd == 0 else 0:]]
            med, share = float(np.median(held)), float(np.mean([r >= 0.9 for r in held]))
            entry["sets"][str(sd)] = {"per_shape": per, "held_out_median_ratio": med, "held_out_share_ge_0.9": share}
            paper3 = [per[f"{a:g},{b:g}"]["simulated"] for a, b in PAPER_SHAPES] if sd == 0 else ["", "", ""]
            rows.append([f"nearest_shape n_shapes={n_shapes}", sd] + paper3
                        + [med, share, float(np.median([v["plan_s"] for v in per.values()]))])
            say(f"7 library n_shapes={n_shapes} held-out seed {sd}: {med:.3f}")
        out["variants"][f"n_shapes={n_shapes}"] = entry
    run.results["library"] = out
    table(f"7. grasp library: nearest_shape on shape_grid_protocol({args.library_grid}, n_per_position="
          f"{args.library_per_position}) = {len(y)} simulations; optimum = best of {args.random_grasps} random",
          ["model", "held-out seed", "1.0,0.3", "0.6,0.5", "1.3,0.2", f"held-out ({args.held_out}) median ratio",
           "share >= 0.9", "plan_s"], rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default="report/data/paper", help="the paper dataset folder (sqgrasp reproduce)")
    ap.add_argument("--learners", default="svr,gp,gbt,mlp,nearest_shape", help="comma-separated learner names")
    ap.add_argument("--repeats", type=int, default=3, help="timing repeats (medians)")
    ap.add_argument("--random-grasps", type=int, default=1600, help="random grasps a shape for the optimum")
    ap.add_argument("--held-out", type=int, default=10, help="extra held-out superquadrics for planning")
    ap.add_argument("--plan-candidates", type=int, default=5,
                    help="planning also keeps the best predicted of this many distinct maxima (default 5)")
    ap.add_argument("--all-data", default=",".join(m[0] for m in ALL_DATA),
                    help=f"comma-separated all-data models of section 5 (default all: {', '.join(m[0] for m in ALL_DATA)})")
    ap.add_argument("--grid", choices=("small", "default"), default="small",
                    help="hyper-parameter candidates: small (a few a learner) or model_selection.DEFAULT_GRIDS")
    ap.add_argument("--active-strategies", default="random,ucb,ei", help="comma-separated (sqgrasp.active.STRATEGIES)")
    ap.add_argument("--active-budget", type=int, default=1200, help="simulations active learning may spend")
    ap.add_argument("--active-batch", type=int, default=150, help="grasps simulated per active round")
    ap.add_argument("--active-initial", type=int, default=300, help="random grasps active learning starts from")
    ap.add_argument("--active-train-on", choices=("positive", "all", "best"), default="best",
                    help="active learning fits the GP on the best --active-n-best a shape simulated (default), the "
                         "force-closure grasps or all simulated")
    ap.add_argument("--active-n-best", type=int, default=150, help="the paper's best-per-shape count (150)")
    ap.add_argument("--active-beta", type=float, default=2.0, help="GP-UCB's beta (mean + beta std)")
    ap.add_argument("--active-balance", action="store_true", help="split each active batch evenly over the shapes")
    ap.add_argument("--active-diversity", type=float, default=0.0,
                    help="a batch passes over grasps closer than this (feature distance) to one already picked")
    ap.add_argument("--active-kernel-refit-max", type=int, default=0,
                    help="re-learn the GP kernel while at most this many grasps are fitted (default 0: the kernel "
                         "learned on the first random draw is kept; re-learned on UCB's clustered picks its length "
                         "scales shrink and the test error grows)")
    ap.add_argument("--library-data", default="data/shape_grid",
                    help="section 7's shape_grid dataset folder (generated there if missing, resumed if cut short)")
    ap.add_argument("--library-grid", type=int, default=10, help="section 7: a grid of N x N shapes (default 10)")
    ap.add_argument("--library-per-position", type=int, default=25,
                    help="section 7: random (roll, spread) per position, the same on every shape (default 25)")
    ap.add_argument("--library-shapes", default="1,3",
                    help="section 7: comma-separated n_shapes of nearest_shape (shapes interpolated; default 1,3)")
    ap.add_argument("--library-held-out-seeds", default="0,1,2",
                    help="section 7: held-out shape sets (held_out_shapes(seed=...); 0 is section 4's)")
    ap.add_argument("--library-workers", type=int, default=2, help="section 7: generate's worker processes")
    ap.add_argument("--skip", default="", help="comma-separated sections to skip (1-7)")
    ap.add_argument("--full", action="store_true", help="--random-grasps 10000 --grid default --active-budget 3600 "
                                                        "--active-batch 300")
    ap.add_argument("--out", default=str(HERE / "results" / "learners.json"))
    args = ap.parse_args()
    if args.full:
        args.random_grasps, args.grid, args.active_budget, args.active_batch = 10_000, "default", 3600, 300
    skip = {s for s in args.skip.split(",") if s}
    warnings.simplefilter("ignore")  # ConvergenceWarnings of the MLP and GP bounds
    t_start = time.perf_counter()
    run = Run(args)
    section_paper_split(run)  # the models every later section plans
    # 5 runs before 4, so its all-data models are planned too
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for key, section in (("1", None), ("2", section_grouped_cv), ("3", section_cv_selection),
                         ("5", section_all_data), ("4", section_planning), ("6", section_active),
                         ("7", section_library)):
        if section is not None and key not in skip:
            section(run)
        run.results["total_s"] = time.perf_counter() - t_start
        out.write_text(json.dumps(run.results, indent=1, default=float))  # after each section: a long run killed keeps what it has
    print(f"\ntotal {run.results['total_s']:.0f} s; wrote {out}")
    return 0


if __name__ == "__main__":
    with threadpool_limits(1):  # 2 shared cores: no oversubscription
        sys.exit(main())
