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

import csv
import datetime
import html
import json
import math
import os
import platform
import subprocess
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ._validate import integer

PAPER = {
    "grasps": 14400,
    "zero_quality": "slightly more than 3000",
    "noise_std": 0.0192,
    "test_error_std": 0.0412,
    "test_to_noise_ratio": 0.0412 / 0.0192,
    "planned_simulated": {"1.0,0.3": 0.402, "0.6,0.5": 0.315, "1.3,0.2": 0.102},
    "generate_time_s": 4 * 3600.0,
    "plan_time_s": "< 1 (Pentium IV)",
}
PAPER_SOURCES = {
    "grasps": "§V",
    "zero_quality": "§V, Fig. 4",
    "noise_std": "§V, Fig. 7",
    "test_error_std": "§V, Fig. 6",
    "test_to_noise_ratio": "§V",
    "planned_simulated": {"1.0,0.3": "§V, Fig. 8", "0.6,0.5": "§V, Fig. 9", "1.3,0.2": "§V, Fig. 10"},
    "generate_time_s": "§V",
    "plan_time_s": "§IV-C",
    "svr": "§IV-B, eqs. (9)-(10)",
    "selection": "§V",
    "features": "§IV-A, Table I",
    "mesh": "§II-A",
    "materials": "§III-B",
}
"""Where each value of PAPER (and each setting the report lists) stands in the paper."""
PLANNED_SHAPES = ((1.0, 0.3), (0.6, 0.5), (1.3, 0.2))
NOVEL = {(0.6, 0.5), (1.3, 0.2)}
HAND_DIFFERENCES = (
    "Kinematics are GraspIt!'s Barrett hand (DH chains, distal joint = 1/3 of its DOF, breakaway clutch, joint "
    "limits, self-collision rules); the link geometry is sqgrasp's own convex primitives sized to GraspIt!'s "
    "bounding boxes, not GraspIt!'s meshes, so contacts and final joint values differ grasp by grasp. "
    "The tester backs the palm off along the normal until the open hand is clear before the approach "
    "(GraspIt!'s reference runs have no back-off-and-retry loop), and a grasp that is not force closure "
    "scores 0 (GraspIt! reports -1).")
ORACLE_LINK = {"palm": "palm", "c0l0": "finger1_knuckle", "c0l1": "finger1_proximal", "c0l2": "finger1_distal",
               "c1l0": "finger2_knuckle", "c1l1": "finger2_proximal", "c1l2": "finger2_distal",
               "c2l0": "thumb_proximal", "c2l1": "thumb_distal"}
"""GraspIt!'s chain/link names (grasps.csv `contact_links`) -> sqgrasp's Barrett link names."""


def oracle_dir() -> Path:
    """The folder of GraspIt!'s reference results shipped with the package (grasps.csv, the two meshes)."""
    return Path(__file__).resolve().parent / "data" / "graspit_oracle"


def compare_graspit(oracle: str | os.PathLike[str] | None = None, *, threads: int = 1) -> dict[str, Any]:
    """Run GraspIt! 4.0's reference grasps (`oracle`/grasps.csv on the meshes `oracle`/<shape>.off; default:
    the copy shipped in sqgrasp/data/graspit_oracle) through sqgrasp's tester and compare them shape by
    shape: force closure, epsilon, links in contact, final DOFs (deg), contacts and time per grasp."""
    from .hand import barrett_hand
    from .tester import GraspTester

    if oracle is not None and not isinstance(oracle, (str, os.PathLike)):
        raise TypeError(f"oracle must be a folder path (str or os.PathLike) or None, got {type(oracle).__name__}")
    root = oracle_dir() if oracle is None else Path(oracle)
    if not (root / "grasps.csv").is_file():
        raise ValueError(f"oracle = {str(root)!r} holds no grasps.csv: allowed a folder laid out as "
                         f"{str(oracle_dir())!r}")
    threads = integer("threads", threads, low=1, high=1024)
    with open(root / "grasps.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    hand = barrett_hand()
    names = hand.link_names
    out: dict[str, Any] = {}
    shapes = {r["shape"]: (-float(r["e2"]), -float(r["e1"])) for r in rows}  # the sphere first
    for shape in sorted(shapes, key=lambda k: (shapes[k], k)):
        rs = [r for r in rows if r["shape"] == shape]
        mesh_file = root / f"{shape}.off"
        if not mesh_file.is_file():
            raise ValueError(f"oracle = {str(root)!r} lacks {mesh_file.name}, the mesh of shape {shape!r}")
        tester = GraspTester(hand, mesh_file, object_material="metal")

        def f(k: str, rs: list[dict[str, str]] = rs) -> np.ndarray:
            return np.array([float(r[k]) for r in rs])

        pts = np.column_stack([f("surf_x"), f("surf_y"), f("surf_z")])
        nrm = np.column_stack([f("n_x"), f("n_y"), f("n_z")])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        t0 = time.perf_counter()
        b = tester.test_many(pts, nrm, np.radians(f("roll_deg")), np.radians(f("spread_deg")), threads=threads)
        wall = time.perf_counter() - t0
        ours_links = [frozenset(names[i] for i in range(len(names)) if (int(m) >> i) & 1) for m in b.bodies_in_contact]
        theirs_links = [frozenset(ORACLE_LINK[x.split(":")[0]] for x in r["contact_links"].split(";") if x) for r in rs]
        eps_g, eps_o = f("epsilon"), b.quality
        fc_g, fc_o = eps_g > 1e-6, eps_o > 1e-6
        dof_g = np.column_stack([f(f"dof{i}_rad") for i in range(4)])
        link_count_o = Counter(x for s in ours_links for x in s)
        link_count_g = Counter(x for s in theirs_links for x in s)
        corr = float(np.corrcoef(eps_g, eps_o)[0, 1]) if eps_o.std() > 0 and eps_g.std() > 0 else float("nan")
        e1, e2 = float(rs[0]["e1"]), float(rs[0]["e2"])
        out[shape] = {
            "e1": e1, "e2": e2, "grasps": len(rs),
            "status": dict(Counter(b.status_names)),
            "force_closure": {"graspit": int(fc_g.sum()), "sqgrasp": int(fc_o.sum()),
                              "agree": float(np.mean(fc_g == fc_o))},
            "epsilon": {"graspit_mean": float(eps_g.mean()), "sqgrasp_mean": float(eps_o.mean()),
                        "pearson": corr, "mean_abs_diff": float(np.abs(eps_g - eps_o).mean())},
            "links_in_contact_same_set": float(np.mean([a == c for a, c in zip(ours_links, theirs_links)])),
            "links_per_grasp": {"graspit": float(np.mean([len(s) for s in theirs_links])),
                                "sqgrasp": float(np.mean([len(s) for s in ours_links]))},
            "link_touch_rate": {k: (link_count_g[k] / len(rs), link_count_o[k] / len(rs)) for k in names},
            "finger_dofs_deg_mean_abs_diff": [float(np.degrees(np.abs(dof_g[:, i] - b.dofs[:, i]).mean()))
                                              for i in range(4)],
            "finger_dofs_deg_mean": {"graspit": np.degrees(dof_g.mean(axis=0)).round(1).tolist(),
                                     "sqgrasp": np.degrees(b.dofs.mean(axis=0)).round(1).tolist()},
            "contacts_per_grasp": {"graspit": float(f("num_contacts").mean()), "sqgrasp": float(b.num_contacts.mean())},
            "time_per_grasp_ms": {"graspit": float(1e3 * f("t_total_s").mean()),
                                  "sqgrasp": float(1e3 * wall / max(len(rs), 1)), "sqgrasp_threads": threads},
        }
    return out


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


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

    cores = _cores()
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


def _figures_quality(out: Path, fig3: dict[str, Any], paper_q: np.ndarray, train: dict[str, Any],
                     test: dict[str, Any], noise_q: np.ndarray) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    files: dict[str, str] = {}
    # Fig. 3: mean quality over the 16 x 9 (omega x eta) grid of the sphere and the rounded diamond.
    fig, axes = plt.subplots(1, len(fig3), figsize=(5.2 * len(fig3), 3.8), squeeze=False)
    for ax, (label, grid) in zip(axes[0], fig3.items()):
        im = ax.imshow(grid["mean"], origin="lower", aspect="auto", cmap="viridis",
                       extent=(-0.5, grid["mean"].shape[1] - 0.5, -0.5, grid["mean"].shape[0] - 0.5))
        ax.set_xticks(range(grid["mean"].shape[1])[::2])
        ax.set_xticklabels([f"{np.degrees(w):.0f}" for w in grid["omegas"]][::2], fontsize=7)
        ax.set_yticks(range(grid["mean"].shape[0]))
        ax.set_yticklabels([f"{np.degrees(e):.0f}" for e in grid["etas"]], fontsize=7)
        ax.set_xlabel("longitude omega (deg)")
        ax.set_ylabel("latitude eta (deg)")
        ax.set_title(label, fontsize=9)
        fig.colorbar(im, ax=ax, label="mean quality")
    fig.tight_layout()
    files["fig3"] = "fig3_mean_quality.png"
    fig.savefig(out / files["fig3"], dpi=110)
    plt.close(fig)
    # Fig. 4: histogram of all qualities.
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    ax.hist(paper_q, bins=50, color="#4472c4")
    ax.set_xlabel("grasp quality (epsilon)")
    ax.set_ylabel("grasps")
    ax.set_title(f"{len(paper_q):,} grasps of {len(train['groups'])} superquadrics", fontsize=9)
    fig.tight_layout()
    files["fig4"] = "fig4_quality_histogram.png"
    fig.savefig(out / files["fig4"], dpi=110)
    plt.close(fig)
    # Figs. 5 and 6: simulated (blue) vs predicted (red), shape by shape, each sorted by simulated quality.
    for key, data, label in (("fig5", train, "training"), ("fig6", test, "test")):
        fig, ax = plt.subplots(figsize=(8, 3.6))
        _plot_by_shape(ax, data)
        ax.set_xlabel(f"{label} grasps, grouped by shape (e1, e2), each group sorted by simulated quality")
        ax.set_ylabel("quality (epsilon)")
        ax.legend(["simulated", "predicted (SVR)"], fontsize=8, loc="upper right")
        fig.tight_layout()
        files[key] = f"{key}_{label}.png"
        fig.savefig(out / files[key], dpi=110)
        plt.close(fig)
    # Fig. 7: noise on the polygonal sphere.
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    ax.hist(noise_q, bins=20, color="#70ad47")
    ax.set_xlabel("quality (sphere, spread 60 deg)")
    ax.set_ylabel("grasps")
    ax.set_title(f"{len(noise_q)} grasps: std {np.std(noise_q):.4f} (paper 0.0192)", fontsize=9)
    fig.tight_layout()
    files["fig7"] = "fig7_noise.png"
    fig.savefig(out / files["fig7"], dpi=110)
    plt.close(fig)
    return files


def shape_label(key: str) -> str:
    """'(e1, e2)' with one decimal each, from a group key such as '0.3,1'."""
    a, b = (float(v) for v in key.split(","))
    return f"({a:.1f}, {b:.1f})"


def _plot_by_shape(ax: Any, data: dict[str, Any]) -> None:
    """Figs. 5 and 6: per shape group the simulated (blue) and predicted (red) qualities, sorted by the
    simulated one; the x axis is labelled with each group's shape at its middle."""
    x0 = 0
    ticks, labels = [], []
    for g in data["groups"]:
        m = data["group"] == g
        order = np.argsort(-data["y"][m], kind="stable")
        xs = np.arange(x0, x0 + m.sum())
        ax.plot(xs, data["y"][m][order], color="#1f4fbf", lw=1.2)
        ax.plot(xs, data["pred"][m][order], color="#d62728", lw=0.8, alpha=0.8)
        ticks.append(x0 + (m.sum() - 1) / 2)
        labels.append(shape_label(g))
        x0 += int(m.sum())
        ax.axvline(x0 - 0.5, color="0.85", lw=0.5)
    ax.set_xticks(ticks)
    ax.set_xticklabels(labels, fontsize=7)
    ax.set_xlim(-0.5, x0 - 0.5)


def _fig3_grid(table: Any) -> dict[str, Any]:
    eta = table.column("eta").to_numpy()
    omega = table.column("omega").to_numpy()
    q = table.column("quality").to_numpy()
    etas = np.unique(np.round(eta, 12))
    omegas_wrapped = np.unique(np.round(omega, 12))
    omegas = np.sort(np.mod(omegas_wrapped, 2 * math.pi))
    mean = np.zeros((len(etas), len(omegas)))
    for i, e in enumerate(etas):
        for j, w in enumerate(omegas):
            m = (np.abs(eta - e) < 1e-9) & (np.abs(np.mod(omega, 2 * math.pi) - w) < 1e-9)
            mean[i, j] = q[m].mean() if m.any() else np.nan
    return {"etas": etas, "omegas": omegas, "mean": mean}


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
    from . import generation as gen
    from .dataset import load_dataset, read_manifest
    from .features import FEATURE_LAYOUT, FEATURE_NAMES
    from .hand import barrett_hand
    from .learn import save_model, train_model
    from .plan import plan_and_test
    from .sampling import fig3_protocol, noise_protocol, paper_protocol
    from .shapes import Superquadric
    from .tester import GraspTester
    from .viz import render_grasp

    seed = integer("seed", seed, low=0)
    splits = integer("splits", splits, low=1, high=100)
    if not isinstance(graspit, (bool, np.bool_)):
        raise TypeError(f"graspit must be a bool, got {type(graspit).__name__} {graspit!r}")
    cfg = ReproduceConfig.quick() if quick else ReproduceConfig.full()
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    data = root / "data"
    timings_file = root / "timings.json"
    timings: dict[str, Any] = json.loads(timings_file.read_text()) if timings_file.exists() else {}
    prov = provenance()
    results: dict[str, Any] = {"quick": quick, "seed": seed, "config": asdict(cfg), "provenance": prov,
                               "machine": {"platform": prov["platform"], "processor": prov["cpu"],
                                           "cores": prov["cores"], "python": prov["python"]},
                               "units": {"angles": "rad", "lengths": "mm", "times": "s",
                                         "quality": "Ferrari-Canny L1 epsilon (torque / max radius R)"}}

    def run_dataset(key: str, protocol: Any) -> Any:
        done = _stage(f"dataset {key}: {protocol.n_grasps:,} grasps", log)
        summary = gen.generate(protocol, data / key, workers=workers, progress=progress)
        wall = done()
        if summary.chunks_run == summary.n_chunks:  # a complete fresh run: its time is the dataset's time
            timings[key] = {"wall_s": summary.wall_time, "grasps": summary.n_grasps,
                            "workers": summary.executor, "grasps_per_s": summary.grasps_per_second}
        log(f"[reproduce]   {summary.n_grasps:,} grasps, {summary.chunks_skipped} chunks reused, {wall:.1f} s")
        return load_dataset(data / key)

    paper_t = run_dataset("paper", paper_protocol(seed=seed, n_per_position=cfg.paper_per_position))
    fig3_t = run_dataset("fig3", fig3_protocol(seed=seed, n_per_position=cfg.fig3_per_position))
    noise_t = run_dataset("noise", noise_protocol(seed=seed, n_positions=cfg.noise_positions))
    timings_file.write_text(json.dumps(timings, indent=2))

    q = paper_t.column("quality").to_numpy()
    results["dataset"] = {
        "grasps": len(q), "zero_quality": int(np.count_nonzero(q <= 0.0)),
        "mean_quality": float(q.mean()),
        "status_counts": {s: int(c) for s, c in zip(*np.unique(paper_t.column("status_name").to_numpy(zero_copy_only=False), return_counts=True))},
        "generate": timings.get("paper"),
    }
    e1 = paper_t.column("e1").to_numpy()
    e2 = paper_t.column("e2").to_numpy()
    results["dataset"]["mean_quality_per_shape"] = {
        f"{a:g},{b:g}": float(q[(e1 == a) & (e2 == b)].mean()) for a, b in sorted(set(zip(e1.tolist(), e2.tolist())))}

    noise_q = noise_t.column("quality").to_numpy()
    results["noise"] = {"grasps": len(noise_q), "std": float(np.std(noise_q)), "mean": float(noise_q.mean())}

    # Training: the paper's selection and SVR.
    done = _stage("SVR training (best per shape, train/test split)", log)
    X = np.column_stack([paper_t.column(f"f{i}").to_numpy() for i in range(len(FEATURE_NAMES))])
    trained = train_model(X, q, selection="paper", seed=seed, n_best=cfg.n_best, n_test=cfg.n_test)
    save_model(trained.model, root / "model.joblib", trained.metadata)
    results["training"] = {"train": trained.train_metrics, "test": trained.test_metrics, "time_s": done(),
                           "n_support": len(trained.model.support_vectors_)}
    test_std = float((trained.test_metrics or {}).get("error_std", float("nan")))
    results["training"]["test_to_noise_ratio"] = test_std / results["noise"]["std"] if results["noise"]["std"] > 0 else None
    groups = [tuple(r) for r in X[:, :2]]
    gid = np.array([f"{a:g},{b:g}" for a, b in groups])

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
        "test_to_noise_ratio": [float(v / results["noise"]["std"]) if results["noise"]["std"] > 0 else None
                                for v in split_std],
        "time_s": done()}
    log(f"[reproduce]   test error std over {splits} splits: {sd.mean():.4f} ± {results['training']['splits']['std']:.4f}")

    def split(idx: np.ndarray) -> dict[str, Any]:
        return {"y": q[idx], "pred": trained.model.predict(X[idx]), "group": gid[idx],
                "groups": sorted(set(gid[idx].tolist()))}

    train_d, test_d = split(trained.selection.train), split(trained.selection.test)

    # What a reader needs to compare the setting with the paper's.
    hand = barrett_hand()
    try:
        dcfg = read_manifest(data / "paper").get("config", {})
    except (OSError, ValueError):  # pragma: no cover - the dataset was just written
        dcfg = {}
    resolution = int((dcfg.get("mesh") or {}).get("resolution", 25))
    sample_mesh = Superquadric(1.0, 0.3).mesh(resolution)
    ext = sample_mesh.vertices.max(axis=0) - sample_mesh.vertices.min(axis=0)
    params = trained.model.get_params()
    friction = hand.friction(dcfg.get("object_material", "metal"))
    results["setup"] = {
        "svr": {"kernel": "rbf exp(-gamma |X - X'|^2)", "epsilon": params["epsilon"], "gamma": params["gamma"],
                "C": params["C"], "scale_features": params["scale_features"], "tol": params["tol"],
                "n_support": results["training"]["n_support"]},
        "selection": {"kind": "paper", "n_best_per_shape": cfg.n_best, "n_train_per_shape": cfg.n_best - cfg.n_test,
                      "n_test_per_shape": cfg.n_test, "seed": seed, "n_shapes": len(train_d["groups"]),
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

    # Planning, the paper's single ascent and ours with several candidates; then the simulator's word.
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
            if label == "candidates":  # the picture shows the grasp sqgrasp would execute
                sim = tester.test(g.point, g.normal, g.roll, g.spread)
                name = f"fig{8 + k}_plan_{a:g}_{b:g}.png"
                render_grasp(sim, root / name, width=520, height=420,
                             title=f"({a:g}, {b:g}){' novel' if (a, b) in NOVEL else ''}: best of {len(res.candidates)} "
                                   f"planned, predicted {res.predicted_quality:.3f}, simulated {sim.quality:.3f}")
                pictures[f"fig{8 + k}"] = name
        entry["time_s"] = done()
        planned[f"{a:.1f},{b:.1f}"] = entry
    results["planned"] = planned

    if graspit:
        done = _stage("sqgrasp on GraspIt!'s 360 reference grasps", log)
        results["graspit"] = {"shapes": compare_graspit(), "source": "sqgrasp/data/graspit_oracle (PROVENANCE.md)"}
        results["graspit"]["time_s"] = done()

    done = _stage("figures and report", log)
    fig3 = {}
    fe1 = fig3_t.column("e1").to_numpy()
    fe2 = fig3_t.column("e2").to_numpy()
    for a, b in sorted(set(zip(fe1.tolist(), fe2.tolist())), key=lambda s: -s[1]):
        m = np.flatnonzero((fe1 == a) & (fe2 == b))
        fig3[f"({a:g}, {b:g})" + (" sphere" if (a, b) == (1.0, 1.0) else " rounded diamond")] = _fig3_grid(fig3_t.take(m))
    files = _figures_quality(root, fig3, q, train_d, test_d, noise_q)
    files.update(pictures)
    results["figures"] = files
    results["paper"] = PAPER
    results["paper_sources"] = PAPER_SOURCES
    (root / "results.json").write_text(json.dumps(results, indent=2, default=float))
    _write_html(root, results)
    log(f"[reproduce]   report written to {root / 'index.html'} ({done():.1f} s)")
    return results


def _paper(value: str, source: str) -> str:
    return f"{value} ({source})"


def table_rows(results: dict[str, Any]) -> list[tuple[str, str, str]]:
    """The ours-beside-the-paper table as (quantity, ours, paper) strings; each paper value names its
    section or figure. The paper's single gradient ascent and sqgrasp's best of several planned maxima
    are separate rows (the second has no paper value)."""
    d, t, n = results["dataset"], results["training"], results["noise"]
    src = PAPER_SOURCES
    cfg = results.get("config") or asdict(ReproduceConfig.quick() if results.get("quick") else ReproduceConfig.full())
    n_best, n_test = cfg["n_best"], cfg["n_test"]
    gen_t = d.get("generate") or {}
    rows = [
        ("grasps in the training dataset", f"{d['grasps']:,}", _paper("14,400", src["grasps"])),
        ("zero-quality grasps", f"{d['zero_quality']:,} ({100 * d['zero_quality'] / max(d['grasps'], 1):.1f} %)",
         _paper("slightly over 3,000, ~21 %", src["zero_quality"])),
        (f"simulator noise std (sphere, spread 60°, {n['grasps']} grasps)", f"{n['std']:.4f}",
         _paper("0.0192, 160 grasps", src["noise_std"])),
        (f"test error std ({n_best - n_test}/{n_test} split of the best {n_best} per shape, seed "
         f"{results.get('seed', 0)})", f"{(t['test'] or {}).get('error_std', float('nan')):.4f}",
         _paper("0.0412", src["test_error_std"])),
    ]
    sp = t.get("splits")
    if sp and len(sp["seeds"]) > 1:
        rows.append((f"test error std, {len(sp['seeds'])} splits (seeds {sp['seeds'][0]}-{sp['seeds'][-1]}): "
                     "mean ± std [min, max]",
                     f"{sp['mean']:.4f} ± {sp['std']:.4f} [{sp['min']:.4f}, {sp['max']:.4f}]",
                     _paper("0.0412, one split", src["test_error_std"])))
    rows.append(("test error std / noise std", f"{t['test_to_noise_ratio']:.2f}" if t.get("test_to_noise_ratio") else "n/a",
                 _paper("2.1", src["test_to_noise_ratio"])))
    for key, entry in results["planned"].items():
        p, c = entry["paper"], entry["candidates"]
        kind = "novel" if entry["novel"] else "seen"
        rows.append((f"planned grasp ({key}), {kind}: paper's single ascent, simulated (predicted)",
                     f"{p['simulated']:.3f} ({p['predicted']:.3f})",
                     _paper(f"{PAPER['planned_simulated'][key]:.3f}", src["planned_simulated"][key])))
        rows.append((f"planned grasp ({key}), {kind}: best of {c['n_candidates']} planned maxima (extension), "
                     "simulated (predicted)",
                     f"{c['simulated']:.3f} ({c['predicted']:.3f})", "— (not in the paper)"))
    if gen_t:
        rows.append(("time to generate the training dataset",
                     f"{gen_t['wall_s']:.1f} s ({gen_t['grasps_per_s']:.0f} grasps/s, {gen_t['workers']})",
                     _paper("about 4 hours, Pentium IV 2.3 GHz", src["generate_time_s"])))
    plan_times = [e["paper"]["plan_time_s"] for e in results["planned"].values()]
    rows.append(("time to plan a grasp (the paper's single ascent)",
                 f"{1000 * float(np.median(plan_times)):.0f} ms (median)",
                 _paper("under 1 s, Pentium IV", src["plan_time_s"])))
    return rows


def setup_rows(results: dict[str, Any]) -> list[tuple[str, str, str]]:
    """The settings behind the numbers as (setting, sqgrasp, paper) strings."""
    su = results.get("setup")
    if not su:
        return []
    svr, sel, mesh, mat = su["svr"], su["selection"], su["mesh"], su["materials"]
    links = mat["links"]
    by_mat: dict[str, list[str]] = {}
    for name, v in links.items():
        by_mat.setdefault(f"{v['material']} (mu {v['mu']:.1f})", []).append(name)
    tester = su.get("tester") or {}
    pr = su["protocol"]
    src = PAPER_SOURCES
    return [
        ("SVR", f"epsilon-SVR, RBF kernel exp(-gamma |X - X'|^2), epsilon {svr['epsilon']:g}, gamma {svr['gamma']:g}, "
                f"C {svr['C']:g}, raw features{' standardised' if svr['scale_features'] else ' (not standardised)'}, "
                f"libsvm tol {svr['tol']:g}; {svr['n_support']} support vectors",
         _paper("epsilon 0.02, sigma 0.1, C 600", src["svr"])),
        ("selection", f"best {sel['n_best_per_shape']} grasps per shape by quality, {sel['n_train_per_shape']} drawn "
                      f"at random for training and {sel['n_test_per_shape']} for testing (split seed {sel['seed']}; "
                      f"{sel['n_train']} / {sel['n_test']} over {sel['n_shapes']} shapes)",
         _paper("best 150 per shape, 135 train / 15 test", src["selection"])),
        ("feature vector", f"[{', '.join(su['features']['names'])}] (layout {su['features']['layout']}; angles in rad)",
         _paper("[e1, e2, Ux, Uy, Uz, cos θ, sin θ, cos ρ, sin ρ]", src["features"])),
        ("materials and friction", f"object {mat['object']}; " + "; ".join(f"{k}: {', '.join(v)}" for k, v in by_mat.items()),
         _paper("plastic palm and links, rubber fingertips, metal object", src["materials"])),
        ("object mesh", f"{mesh['grid']} grid, {mesh['vertices']} vertices, {mesh['triangles']} triangles, largest "
                        f"extent {mesh['extent_mm']:.0f} mm", _paper("25 x 25 samples, 180 mm cube", src["mesh"])),
        ("grasp tester", f"palm starts {tester.get('start_distance', 50):g} mm out along the normal, contact within "
                         f"{tester.get('contact_threshold_mm', 0.2):g} mm, {tester.get('cone_edges', 8)}-edge friction "
                         "cones, torque / max radius", "GraspIt! (§III)"),
        ("sampling", f"{pr['paper_per_position']} grasps at each of 16 positions per shape, roll "
                     f"{pr['roll_range_deg'][0]:g}-{pr['roll_range_deg'][1]:g}°, spread "
                     f"{pr['spread_range_deg'][0]:g}-{pr['spread_range_deg'][1]:g}°; noise set {pr['noise_grasps']} grasps "
                     f"at spread {pr['noise_spread_deg']:g}°",
         _paper("100 per position, roll 0-360°, spread 0-90°; 160 noise grasps at 60°", "§III-C, §V")),
        ("hand", su["hand"]["differences_from_graspit"], "GraspIt!'s Barrett hand (§III-A)"),
    ]


def graspit_rows(results: dict[str, Any]) -> tuple[list[str], list[tuple[str, ...]]]:
    """The sqgrasp-against-GraspIt! table: (column headers, rows), one column per oracle shape."""
    g = (results.get("graspit") or {}).get("shapes") or {}
    shapes = list(g)
    head = [f"({g[s]['e1']:.1f}, {g[s]['e2']:.1f}){' sphere' if (g[s]['e1'], g[s]['e2']) == (1.0, 1.0) else ''}, "
            f"{g[s]['grasps']} grasps" for s in shapes]

    def row(label: str, fmt: Callable[[dict[str, Any]], str]) -> tuple[str, ...]:
        return (label, *[fmt(g[s]) for s in shapes])

    rows = [
        row("force closure: GraspIt! / sqgrasp / agreement",
            lambda v: f"{v['force_closure']['graspit']} / {v['force_closure']['sqgrasp']} / "
                      f"{100 * v['force_closure']['agree']:.0f} %"),
        row("mean epsilon: GraspIt! / sqgrasp",
            lambda v: f"{v['epsilon']['graspit_mean']:.3f} / {v['epsilon']['sqgrasp_mean']:.3f}"),
        row("epsilon correlation (Pearson)", lambda v: f"{v['epsilon']['pearson']:.2f}"),
        row("same set of links in contact", lambda v: f"{100 * v['links_in_contact_same_set']:.0f} %"),
        row("mean final DOFs (spread, f1, f2, thumb), deg: GraspIt! / sqgrasp",
            lambda v: f"{', '.join(f'{x:.1f}' for x in v['finger_dofs_deg_mean']['graspit'])} / "
                      f"{', '.join(f'{x:.1f}' for x in v['finger_dofs_deg_mean']['sqgrasp'])}"),
        row("contacts per grasp: GraspIt! / sqgrasp",
            lambda v: f"{v['contacts_per_grasp']['graspit']:.2f} / {v['contacts_per_grasp']['sqgrasp']:.2f}"),
        row("time per grasp, 1 thread: GraspIt! / sqgrasp",
            lambda v: f"{v['time_per_grasp_ms']['graspit']:.1f} ms / {v['time_per_grasp_ms']['sqgrasp']:.2f} ms"),
    ]
    return head, rows


def _table(head: list[str], rows: list[tuple[str, ...]]) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = "\n".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def _write_html(root: Path, results: dict[str, Any]) -> None:
    f = results["figures"]
    main = _table(["quantity", "sqgrasp", "paper (GraspIt!), where"], table_rows(results))
    setup = _table(["setting", "sqgrasp", "paper, where"], setup_rows(results))
    planned_rows = []
    for key, entry in results["planned"].items():
        for label, name in (("paper", "paper's single ascent"), ("candidates", f"best of {entry['candidates']['n_candidates']}")):
            e = entry[label]
            planned_rows.append((f"({key})", name, f"{math.degrees(e['eta']):.1f}", f"{math.degrees(e['omega']):.1f}",
                                 f"{math.degrees(e['roll']):.1f}", f"{math.degrees(e['spread']):.1f}",
                                 f"{e['predicted']:.3f}", f"{e['simulated']:.3f}"))
    planned = _table(["shape (e1, e2)", "plan", "eta (deg)", "omega (deg)", "roll (deg)", "spread (deg)", "predicted",
                      "simulated"], planned_rows)
    sp = results["training"].get("splits") or {}
    splits = _table(["split seed", "test error std", "/ noise std"],
                    [(str(s), f"{v:.4f}", f"{r:.2f}" if r is not None else "n/a")
                     for s, v, r in zip(sp.get("seeds", []), sp.get("test_error_std", []), sp.get("test_to_noise_ratio", []))])
    gh, gr = graspit_rows(results)
    graspit = (f"<h2>Against GraspIt! itself</h2><p>GraspIt! 4.0's own results for 360 grasps on two of the paper's "
               f"meshes (shipped in <code>sqgrasp/data/graspit_oracle</code>, see its PROVENANCE.md), run through "
               f"sqgrasp's tester. The hands' geometry differs, so grasp-by-grasp equality is not expected.</p>"
               f"{_table(['', *gh], gr)}") if gr else ""
    pv = results.get("provenance") or {}
    commit = pv.get("commit")
    prov_txt = (f"sqgrasp {pv.get('sqgrasp', '?')}, commit {commit[:12] + (' (with uncommitted changes)' if pv.get('dirty') else '') if commit else 'unknown (not a git checkout)'}; "
                f"{pv.get('date_utc', '?')}; CPU {pv.get('cpu', '?')} ({pv.get('cores', '?')} cores); {pv.get('platform', '?')}; "
                f"Python {pv.get('python', '?')}, numpy {pv.get('numpy', '?')}, scikit-learn {pv.get('scikit_learn', '?')}; seed {results.get('seed', 0)}")

    def img(key: str, caption: str) -> str:
        return (f'<figure><img src="{html.escape(f[key])}" alt="{html.escape(caption)}">'
                f"<figcaption>{html.escape(caption)}</figcaption></figure>") if key in f else ""

    body = f"""<!doctype html><html><head><meta charset="utf-8"><title>sqgrasp: the SVM grasping paper reproduced</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}}table{{border-collapse:collapse;margin-bottom:1em}}
td,th{{border:1px solid #ccc;padding:4px 8px;font-size:14px;vertical-align:top}}th{{background:#f4f4f4}}figure{{display:inline-block;margin:8px;vertical-align:top}}
img{{max-width:520px;border:1px solid #eee}}figcaption{{font-size:13px;max-width:520px}}</style></head><body>
<h1>An SVM Learning Approach to Robotic Grasping — reproduced by sqgrasp</h1>
<p>{'<b>Quick run</b> (reduced sizes: a smoke test, not the paper). ' if results['quick'] else ''}{html.escape(prov_txt)}.</p>
<h2>Ours beside the paper</h2>{main}
<p>"Paper's single ascent" is the planner of §IV-C: one gradient ascent of the regression from its best support vector.
"Best of k planned maxima" is sqgrasp's extension: up to k distinct local maxima, each simulated, the best kept; the paper's
ascent is always one of them, so it is never worse. It has no counterpart in the paper.</p>
<h2>Setting</h2>{setup}
<h2>Data (§III, §V)</h2>{img('fig3', 'Fig. 3: mean quality of the grasps at each of the 16 x 9 positions, sphere and rounded diamond (e1 = 1, e2 = 0.2)')}
{img('fig4', 'Fig. 4: quality histogram of the training dataset')}{img('fig7', 'Fig. 7: qualities of fixed-spread grasps on the polygonal sphere (simulator noise)')}
<h2>Learning (§IV, §V)</h2>{img('fig5', 'Fig. 5: training grasps, simulated (blue) and predicted (red), grouped by shape (e1, e2)')}{img('fig6', 'Fig. 6: test grasps, simulated (blue) and predicted (red), grouped by shape (e1, e2)')}
<p>The test error of one split depends on which 15 of each shape's best 150 grasps are held out; the same SVR on
{len(sp.get('seeds', []))} random splits of the same selection:</p>{splits}
<h2>Planned grasps (Figs. 8-10)</h2><p>Each picture shows the best simulated of the planner's distinct local maxima; the paper's single ascent is
its own row in the table above. The planned grasp parameters (degrees):</p>{planned}
{img('fig8', 'Fig. 8: planned grasp of (1.0, 0.3), seen in training')}{img('fig9', 'Fig. 9: planned grasp of the novel (0.6, 0.5)')}{img('fig10', 'Fig. 10: planned grasp of the novel (1.3, 0.2)')}
{graspit}
<p>Every number is in <a href="results.json">results.json</a> (angles in radians, lengths in mm, times in s).</p></body></html>"""
    (root / "index.html").write_text(body, encoding="utf-8")
