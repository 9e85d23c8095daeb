"""The report of `sqgrasp reproduce`: the paper's figures (3 to 7) drawn from the run's data, and the
HTML page with our numbers beside the paper's (each paper value with its section or figure), the
setting, the provenance and the comparison with GraspIt!."""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Any

import numpy as np

from .graspit_oracle import graspit_rows
from .report_beyond import beyond_html
from .report_dynamics import dynamics_html
from .report_learners import learners_html

__all__ = ["PAPER", "PAPER_SOURCES", "setup_rows", "shape_label", "table_rows", "write_html", "write_figures"]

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
def write_figures(out: Path, fig3: dict[str, Any], paper_q: np.ndarray, train: dict[str, Any],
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
    files["fig4"] = _histogram(plt, out / "fig4_quality_histogram.png", paper_q, 50, "#4472c4", "grasp quality (epsilon)",
                               f"{len(paper_q):,} grasps of {len(train['groups'])} superquadrics")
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
    files["fig7"] = _histogram(plt, out / "fig7_noise.png", noise_q, 20, "#70ad47", "quality (sphere, spread 60 deg)",
                               f"{len(noise_q)} grasps: std {np.std(noise_q):.4f} (paper 0.0192)")
    return files


def _histogram(plt: Any, path: Path, values: np.ndarray, bins: int, color: str, xlabel: str, title: str) -> str:
    """A histogram of `values` saved to `path` (Figs. 4 and 7); returns the file name."""
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    ax.hist(values, bins=bins, color=color)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("grasps")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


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


def _paper(value: str, source: str) -> str:
    return f"{value} ({source})"


def table_rows(results: dict[str, Any]) -> list[tuple[str, str, str]]:
    """The ours-beside-the-paper table as (quantity, ours, paper) strings; each paper value names its
    section or figure. The paper's single gradient ascent and sqgrasp's best of several planned maxima
    are separate rows (the second has no paper value)."""
    d, t, n = results["dataset"], results["training"], results["noise"]
    src = PAPER_SOURCES
    cfg = results.get("config")
    if not cfg:  # results written before the config was recorded
        from dataclasses import asdict

        from .reproduce import ReproduceConfig

        cfg = asdict(ReproduceConfig.quick() if results.get("quick") else ReproduceConfig.full())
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


def _table(head: list[str], rows: list[tuple[str, ...]]) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = "\n".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def write_html(root: Path, results: dict[str, Any], interactive: dict[str, str] | None = None) -> None:
    """Write root/index.html. `interactive` (report_interactive.interactive_report's sections) adds the
    interactive Figs. 3-7, the planned grasps' and the gallery's 3-D viewers; the static PNGs stay (behind
    each interactive figure, under "static picture")."""
    f = results["figures"]
    iv = interactive or {}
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

    def fig(key: str, caption: str, chart: str | None = None) -> str:
        """The interactive chart of figure `key` with its static picture folded away, or the picture."""
        chart = iv.get(key) if chart is None else chart
        if not chart:
            return img(key, caption)
        return f'{chart}<details class="sq-static"><summary>static picture</summary>{img(key, caption)}</details>'

    if iv:
        viewers = (f"<h2>Planned grasps in 3-D</h2>{iv['planned']}<h2>Gallery: typical grasps of each training shape</h2>"
                   f"{iv['gallery']}")
        fig3_viewer = iv["fig3_viewer"]
    else:
        viewers = fig3_viewer = ""

    body = f"""<!doctype html><html><head><meta charset="utf-8"><title>sqgrasp: the SVM grasping paper reproduced</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}}table{{border-collapse:collapse;margin-bottom:1em}}
td,th{{border:1px solid #ccc;padding:4px 8px;font-size:14px;vertical-align:top}}th{{background:#f4f4f4}}figure{{display:inline-block;margin:8px;vertical-align:top}}
img{{max-width:520px;border:1px solid #eee}}figcaption{{font-size:13px;max-width:520px}}
.sq-figure{{display:block;margin:8px 0}}.sq-figure figcaption{{max-width:none}}.sq-viewer{{border:1px solid #ddd;padding:6px;margin:8px 0}}
.sq-caption{{margin:4px 0;font-weight:bold;font-size:14px}}.sq-note{{font-size:13px;margin:4px 0}}details.sq-static{{margin:0 0 1em 0;font-size:13px}}</style>
{iv.get('head', '')}</head><body>
<h1>An SVM Learning Approach to Robotic Grasping — reproduced by sqgrasp</h1>
<p>{'<b>Quick run</b> (reduced sizes: a smoke test, not the paper). ' if results['quick'] else ''}{html.escape(prov_txt)}.</p>
<h2>Ours beside the paper</h2>{main}
<p>"Paper's single ascent" is the planner of §IV-C: one gradient ascent of the regression from its best support vector.
"Best of k planned maxima" is sqgrasp's extension: up to k distinct local maxima, each simulated, the best kept; the paper's
ascent is always one of them, so it is never worse. It has no counterpart in the paper.</p>
<h2>Setting</h2>{setup}
<h2>Data (§III, §V)</h2>{fig('fig3', 'Fig. 3: mean quality of the grasps at each of the 16 x 9 positions, sphere and rounded diamond (e1 = 1, e2 = 0.2)')}{fig3_viewer}
{fig('fig4', 'Fig. 4: quality histogram of the training dataset')}{fig('fig7', 'Fig. 7: qualities of fixed-spread grasps on the polygonal sphere (simulator noise)')}
<h2>Learning (§IV, §V)</h2>{fig('fig5', 'Fig. 5: training grasps, simulated (blue) and predicted (red), grouped by shape (e1, e2)')}{fig('fig6', 'Fig. 6: test grasps, simulated (blue) and predicted (red), grouped by shape (e1, e2)')}
<p>The test error of one split depends on which 15 of each shape's best 150 grasps are held out; the same SVR on
{len(sp.get('seeds', []))} random splits of the same selection:</p>{splits}
<h2>Planned grasps (Figs. 8-10)</h2><p>Each picture shows the best simulated of the planner's distinct local maxima; the paper's single ascent is
its own row in the table above. The planned grasp parameters (degrees):</p>{planned}
{img('fig8', 'Fig. 8: planned grasp of (1.0, 0.3), seen in training')}{img('fig9', 'Fig. 9: planned grasp of the novel (0.6, 0.5)')}{img('fig10', 'Fig. 10: planned grasp of the novel (1.3, 0.2)')}
{learners_html(results.get('learners'))}
{beyond_html(results.get('beyond'))}
{dynamics_html(results.get('dynamics'))}
{viewers}
{graspit}
<p>Every number is in <a href="results.json">results.json</a> (angles in radians, lengths in mm, times in s).</p>{iv.get('script', '')}</body></html>"""
    (root / "index.html").write_text(body, encoding="utf-8")
