"""`sqgrasp reproduce`: the whole paper on this machine — the datasets of §III/§V, the SVR of §IV, the
planned grasps of Figs. 8-10 — written as a self-contained report (index.html, figures, results.json)
with our numbers beside the paper's, each paper value with its section or figure. Finished work (dataset
chunks) is reused on a rerun.

The report also records what a reader needs to compare with the paper (SVR settings, selection, feature
layout, materials and friction, mesh resolution, how the hand differs from GraspIt!'s, sqgrasp's version
and commit, date, CPU), the spread of the test error over several random 135/15 splits, and sqgrasp
against GraspIt! 4.0's own results on 360 grasps (`compare_graspit`, reading the oracle files shipped in
`sqgrasp/data/graspit_oracle`, see its PROVENANCE.md). Angles in results.json are radians, lengths mm,
times seconds (`results["units"]`); the HTML gives angles in degrees, labelled.
"""

from __future__ import annotations

import datetime
import json
import platform
import subprocess
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ._validate import available_cores, integer
from .graspit_oracle import compare_graspit, graspit_rows, oracle_dir  # noqa: F401 - re-exported
from .report_beyond import BeyondConfig, beyond_section
from .report_dynamics import DynamicsSectionConfig, dynamics_section
from .report_learners import learners_section
from .report import PAPER, PAPER_SOURCES, _fig3_grid, _plot_by_shape, table_rows, write_figures, write_html  # noqa: F401

PLANNED_SHAPES = ((1.0, 0.3), (0.6, 0.5), (1.3, 0.2))
NOVEL = {(0.6, 0.5), (1.3, 0.2)}
HAND_DIFFERENCES = (
    "Kinematics are GraspIt!'s Barrett hand (DH chains, distal joint = 1/3 of its DOF, breakaway clutch, joint "
    "limits, self-collision rules); the link geometry is sqgrasp's own convex primitives sized to GraspIt!'s "
    "bounding boxes, not GraspIt!'s meshes, so contacts and final joint values differ grasp by grasp. "
    "The tester backs the palm off along the normal until the open hand is clear before the approach "
    "(GraspIt!'s reference runs have no back-off-and-retry loop), and a grasp that is not force closure "
    "scores 0 (GraspIt! reports -1).")
def _split_test_error(X: np.ndarray, q: np.ndarray, seed: int, n_best: int, n_test: int) -> float:
    """The test error std of the paper's SVR on the paper's selection drawn with split `seed`."""
    from .learn import train_model

    r = train_model(X, q, selection="paper", seed=seed, n_best=n_best, n_test=n_test)
    return float((r.test_metrics or {}).get("error_std", float("nan")))


def _git_commit(where: Path) -> dict[str, Any]:
    """The checkout's commit and whether it has uncommitted changes (None when not a git checkout)."""
    try:
        head = subprocess.run(["git", "-C", str(where), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=False)
        if head.returncode != 0:
            return {"commit": None, "dirty": None}
        dirty = subprocess.run(["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=20, check=False)
        return {"commit": head.stdout.strip(), "dirty": bool(dirty.stdout.strip()) if dirty.returncode == 0 else None}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def provenance() -> dict[str, Any]:
    """What produced a report: sqgrasp's version and git commit, the date (UTC), the CPU and core count, the
    platform and the versions of Python and the numerical libraries."""
    import sklearn

    from . import __version__

    cores = available_cores()
    return {"sqgrasp": __version__, **_git_commit(Path(__file__).resolve().parent),
            "date_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "cpu": _cpu_model(), "cores": cores, "platform": platform.platform(),
            "python": platform.python_version(), "numpy": np.__version__, "scikit_learn": sklearn.__version__}


@dataclass(frozen=True)
class ReproduceConfig:
    """Sizes of one run: the paper's (full) or a reduced one (quick) for smoke tests and first looks."""

    paper_per_position: int
    fig3_per_position: int
    noise_positions: int
    n_best: int
    n_test: int

    @staticmethod
    def full() -> ReproduceConfig:
        """The paper's sizes: 100 grasps per position, 25 per Fig. 3 position, 160 noise grasps, best 150 / 15."""
        return ReproduceConfig(100, 25, 160, 150, 15)

    @staticmethod
    def quick() -> ReproduceConfig:
        """A smoke test: 8 grasps per position, 1 per Fig. 3 position, 40 noise grasps, best 40 / 5."""
        return ReproduceConfig(8, 1, 40, 40, 5)


def _stage(name: str, log: Callable[[str], None]) -> Callable[[], float]:
    log(f"[reproduce] {name} ...")
    t0 = time.perf_counter()
    return lambda: time.perf_counter() - t0


def reproduce(out: str | Path = "report", *, quick: bool = False, workers: int | None = None, seed: int = 0,
              splits: int = 5, graspit: bool = True, progress: bool = True,
              log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the pipeline and write `out`/index.html, `out`/results.json and the figures; returns the results.

    quick=True runs a reduced configuration (fewer grasps per position, a smaller selection) in well
    under a minute; the full run is the paper's 14,400 + 7,200 + 160 grasps. `seed` seeds the datasets
    and the main train/test split; the SVR is also trained on the `splits` - 1 further splits seeds
    seed + 1, ..., seed + splits - 1 of the same data for the spread of the test error. graspit=True
    adds the comparison with GraspIt!'s own results (compare_graspit).
    """
    seed = integer("seed", seed, low=0)
    splits = integer("splits", splits, low=1, high=100)
    if not isinstance(graspit, (bool, np.bool_)):
        raise TypeError(f"graspit must be a bool, got {type(graspit).__name__} {graspit!r}")
    cfg = ReproduceConfig.quick() if quick else ReproduceConfig.full()
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    prov = provenance()
    results: dict[str, Any] = {"quick": quick, "seed": seed, "config": asdict(cfg), "provenance": prov,
                               "machine": {"platform": prov["platform"], "processor": prov["cpu"],
                                           "cores": prov["cores"], "python": prov["python"]},
                               "units": {"angles": "rad", "lengths": "mm", "times": "s",
                                         "quality": "Ferrari-Canny L1 epsilon (torque / max radius R)"}}
    tables = _datasets(root, cfg, seed, workers, progress, log, results)
    trained, X, q, data = _training(root, cfg, seed, splits, tables, log, results)
    results["setup"] = _setup(root, cfg, seed, trained, data, results)
    results["planned"], pictures = _planning(root, trained, log)
    done = _stage("other learners on the paper's split, planned (issue 21)", log)
    results["learners"] = learners_section(X, q, trained.selection, trained.model, PLANNED_SHAPES)
    results["learners"]["time_s"] = done()
    done = _stage("beyond the paper: planning by simulation, learned+search (issue 18)", log)
    results["beyond"] = beyond_section(root, config=BeyondConfig.quick() if quick else BeyondConfig.full())
    results["beyond"]["time_s"] = done()
    done = _stage("does the grasp hold? the paper's grasps validated in Bullet (issue 20)", log)
    results["dynamics"] = dynamics_section(
        root, config=DynamicsSectionConfig.quick() if quick else DynamicsSectionConfig.full())
    results["dynamics"]["time_s"] = done()
    if graspit:
        done = _stage("sqgrasp on GraspIt!'s 360 reference grasps", log)
        results["graspit"] = {"shapes": compare_graspit(), "source": "sqgrasp/data/graspit_oracle (PROVENANCE.md)"}
        results["graspit"]["time_s"] = done()
    done = _stage("figures and report", log)
    grids = _fig3_grids(tables["fig3"])
    noise_q = tables["noise"].column("quality").to_numpy()
    files = write_figures(root, grids, q, data["train"], data["test"], noise_q)
    files.update(pictures)
    results["figures"] = files
    results["paper"] = PAPER
    results["paper_sources"] = PAPER_SOURCES
    interactive = _interactive(root, results, tables, grids, noise_q, data, log)
    (root / "results.json").write_text(json.dumps(results, indent=2, default=float))
    write_html(root, results, interactive)
    log(f"[reproduce]   report written to {root / 'index.html'} ({done():.1f} s)")
    return results


def _interactive(root: Path, results: dict[str, Any], tables: dict[str, Any], grids: dict[str, Any],
                 noise_q: np.ndarray, data: dict[str, Any], log: Callable[[str], None]) -> dict[str, str] | None:
    """The report's interactive figures and 3-D viewers (report_interactive), or None without plotly;
    what they simulated again is recorded in results["interactive"]."""
    try:
        import plotly  # noqa: F401
    except ImportError:
        log("[reproduce]   plotly is not installed: the report has its static figures only (pip install 'sqgrasp[viz]')")
        results["interactive"] = None
        return None
    from .dataset import read_manifest
    from .report_interactive import interactive_report

    try:
        dcfg = read_manifest(root / "data" / "paper").get("config", {})
    except (OSError, ValueError):  # pragma: no cover - the dataset was just written
        dcfg = {}
    parts, stats = interactive_report(root, results, paper=tables["paper"], fig3=tables["fig3"], fig3_grids=grids,
                                      noise_q=noise_q, train=data["train"], test=data["test"],
                                      resolution=int((dcfg.get("mesh") or {}).get("resolution", 25)),
                                      material=dcfg.get("object_material", "metal"))
    results["interactive"] = {"grasps_simulated_again": stats["simulated"], "mismatches": stats["mismatches"],
                              "time_s": stats["time_s"]}
    return parts


def _datasets(root: Path, cfg: ReproduceConfig, seed: int, workers: int | None, progress: bool,
              log: Callable[[str], None], results: dict[str, Any]) -> dict[str, Any]:
    """The paper's, Fig. 3's and the noise datasets (resumed where finished), summarised into `results`."""
    from . import generation as gen
    from .dataset import load_dataset
    from .sampling import fig3_protocol, noise_protocol, paper_protocol

    data = root / "data"
    timings_file = root / "timings.json"
    timings: dict[str, Any] = json.loads(timings_file.read_text()) if timings_file.exists() else {}

    def run_dataset(key: str, protocol: Any) -> Any:
        done = _stage(f"dataset {key}: {protocol.n_grasps:,} grasps", log)
        summary = gen.generate(protocol, data / key, workers=workers, progress=progress)
        wall = done()
        if summary.chunks_run == summary.n_chunks:  # a complete fresh run: its time is the dataset's time
            timings[key] = {"wall_s": summary.wall_time, "grasps": summary.n_grasps,
                            "workers": summary.executor, "grasps_per_s": summary.grasps_per_second}
        log(f"[reproduce]   {summary.n_grasps:,} grasps, {summary.chunks_skipped} chunks reused, {wall:.1f} s")
        return load_dataset(data / key)

    tables = {"paper": run_dataset("paper", paper_protocol(seed=seed, n_per_position=cfg.paper_per_position)),
              "fig3": run_dataset("fig3", fig3_protocol(seed=seed, n_per_position=cfg.fig3_per_position)),
              "noise": run_dataset("noise", noise_protocol(seed=seed, n_positions=cfg.noise_positions))}
    timings_file.write_text(json.dumps(timings, indent=2))

    paper_t = tables["paper"]
    q = paper_t.column("quality").to_numpy()
    names, counts = np.unique(paper_t.column("status_name").to_numpy(zero_copy_only=False), return_counts=True)
    results["dataset"] = {
        "grasps": len(q), "zero_quality": int(np.count_nonzero(q <= 0.0)),
        "mean_quality": float(q.mean()),
        "status_counts": {s: int(c) for s, c in zip(names, counts)},
        "generate": timings.get("paper"),
    }
    e1 = paper_t.column("e1").to_numpy()
    e2 = paper_t.column("e2").to_numpy()
    results["dataset"]["mean_quality_per_shape"] = {
        f"{a:g},{b:g}": float(q[(e1 == a) & (e2 == b)].mean()) for a, b in sorted(set(zip(e1.tolist(), e2.tolist())))}
    noise_q = tables["noise"].column("quality").to_numpy()
    results["noise"] = {"grasps": len(noise_q), "std": float(np.std(noise_q)), "mean": float(noise_q.mean())}
    return tables


def _training(root: Path, cfg: ReproduceConfig, seed: int, splits: int, tables: dict[str, Any],
              log: Callable[[str], None], results: dict[str, Any]) -> tuple[Any, np.ndarray, np.ndarray, dict[str, Any]]:
    """The paper's selection and SVR (saved as model.joblib), then the same SVR on further random splits
    for the spread of the test error. Returns the training result, X, y and the train/test plot data."""
    from .features import FEATURE_NAMES
    from .learn import save_model, train_model

    paper_t = tables["paper"]
    q = paper_t.column("quality").to_numpy()
    done = _stage("SVR training (best per shape, train/test split)", log)
    X = np.column_stack([paper_t.column(f"f{i}").to_numpy() for i in range(len(FEATURE_NAMES))])
    trained = train_model(X, q, selection="paper", seed=seed, n_best=cfg.n_best, n_test=cfg.n_test)
    save_model(trained.model, root / "model.joblib", trained.metadata)
    results["training"] = {"train": trained.train_metrics, "test": trained.test_metrics, "time_s": done(),
                           "n_support": len(trained.model.support_vectors_)}
    test_std = float((trained.test_metrics or {}).get("error_std", float("nan")))
    noise_std = results["noise"]["std"]
    results["training"]["test_to_noise_ratio"] = test_std / noise_std if noise_std > 0 else None

    # The same SVR on further random splits of the same selection: how much the test error moves by chance.
    # (In turn, in this process: each fit is ~3.5 s of CPU that a 2-core machine has no core to spare for
    # while it plans, and worker processes would first spend ~1.5 s each importing scikit-learn.)
    split_seeds = [seed + k for k in range(splits)]
    done = _stage(f"SVR on {splits - 1} further train/test splits (seeds {seed + 1}..{seed + splits - 1})"
                  if splits > 1 else "SVR: one train/test split only", log)
    split_std = [test_std] + [_split_test_error(X, q, s, cfg.n_best, cfg.n_test) for s in split_seeds[1:]]
    sd = np.asarray(split_std)
    results["training"]["splits"] = {
        "seeds": split_seeds, "test_error_std": split_std, "mean": float(sd.mean()),
        "std": float(sd.std(ddof=1)) if len(sd) > 1 else 0.0, "min": float(sd.min()), "max": float(sd.max()),
        "test_to_noise_ratio": [float(v / noise_std) if noise_std > 0 else None for v in split_std],
        "time_s": done()}
    log(f"[reproduce]   test error std over {splits} splits: {sd.mean():.4f} ± {results['training']['splits']['std']:.4f}")

    gid = np.array([f"{a:g},{b:g}" for a, b in X[:, :2]])

    def split(idx: np.ndarray) -> dict[str, Any]:
        return {"y": q[idx], "pred": trained.model.predict(X[idx]), "group": gid[idx],
                "groups": sorted(set(gid[idx].tolist())), "rows": np.asarray(idx)}

    return trained, X, q, {"train": split(trained.selection.train), "test": split(trained.selection.test)}


def _setup(root: Path, cfg: ReproduceConfig, seed: int, trained: Any, data: dict[str, Any],
           results: dict[str, Any]) -> dict[str, Any]:
    """What a reader needs to compare the setting with the paper's."""
    from .dataset import read_manifest
    from .features import FEATURE_LAYOUT, FEATURE_NAMES
    from .hand import barrett_hand
    from .shapes import Superquadric

    hand = barrett_hand()
    try:
        dcfg = read_manifest(root / "data" / "paper").get("config", {})
    except (OSError, ValueError):  # pragma: no cover - the dataset was just written
        dcfg = {}
    resolution = int((dcfg.get("mesh") or {}).get("resolution", 25))
    sample_mesh = Superquadric(1.0, 0.3).mesh(resolution)
    ext = sample_mesh.vertices.max(axis=0) - sample_mesh.vertices.min(axis=0)
    params = trained.model.get_params()
    friction = hand.friction(dcfg.get("object_material", "metal"))
    return {
        "svr": {"kernel": "rbf exp(-gamma |X - X'|^2)", "epsilon": params["epsilon"], "gamma": params["gamma"],
                "C": params["C"], "scale_features": params["scale_features"], "tol": params["tol"],
                "n_support": results["training"]["n_support"]},
        "selection": {"kind": "paper", "n_best_per_shape": cfg.n_best, "n_train_per_shape": cfg.n_best - cfg.n_test,
                      "n_test_per_shape": cfg.n_test, "seed": seed, "n_shapes": len(data["train"]["groups"]),
                      "n_train": len(trained.selection.train), "n_test": len(trained.selection.test)},
        "features": {"layout": FEATURE_LAYOUT, "names": list(FEATURE_NAMES)},
        "materials": {"object": dcfg.get("object_material", "metal"),
                      "links": {n: {"material": m, "mu": float(mu)}
                                for n, m, mu in zip(hand.link_names, hand.link_materials, friction)}},
        "mesh": {"grid": f"{resolution} x {resolution}", "vertices": len(sample_mesh.vertices),
                 "triangles": len(sample_mesh.faces), "extent_mm": float(ext.max())},
        "tester": {"contact_threshold_mm": dcfg.get("contact_threshold"), **(dcfg.get("tester_options") or {})},
        "hand": {"name": hand.name, "sha256": (dcfg.get("hand") or {}).get("sha256"),
                 "differences_from_graspit": HAND_DIFFERENCES},
        "protocol": {"paper_per_position": cfg.paper_per_position, "fig3_per_position": cfg.fig3_per_position,
                     "noise_grasps": cfg.noise_positions, "noise_spread_deg": 60.0,
                     "roll_range_deg": [0.0, 360.0], "spread_range_deg": [0.0, 90.0]},
    }


def _planning(root: Path, trained: Any, log: Callable[[str], None]) -> tuple[dict[str, Any], dict[str, str]]:
    """Figs. 8-10: the paper's single ascent and ours with several candidates, each simulated; the
    pictures show the grasp sqgrasp would execute."""
    from .hand import barrett_hand
    from .planner import plan_and_test
    from .shapes import Superquadric
    from .tester import GraspTester
    from .viz import render_grasp

    hand = barrett_hand()
    planned: dict[str, Any] = {}
    pictures: dict[str, str] = {}
    for k, (a, b) in enumerate(PLANNED_SHAPES):
        done = _stage(f"plan and simulate ({a:g}, {b:g})", log)
        tester = GraspTester(hand, Superquadric(a, b).mesh(), object_material="metal")
        entry: dict[str, Any] = {"novel": (a, b) in NOVEL}
        for label, candidates in (("paper", 1), ("candidates", 5)):
            res = plan_and_test(trained.model, a, b, candidates=candidates, tester_factory=lambda *_, t=tester: t)
            g = res.grasp
            entry[label] = {"predicted": float(res.predicted_quality), "simulated": float(res.simulated_quality),
                            "plan_time_s": float(res.timings["plan_s"]),
                            "eta": g.eta, "omega": g.omega, "roll": g.roll, "spread": g.spread,
                            "n_candidates": len(res.candidates)}
            if label == "candidates":
                sim = tester.test(g.point, g.normal, g.roll, g.spread)
                name = f"fig{8 + k}_plan_{a:g}_{b:g}.png"
                render_grasp(sim, root / name, width=520, height=420,
                             title=f"({a:g}, {b:g}){' novel' if (a, b) in NOVEL else ''}: best of {len(res.candidates)} "
                                   f"planned, predicted {res.predicted_quality:.3f}, simulated {sim.quality:.3f}")
                pictures[f"fig{8 + k}"] = name
        entry["time_s"] = done()
        planned[f"{a:.1f},{b:.1f}"] = entry
    return planned, pictures


def _fig3_grids(fig3_t: Any) -> dict[str, Any]:
    """Fig. 3's mean-quality grid of each of its shapes, labelled."""
    fig3 = {}
    fe1 = fig3_t.column("e1").to_numpy()
    fe2 = fig3_t.column("e2").to_numpy()
    for a, b in sorted(set(zip(fe1.tolist(), fe2.tolist())), key=lambda s: -s[1]):
        m = np.flatnonzero((fe1 == a) & (fe2 == b))
        fig3[f"({a:g}, {b:g})" + (" sphere" if (a, b) == (1.0, 1.0) else " rounded diamond")] = _fig3_grid(fig3_t.take(m))
    return fig3
