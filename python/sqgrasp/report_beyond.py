"""The report's "Beyond the paper" section (issue 18): planning by simulation, with the learned model as a
prior, measured on the paper's three test shapes (and a few real meshes where pybullet_data is installed).

For each object and seed, three runs of `budget` simulations on the object's own tester: random grasps
(sqgrasp.search.random_grasps), the cross-entropy search alone (search_grasps) and the search seeded by
the shipped priors' learned candidates (learned+search, what sqgrasp.plan does by default: on a mesh the
geometry prior's, which also screens the search; with seed s it is exactly sqgrasp.plan(object,
budget=budget, seed=s)). A curve is the best quality found after each number of simulations in
`checkpoints` of that one run (its `history`), median over the seeds; the learned candidates alone are one
point (5 simulations, 10 on a mesh). The reference is the best of `optimum` random grasps.

Small sizes so that `sqgrasp reproduce` stays quick (a curve point at b simulations is read off a run of
`budget`, not a run whose budget is b, whose step sizes shrink sooner); the full measurement -- every
budget its own run, more seeds, 10,000 random grasps for the optimum, 20 real meshes -- is
benchmarks/bench_plan.py's, in the README ("Planning any object").

It is computed by the run, not read from benchmarks/results: a report describes what its own build does.
"""

from __future__ import annotations

import html
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._validate import integer

__all__ = ["BEYOND_MESHES", "BeyondConfig", "beyond_html", "beyond_objects", "beyond_section"]

BEYOND_SHAPES: tuple[tuple[float, float], ...] = ((1.0, 0.3), (0.6, 0.5), (1.3, 0.2))
BEYOND_MESHES: tuple[tuple[str, str, float], ...] = (("duck.obj", "m", 0.1),)
"""Real meshes from pybullet_data (file, units, scale), loaded as the real-object tests load them: the duck
only, to keep the section quick (the mug as well took 19 s of the section's 89 s, 2 seeds, load 7)."""
STRATEGY_NAMES: tuple[str, ...] = ("random", "search", "learned+search")
OPTIMUM_SEED = 10**6  # benchmarks/bench_plan.py's seed for the reference optimum


@dataclass(frozen=True)
class BeyondConfig:
    """Sizes of the section: simulations a run (`budget`), where its curve is read (`checkpoints`, each
    <= budget, increasing), `seeds` runs a strategy and object, `optimum` random grasps for the reference,
    and whether the real meshes (BEYOND_MESHES) are included."""

    budget: int
    checkpoints: tuple[int, ...]
    seeds: int
    optimum: int
    meshes: bool

    def __post_init__(self) -> None:
        integer("budget", self.budget, low=1, high=100_000)
        integer("seeds", self.seeds, low=1, high=1000)
        integer("optimum", self.optimum, low=1, high=10_000_000)
        cps = tuple(self.checkpoints)
        if not cps or any(not isinstance(c, (int, np.integer)) or isinstance(c, bool) for c in cps) \
                or list(cps) != sorted(set(cps)) or cps[0] < 1 or cps[-1] > self.budget:
            raise ValueError(f"checkpoints = {self.checkpoints!r} must be increasing integers in 1..budget "
                             f"(budget = {self.budget})")
        if not isinstance(self.meshes, (bool, np.bool_)):
            raise TypeError(f"meshes must be a bool, got {type(self.meshes).__name__} {self.meshes!r}")

    @staticmethod
    def full() -> BeyondConfig:
        """The report's default: 200 simulations, 2 seeds, the best of 300 random grasps, the real meshes."""
        return BeyondConfig(200, (10, 25, 50, 100, 200), 2, 300, True)

    @staticmethod
    def quick() -> BeyondConfig:
        """`reproduce --quick`: 60 simulations, 1 seed, the best of 200 random, no real meshes."""
        return BeyondConfig(60, (10, 25, 60), 1, 200, False)


def beyond_objects(meshes: bool = True) -> tuple[list[tuple[str, Any]], str | None]:
    """The section's objects as (label, object): the paper's three test shapes, then BEYOND_MESHES when
    `meshes` and pybullet_data is importable; and a note saying why meshes are left out (None if not)."""
    from .loading import load_mesh
    from .shapes import Superquadric

    out: list[tuple[str, Any]] = [(f"({a:g}, {b:g})", Superquadric(a, b)) for a, b in BEYOND_SHAPES]
    if not meshes:
        return out, "real meshes left out (quick run)"
    try:
        import pybullet_data
    except ImportError:
        return out, "real meshes left out: pybullet_data is not installed (pip install 'sqgrasp[test]')"
    for name, units, scale in BEYOND_MESHES:
        out.append((name.split("/")[-1], load_mesh(os.path.join(pybullet_data.getDataPath(), name), units=units,
                                                   scale=scale)))
    return out, None


def _median_curve(histories: list[np.ndarray], checkpoints: tuple[int, ...]) -> list[float]:
    return [float(np.median([h[c - 1] for h in histories])) for c in checkpoints]


def beyond_section(root: str | os.PathLike[str] | None = None, *, config: BeyondConfig | None = None,
                   objects: list[tuple[str, Any]] | None = None, hand: Any = None, model: Any = None,
                   threads: int | None = None) -> dict[str, Any]:
    """The section's numbers (and, when `root` is given, its pictures written there): per object of
    `objects` (default beyond_objects(config.meshes)) the reference optimum, the learned candidates'
    best, the median curves of STRATEGY_NAMES at `config.checkpoints`, each seed's final quality, and the
    learned+search grasp of seed 0 (picture `beyond_grasp_<i>.png`); the curves' picture is
    `beyond_curves.png`. `hand` defaults to barrett_hand(), `model` to the shipped prior, `threads` to
    every core (the results are the same for any thread count)."""
    from .hand import barrett_hand
    from .geometry_prior import GEOMETRY_PRIOR_PATH
    from .planning import DEFAULT_MODEL_PATH, prepare_object, prior_seeds
    from .search import random_grasps, search_grasps, surface_pool
    from .tester import GraspTester

    cfg = BeyondConfig.full() if config is None else config
    if not isinstance(cfg, BeyondConfig):
        raise TypeError(f"config must be a BeyondConfig, got {type(cfg).__name__}")
    t_all = time.perf_counter()
    note = None
    if objects is None:
        objects, note = beyond_objects(cfg.meshes)
    hand = barrett_hand() if hand is None else hand
    prior = (f"{DEFAULT_MODEL_PATH.name} on superquadrics, {GEOMETRY_PRIOR_PATH.name} on meshes" if model is None
             else type(model).__name__)
    out: dict[str, Any] = {"config": {**asdict(cfg), "checkpoints": list(cfg.checkpoints)}, "prior": prior,
                           "note": note, "objects": {}, "figures": {}}
    planned: list[tuple[str, Any, Any]] = []
    for label, obj in objects:
        t0 = time.perf_counter()
        target, shape, fit = prepare_object(obj, 0, model is not None)  # as plan: a mesh is fitted for a model only
        tester = GraspTester(hand, target)
        optimum = random_grasps(tester, cfg.optimum, seed=OPTIMUM_SEED, threads=threads).quality
        hist: dict[str, list[np.ndarray]] = {s: [] for s in STRATEGY_NAMES}
        first, rows, n_learned = None, [], 0
        for s in range(cfg.seeds):
            pool = surface_pool(tester, seed=s)
            seeds, seed_rows, screen = prior_seeds(model, target, shape, 5, cfg.budget, tester=tester, pool=pool,
                                                   seed=s)
            runs = {"random": random_grasps(tester, cfg.budget, s, threads=threads, pool=pool),
                    "search": search_grasps(tester, cfg.budget, s, threads=threads, pool=pool),
                    "learned+search": search_grasps(tester, cfg.budget, s, seeds, threads=threads, pool=pool,
                                                    screen=screen)}
            for name, r in runs.items():
                hist[name].append(r.history)
            if s == 0:
                first, rows, n_learned = runs["learned+search"], seed_rows, len(seeds)
        assert first is not None
        learned_q = float(first.evaluated.quality[:n_learned].max())
        entry: dict[str, Any] = {
            "kind": "superquadric" if target is shape else "mesh", "optimum": float(optimum),
            "learned": {"quality": learned_q, "simulations": n_learned,
                        "transfers": sorted({r["transfer"] for r in rows if r["transfer"]})},
            "curves": {name: _median_curve(h, cfg.checkpoints) for name, h in hist.items()},
            "final": {name: [float(h[-1]) for h in hs] for name, hs in hist.items()},
            "grasp": {"point": first.point.tolist(), "normal": first.normal.tolist(), "roll": first.roll,
                      "spread": first.spread, "quality": first.quality, "status": first.status, "seed": 0},
            "fit": None if fit is None else {"e1": float(fit.shape.e1), "e2": float(fit.shape.e2),
                                             "semi_axes": [float(a) for a in fit.shape.semi_axes],
                                             "residual_mm": float(fit.residual)},
            "time_s": time.perf_counter() - t0}
        out["objects"][label] = entry
        planned.append((label, tester, first))
    if root is not None:
        out["figures"] = _pictures(Path(root), out, planned)
    out["time_s"] = time.perf_counter() - t_all
    return out


def _pictures(root: Path, section: dict[str, Any], planned: list[tuple[str, Any, Any]]) -> dict[str, str]:
    """beyond_curves.png (one panel an object) and each object's planned grasp, beyond_grasp_<i>.png."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from .viz import render_grasp

    cps = section["config"]["checkpoints"]
    objs = section["objects"]
    files: dict[str, str] = {}
    fig, axes = plt.subplots(1, len(objs), figsize=(3.3 * len(objs), 3.2), squeeze=False, sharey=False)
    for ax, (label, e) in zip(axes[0], objs.items()):
        for name, color in zip(STRATEGY_NAMES, ("#888888", "#1f77b4", "#d62728")):
            ax.plot(cps, e["curves"][name], marker="o", ms=3, color=color, label=name)
        ax.plot([e["learned"]["simulations"]], [e["learned"]["quality"]], marker="*", ms=9, color="#2ca02c",
                ls="none", label="learned only")
        ax.axhline(e["optimum"], color="k", ls="--", lw=0.8, label=f"best of {section['config']['optimum']:,} random")
        ax.set_xscale("log")
        ax.set_xticks([e["learned"]["simulations"], *cps])  # plain numbers, not 2 x 10^1 (they overlap)
        ax.set_xticklabels([str(e["learned"]["simulations"]), *map(str, cps)])
        ax.minorticks_off()
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("simulations")
        ax.tick_params(labelsize=7)
    axes[0][0].set_ylabel("best quality so far (median over seeds)")
    axes[0][0].legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    files["curves"] = "beyond_curves.png"
    fig.savefig(root / files["curves"], dpi=100)
    plt.close(fig)
    budget = section["config"]["budget"]
    for i, (label, tester, found) in enumerate(planned):
        sim = tester.test(found.point, found.normal, found.roll, found.spread)
        name = f"beyond_grasp_{i}.png"
        render_grasp(sim, root / name, width=320, height=240,  # a title wider than the picture is cut off
                     title=f"{label}: {budget} sims, q {sim.quality:.3f}")
        files[f"grasp_{i}"] = name
    return files


def beyond_html(section: dict[str, Any] | None) -> str:
    """The section as HTML (empty without a section: an older results.json)."""
    if not section:
        return ""
    cfg = section["config"]
    cps = cfg["checkpoints"]
    head = ["object", f"best of {cfg['optimum']:,} random", "learned only (sims)"]
    head += [f"{name} at {c}" for c in cps[-2:] for name in STRATEGY_NAMES]
    rows = []
    for label, e in section["objects"].items():
        r = [label + (" (mesh)" if e["kind"] == "mesh" else ""), f"{e['optimum']:.3f}",
             f"{e['learned']['quality']:.3f} ({e['learned']['simulations']})"]
        for c in cps[-2:]:
            j = cps.index(c)
            r += [f"{e['curves'][name][j]:.3f}" for name in STRATEGY_NAMES]
        rows.append(r)
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = "\n".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    figs = section.get("figures") or {}
    pics = "".join(f'<figure><img src="{html.escape(f)}" alt="{html.escape(k)}"></figure>' for k, f in figs.items())
    note = f" ({html.escape(section['note'])})" if section.get("note") else ""
    return (f"<h2>Beyond the paper: planning by simulation (issue 18)</h2><p>Our tester simulates a grasp in "
            f"about a millisecond, the paper's took about a second: searching in the simulator is affordable. "
            f"For each object{note}, {cfg['seeds']} seed(s) of three runs of {cfg['budget']} simulations each: "
            f"random grasps, the cross-entropy search (<code>sqgrasp.search_grasps</code>) and the search seeded "
            f"by the shipped learned prior's candidates (<code>sqgrasp.plan</code>'s default, learned+search; "
            f"prior {html.escape(str(section['prior']))}). A curve point is the best "
            f"quality after that many simulations of the run, median over the seeds. A superquadric's learned "
            f"candidates come from a GP on the paper's data; a mesh's from the geometry prior, trees that read the "
            f"mesh's own surface in the hand's frame (<code>sqgrasp.geometry_prior</code>), which also screens "
            f"the search's generations. Small sizes to keep the "
            f"report quick (the reference is only the best of {cfg['optimum']:,} random grasps, which a search can "
            f"beat): the full measurement (each budget its own run, more seeds, the best of 10,000 random grasps, "
            f"20 real meshes) is <code>benchmarks/bench_plan.py</code>'s, in the README.</p>"
            f"<table><tr>{h}</tr>{body}</table>{pics}")
