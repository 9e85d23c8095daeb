"""`sqgrasp reproduce`: the whole paper on this machine — the datasets of §III/§V, the SVR of §IV, the
planned grasps of Figs. 8-10 — written as a self-contained report (index.html, figures, results.json)
with our numbers beside the paper's. Finished work (dataset chunks) is reused on a rerun."""

from __future__ import annotations

import html
import json
import math
import platform
import time
from dataclasses import dataclass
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
PLANNED_SHAPES = ((1.0, 0.3), (0.6, 0.5), (1.3, 0.2))
NOVEL = {(0.6, 0.5), (1.3, 0.2)}


@dataclass(frozen=True)
class ReproduceConfig:
    """Sizes of one run: the paper's (full) or a reduced one (quick) for smoke tests and first looks."""

    paper_per_position: int
    fig3_per_position: int
    noise_positions: int
    n_best: int
    n_test: int

    @staticmethod
    def full() -> "ReproduceConfig":
        return ReproduceConfig(100, 25, 160, 150, 15)

    @staticmethod
    def quick() -> "ReproduceConfig":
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
        fig, ax = plt.subplots(figsize=(8, 3.4))
        x0 = 0
        for g in data["groups"]:
            m = data["group"] == g
            order = np.argsort(-data["y"][m], kind="stable")
            xs = np.arange(x0, x0 + m.sum())
            ax.plot(xs, data["y"][m][order], color="#1f4fbf", lw=1.2)
            ax.plot(xs, data["pred"][m][order], color="#d62728", lw=0.8, alpha=0.8)
            x0 += int(m.sum())
            ax.axvline(x0 - 0.5, color="0.85", lw=0.5)
        ax.set_xlabel(f"{label} grasps (grouped by shape, sorted by simulated quality)")
        ax.set_ylabel("quality")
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
              progress: bool = True, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the pipeline and write `out`/index.html, `out`/results.json and the figures; returns the results.

    quick=True runs a reduced configuration (fewer grasps per position, a smaller selection) in well
    under a minute; the full run is the paper's 14,400 + 7,200 + 160 grasps.
    """
    from . import generate as gen
    from .dataset import load_dataset
    from .features import FEATURE_NAMES
    from .learn import save_model, train_model
    from .plan import plan_and_test
    from .sampling import fig3_protocol, noise_protocol, paper_protocol
    from .shapes import Superquadric
    from .tester import GraspTester
    from .hand import barrett_hand
    from .viz import render_grasp

    seed = integer("seed", seed, low=0)
    cfg = ReproduceConfig.quick() if quick else ReproduceConfig.full()
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    data = root / "data"
    timings_file = root / "timings.json"
    timings: dict[str, Any] = json.loads(timings_file.read_text()) if timings_file.exists() else {}
    results: dict[str, Any] = {"quick": quick, "seed": seed, "machine": {
        "platform": platform.platform(), "processor": platform.processor() or platform.machine(),
        "python": platform.python_version()}}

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
        "grasps": int(len(q)), "zero_quality": int(np.count_nonzero(q <= 0.0)),
        "mean_quality": float(q.mean()),
        "status_counts": {s: int(c) for s, c in zip(*np.unique(paper_t.column("status_name").to_numpy(zero_copy_only=False), return_counts=True))},
        "generate": timings.get("paper"),
    }
    e1 = paper_t.column("e1").to_numpy()
    e2 = paper_t.column("e2").to_numpy()
    results["dataset"]["mean_quality_per_shape"] = {
        f"{a:g},{b:g}": float(q[(e1 == a) & (e2 == b)].mean()) for a, b in sorted(set(zip(e1.tolist(), e2.tolist())))}

    noise_q = noise_t.column("quality").to_numpy()
    results["noise"] = {"grasps": int(len(noise_q)), "std": float(np.std(noise_q)), "mean": float(noise_q.mean())}

    # Training: the paper's selection and SVR.
    done = _stage("SVR training (best per shape, train/test split)", log)
    X = np.column_stack([paper_t.column(f"f{i}").to_numpy() for i in range(len(FEATURE_NAMES))])
    trained = train_model(X, q, selection="paper", seed=seed, n_best=cfg.n_best, n_test=cfg.n_test)
    save_model(trained.model, root / "model.joblib", trained.metadata)
    results["training"] = {"train": trained.train_metrics, "test": trained.test_metrics, "time_s": done(),
                           "n_support": int(len(trained.model.support_vectors_))}
    test_std = float((trained.test_metrics or {}).get("error_std", float("nan")))
    results["training"]["test_to_noise_ratio"] = test_std / results["noise"]["std"] if results["noise"]["std"] > 0 else None
    groups = [tuple(r) for r in X[:, :2]]
    gid = np.array([f"{a:g},{b:g}" for a, b in groups])

    def split(idx: np.ndarray) -> dict[str, Any]:
        return {"y": q[idx], "pred": trained.model.predict(X[idx]), "group": gid[idx],
                "groups": sorted(set(gid[idx].tolist()))}

    train_d, test_d = split(trained.selection.train), split(trained.selection.test)

    # Planning, the paper's single ascent and ours with several candidates; then the simulator's word.
    hand = barrett_hand()
    planned: dict[str, Any] = {}
    pictures: dict[str, str] = {}
    for k, (a, b) in enumerate(PLANNED_SHAPES):
        done = _stage(f"plan and simulate ({a:g}, {b:g})", log)
        tester = GraspTester(hand, Superquadric(a, b).mesh(), object_material="metal")
        entry: dict[str, Any] = {"novel": (a, b) in NOVEL}
        for label, candidates in (("paper", 1), ("candidates", 5)):
            res = plan_and_test(trained.model, a, b, candidates=candidates, tester_factory=lambda *_: tester)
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
    (root / "results.json").write_text(json.dumps(results, indent=2, default=float))
    _write_html(root, results)
    log(f"[reproduce]   report written to {root / 'index.html'} ({done():.1f} s)")
    return results


def table_rows(results: dict[str, Any]) -> list[tuple[str, str, str]]:
    """The ours-beside-the-paper table as (quantity, ours, paper) strings."""
    d, t, n = results["dataset"], results["training"], results["noise"]
    gen_t = d.get("generate") or {}
    rows = [
        ("grasps in the training dataset", f"{d['grasps']:,}", "14,400"),
        ("zero-quality grasps", f"{d['zero_quality']:,} ({100 * d['zero_quality'] / max(d['grasps'], 1):.1f} %)",
         "slightly over 3,000 (~21 %)"),
        ("simulator noise std (sphere, spread 60°)", f"{n['std']:.4f}", "0.0192"),
        ("test error std", f"{(t['test'] or {}).get('error_std', float('nan')):.4f}", "0.0412"),
        ("test error std / noise std", f"{t['test_to_noise_ratio']:.2f}" if t.get("test_to_noise_ratio") else "n/a",
         "2.1"),
    ]
    for key, entry in results["planned"].items():
        p = entry["paper"]
        c = entry["candidates"]
        rows.append((f"planned grasp ({key}){' novel' if entry['novel'] else ''}: simulated (predicted)",
                     f"{p['simulated']:.3f} ({p['predicted']:.3f}); best of {c['n_candidates']} candidates "
                     f"{c['simulated']:.3f}", f"{PAPER['planned_simulated'][key]:.3f}"))
    if gen_t:
        rows.append(("time to generate the training dataset",
                     f"{gen_t['wall_s']:.1f} s ({gen_t['grasps_per_s']:.0f} grasps/s, {gen_t['workers']})",
                     "about 4 hours (Pentium IV 2.3 GHz)"))
    plan_times = [e["paper"]["plan_time_s"] for e in results["planned"].values()]
    rows.append(("time to plan a grasp", f"{1000 * float(np.median(plan_times)):.0f} ms (median)", "under 1 s"))
    return rows


def _write_html(root: Path, results: dict[str, Any]) -> None:
    f = results["figures"]
    rows = "\n".join(f"<tr><td>{html.escape(a)}</td><td>{html.escape(b)}</td><td>{html.escape(c)}</td></tr>"
                     for a, b, c in table_rows(results))

    def img(key: str, caption: str) -> str:
        return (f'<figure><img src="{html.escape(f[key])}" alt="{html.escape(caption)}">'
                f"<figcaption>{html.escape(caption)}</figcaption></figure>") if key in f else ""

    body = f"""<!doctype html><html><head><meta charset="utf-8"><title>sqgrasp: the SVM grasping paper reproduced</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:4px 8px;font-size:14px}}figure{{display:inline-block;margin:8px;vertical-align:top}}
img{{max-width:520px;border:1px solid #eee}}figcaption{{font-size:13px;max-width:520px}}</style></head><body>
<h1>An SVM Learning Approach to Robotic Grasping — reproduced by sqgrasp</h1>
<p>{'<b>Quick run</b> (reduced sizes: a smoke test, not the paper). ' if results['quick'] else ''}Machine: {html.escape(results['machine']['platform'])}.</p>
<h2>Ours beside the paper</h2><table><tr><th>quantity</th><th>sqgrasp</th><th>paper</th></tr>{rows}</table>
<h2>Data (§III, §V)</h2>{img('fig3', 'Fig. 3: mean quality of the grasps at each of the 16 x 9 positions, sphere and rounded diamond (e1 = 1, e2 = 0.2)')}
{img('fig4', 'Fig. 4: quality histogram of the training dataset')}{img('fig7', 'Fig. 7: qualities of fixed-spread grasps on the polygonal sphere (simulator noise)')}
<h2>Learning (§IV)</h2>{img('fig5', 'Fig. 5: training grasps, simulated (blue) and predicted (red)')}{img('fig6', 'Fig. 6: test grasps, simulated (blue) and predicted (red)')}
<h2>Planned grasps (Figs. 8-10)</h2><p>Each picture shows the best simulated of the planner's distinct local maxima (the paper's single ascent is in the table).</p>{img('fig8', 'Fig. 8: planned grasp of (1.0, 0.3), seen in training')}{img('fig9', 'Fig. 9: planned grasp of the novel (0.6, 0.5)')}{img('fig10', 'Fig. 10: planned grasp of the novel (1.3, 0.2)')}
<p>Every number is in <a href="results.json">results.json</a>.</p></body></html>"""
    (root / "index.html").write_text(body, encoding="utf-8")
