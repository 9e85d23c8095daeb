"""The report's learners section (issue 21): the other learners on the paper's own split, in seconds.

`sqgrasp reproduce` already has the paper's dataset, its selection (the best 150 grasps a shape, 135 train /
15 test) and the SVR trained on it. This section fits the learners that train in seconds on the same training
grasps (gbt, mlp, the GP on at most 600 of them, and the grasp library nearest_shape, which plans best in
benchmarks/bench_learners.py), scores each on the same test grasps, plans each one's grasp for the paper's
three test shapes in two ways that let no simulation choose (the single ascent; the best predicted of 5
distinct maxima) and simulates those grasps.

It is computed by the run, not read from benchmarks/results/learners.json: a report describes its own
dataset, and that file may come from another dataset, machine or commit, or be absent. The benchmark's
larger measurements (10 held-out shapes, all data, active learning, minutes of CPU) stay in the README.
"""

from __future__ import annotations

import html
import time
from typing import Any, Callable

import numpy as np

__all__ = ["LEARNERS", "learners_html", "learners_section"]

LEARNERS: dict[str, dict[str, Any]] = {"gbt": {}, "mlp": {}, "gp": {"max_train": 600}, "nearest_shape": {}}
"""The learners the report fits beside the paper's SVR, with their parameters: the GP on a random 600 of
the training grasps (its fit is cubic in them; on all 1,215 it alone took 23 s). The whole section took 16 s
of CPU on the paper's dataset (AMD EPYC, one thread, 2026-12-21); the grasp library (nearest_shape) adds
milliseconds."""

CANDIDATES = 5


def learners_section(X: Any, y: Any, selection: Any, svr: Any, shapes: Any, *,
                     learners: dict[str, dict[str, Any]] | None = None,
                     tester_factory: Callable[[float, float], Any] | None = None) -> dict[str, Any]:
    """The section's numbers: for the paper's SVR (`svr`, already fitted on selection.train) and each of
    `learners` (name -> parameters, default LEARNERS) fitted on X[selection.train]: fit time (s), the test
    metrics on X[selection.test], and per shape of `shapes` the planned grasp (one ascent, and the best
    predicted of CANDIDATES maxima) with its predicted and simulated quality. `tester_factory(e1, e2)`
    builds the tester (default sqgrasp.planner.default_tester_factory)."""
    import warnings

    from .learners import make_learner
    from .planner import default_tester_factory, plan_grasps
    from .selection import regression_metrics

    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    train, test = np.asarray(selection.train), np.asarray(selection.test)
    testers = {(float(a), float(b)): (tester_factory or default_tester_factory)(float(a), float(b))
               for a, b in shapes}
    out: dict[str, Any] = {"n_train": int(len(train)), "n_test": int(len(test)), "candidates": CANDIDATES,
                           "learners": {}}
    models: list[tuple[str, dict[str, Any], Any, float | None]] = [("svr", dict(svr.get_params()), svr, None)]
    for name, params in (LEARNERS if learners is None else learners).items():
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the MLP's ConvergenceWarning at max_iter is expected
            model = make_learner(name, **params).fit(X[train], y[train])
        models.append((name, dict(params), model, time.perf_counter() - t0))
    for name, params, model, fit_s in models:
        planned: dict[str, Any] = {}
        for (a, b), tester in testers.items():
            grasps = plan_grasps(model, a, b, CANDIDATES)
            one = plan_grasps(model, a, b, 1)[0]
            row = {}
            for label, g in (("one_ascent", one), ("best_predicted", grasps[0])):
                sim = tester.test(g.point, g.normal, g.roll, g.spread)
                row[label] = {"predicted": float(g.predicted_quality), "simulated": float(sim.quality),
                              "eta": g.eta, "omega": g.omega, "roll": g.roll, "spread": g.spread}
            planned[f"{a:.1f},{b:.1f}"] = row
        out["learners"][name] = {"params": {k: v for k, v in params.items() if not callable(v)},
                                 "fit_s": fit_s, "test": regression_metrics(y[test], model.predict(X[test])),
                                 "planned": planned}
    return out


def learners_html(section: dict[str, Any] | None) -> str:
    """The section as HTML (empty without a section: an older results.json)."""
    if not section:
        return ""
    shapes = list(next(iter(section["learners"].values()))["planned"])
    head = ["learner", "fit (s)", "test error std", "RMSE", "Spearman"]
    head += [f"({s}) {w}" for s in shapes for w in ("one ascent", f"best predicted of {section['candidates']}")]
    rows = []
    for name, e in section["learners"].items():
        t = e["test"]
        r = [name, "(above)" if e["fit_s"] is None else f"{e['fit_s']:.1f}", f"{t['error_std']:.4f}",
             f"{t['rmse']:.4f}", f"{t['spearman']:.3f}"]
        for s in shapes:
            p = e["planned"][s]
            r += [f"{p[w]['simulated']:.3f} ({p[w]['predicted']:.3f})" for w in ("one_ascent", "best_predicted")]
        rows.append(r)
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = "\n".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    gp = (section["learners"].get("gp") or {}).get("params", {}).get("max_train")
    return (f"<h2>Other learners on the paper's split (issue 21)</h2><p>Each learner fitted on the same "
            f"{section['n_train']} training grasps as the SVR{f' (the GP on a random {gp} of them)' if gp else ''} "
            f"and scored on the same {section['n_test']} test grasps; then each plans a grasp for the three test "
            f"shapes without any simulation choosing: its single gradient ascent, and the best predicted of "
            f"{section['candidates']} distinct maxima. Cells: simulated quality (predicted). gbt's trees are "
            f"piecewise constant, so its ascent does not move from its best seed; nearest_shape is a grasp library "
            f"that plans the best grasps simulated on the nearest training shapes. The held-out-shape, all-data and "
            f"active-learning measurements are benchmarks/bench_learners.py's (README).</p>"
            f"<table><tr>{h}</tr>{body}</table>")
