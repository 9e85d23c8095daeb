"""The interactive parts of the report (`sqgrasp reproduce`): Figs. 3-7 as plotly charts with the grasps'
parameters on hover, a 3-D viewer of the planned grasps, a gallery of typical grasps (the best, the
median and a zero-quality grasp of each training shape), and a viewer that shows the best grasp of any
cell of Fig. 3 clicked. plotly.js is written once, to `assets/plotly.min.js` beside index.html, so the
page opens offline from a file:// URL; the static PNGs stay as they were.

Each 3-D viewer is one plotly scene (one WebGL context: browsers keep only about 16) whose grasps are
switched in place. Grasps of one viewer share their object and the hand's faces, so each grasp after
the first stores only what differs: the link vertices, its contacts, cones and approach (`_delta`).
Datasets keep no contacts, so the grasps shown are simulated again; the tester is deterministic, and
the gallery's and Fig. 3's simulated qualities are checked against the stored ones (a mismatch is
recorded in `stats["mismatches"]`).
"""

from __future__ import annotations

import html
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from .scene import PLOTLY_ASSET, _layout, grasp_traces, json_for_script, plotly_js

__all__ = ["interactive_report", "REPORT_JS"]

_DEG = math.degrees
_CHART_LAYOUT = {"template": "none", "margin": {"l": 60, "r": 20, "t": 40, "b": 50}, "font": {"family": "sans-serif",
                                                                                             "size": 12},
                 "hoverlabel": {"align": "left"}}


def _delta(trace: dict[str, Any], base: dict[str, Any], index: int) -> dict[str, Any]:
    """`trace` as what differs from `base` (the trace `index` of the viewer's base scene) plus `_b`."""
    if trace.get("type") != base.get("type"):
        return trace
    d = {k: v for k, v in trace.items() if base.get(k) != v}
    d["_b"] = index
    return d


class _Viewer:
    """A 3-D viewer: base scenes (full) and variants stored as deltas against one base each."""

    def __init__(self, vid: str, height: int = 560) -> None:
        self.id, self.height = vid, height
        self.bases: list[dict[str, Any]] = []
        self.variants: list[dict[str, Any]] = []
        self._base_of: dict[Any, int] = {}

    def add(self, key: Any, traces: list[dict[str, Any]], title: str, label: str, group: str = "") -> int:
        if key not in self._base_of:
            self._base_of[key] = len(self.bases)
            self.bases.append({"data": traces, "layout": _layout(None, self.height)})
        b = self._base_of[key]
        base = self.bases[b]["data"]
        data = [_delta(t, base[i], i) if i < len(base) else t for i, t in enumerate(traces)]
        self.variants.append({"b": b, "data": data, "layout": {"title": {"text": html.escape(title), "x": 0.02,
                                                                         "font": {"size": 13}},
                                                               "margin": {"l": 0, "r": 0, "t": 40, "b": 0}},
                              "label": label, "group": group})
        return len(self.variants) - 1

    def html(self, caption: str, select: bool = True) -> str:
        opts, last = [], None
        for k, v in enumerate(self.variants):
            if v["group"] != last:
                if last is not None:
                    opts.append("</optgroup>")
                opts.append(f'<optgroup label="{html.escape(v["group"])}">')
                last = v["group"]
            opts.append(f'<option value="{k}">{html.escape(v["label"])}</option>')
        if last is not None:
            opts.append("</optgroup>")
        sel = f'<select aria-label="grasp">{"".join(opts)}</select>' if select else ""
        payload = json_for_script({"bases": self.bases, "variants": self.variants})
        return (f'<div class="sq-viewer" id="{self.id}">{sel}<p class="sq-caption"></p>'
                f'<div class="sq-plot sq-3d" id="{self.id}-plot" style="height:{self.height}px"></div>'
                f'<p class="sq-note">{html.escape(caption)}</p>'
                f'<script type="application/json" id="{self.id}-data">{payload}</script></div>')


def _chart(cid: str, data: list[dict[str, Any]], layout: dict[str, Any], caption: str, png: str | None,
           extra: dict[str, Any] | None = None, viewer: str | None = None, height: int = 380) -> str:
    spec = {"data": data, "layout": {**_CHART_LAYOUT, "height": height, **layout}, **(extra or {})}
    link = f' Static picture: <a href="{html.escape(png)}">{html.escape(png)}</a>.' if png else ""
    v = f' data-viewer="{viewer}"' if viewer else ""
    return (f'<figure class="sq-figure"><div class="sq-chart" id="{cid}"{v} style="height:{height}px"></div>'
            f'<figcaption>{html.escape(caption)}{link}</figcaption>'
            f'<script type="application/json" id="{cid}-data">{json_for_script(spec)}</script></figure>')


def _histogram(cid: str, values: np.ndarray, bins: int, color: str, xlabel: str, title: str, caption: str,
               png: str | None) -> str:
    counts, edges = np.histogram(values, bins=bins)
    centers = 0.5 * (edges[:-1] + edges[1:])
    data = [{"type": "bar", "x": np.round(centers, 5).tolist(), "y": counts.tolist(),
             "width": float(edges[1] - edges[0]), "marker": {"color": color},
             "customdata": np.round(np.column_stack([edges[:-1], edges[1:]]), 4).tolist(),
             "hovertemplate": "quality %{customdata[0]:.4f} to %{customdata[1]:.4f}<br>%{y} grasps<extra></extra>"}]
    layout = {"title": {"text": html.escape(title), "font": {"size": 13}}, "bargap": 0.02,
              "xaxis": {"title": {"text": xlabel}}, "yaxis": {"title": {"text": "grasps"}}}
    return _chart(cid, data, layout, caption, png)


def _by_shape(cid: str, d: dict[str, Any], params: dict[str, np.ndarray], label: str, caption: str,
              png: str | None) -> str:
    """Figs. 5 and 6: per shape group, simulated and predicted quality sorted by the simulated one; the
    hover shows each grasp's shape, parameters and both qualities."""
    from .report import shape_label

    xs, ys, ps, cd = [], [], [], []
    ticks, labels = [], []
    x0 = 0
    for g in d["groups"]:
        m = np.flatnonzero(d["group"] == g)
        order = m[np.argsort(-d["y"][m], kind="stable")]
        n = len(order)
        x = list(range(x0, x0 + n))
        rows = np.asarray(d["rows"])[order] if "rows" in d else None
        for k, i in enumerate(order):
            xs.append(x[k])
            ys.append(round(float(d["y"][i]), 4))
            ps.append(round(float(d["pred"][i]), 4))
            if rows is not None:
                r = int(rows[k])
                cd.append([shape_label(g), *(round(_DEG(float(params[c][r])), 1) for c in ("eta", "omega", "roll",
                                                                                           "spread"))])
            else:
                cd.append([shape_label(g), None, None, None, None])
        xs.append(None)
        ys.append(None)
        ps.append(None)
        cd.append([None] * 5)
        ticks.append(x0 + (n - 1) / 2)
        labels.append(shape_label(g))
        x0 += n
    hover = ("%{customdata[0]} %{fullData.name} %{y:.4f}<br>eta %{customdata[1]}°, omega %{customdata[2]}°, "
             "roll %{customdata[3]}°, spread %{customdata[4]}°<extra></extra>")
    data = [{"type": "scatter", "mode": "lines", "name": "simulated", "x": xs, "y": ys, "customdata": cd,
             "line": {"color": "#1f4fbf", "width": 1.5}, "hovertemplate": hover},
            {"type": "scatter", "mode": "lines", "name": "predicted (SVR)", "x": xs, "y": ps, "customdata": cd,
             "line": {"color": "#d62728", "width": 1}, "hovertemplate": hover}]
    layout = {"xaxis": {"tickvals": ticks, "ticktext": labels, "title": {"text": f"{label} grasps, grouped by shape "
                                                                                "(e1, e2), each sorted by simulated quality"}},
              "yaxis": {"title": {"text": "quality (epsilon)"}}, "hovermode": "closest",
              "legend": {"x": 0.99, "xanchor": "right", "y": 0.99}}
    return _chart(cid, data, layout, caption, png)


class _Testers:
    def __init__(self, resolution: int, material: str) -> None:
        self.resolution, self.material, self._t = resolution, material, {}

    def __call__(self, e1: float, e2: float) -> Any:
        from .hand import barrett_hand
        from .shapes import Superquadric
        from .tester import GraspTester

        key = (float(e1), float(e2))
        if key not in self._t:
            self._t[key] = GraspTester(barrett_hand(), Superquadric(*key).mesh(self.resolution),
                                       object_material=self.material)
        return self._t[key]


def _rows_of(table: Any, rows: np.ndarray) -> dict[str, np.ndarray]:
    cols = ("e1", "e2", "eta", "omega", "roll", "spread", "px", "py", "pz", "nx", "ny", "nz", "quality")
    return {c: table.column(c).to_numpy()[rows] for c in cols}


def _simulate(testers: _Testers, table: Any, rows: np.ndarray, stats: dict[str, Any]) -> list[Any]:
    """Views of the dataset rows `rows` simulated again with their contacts (one test_many per shape)."""
    from .viz import grasp_view

    r = _rows_of(table, rows)
    views: list[Any] = [None] * len(rows)
    shapes = sorted(set(zip(r["e1"].tolist(), r["e2"].tolist())))
    for e1, e2 in shapes:
        m = np.flatnonzero((r["e1"] == e1) & (r["e2"] == e2))
        t = testers(e1, e2)
        b = t.test_many(np.column_stack([r["px"][m], r["py"][m], r["pz"][m]]),
                        np.column_stack([r["nx"][m], r["ny"][m], r["nz"][m]]), r["roll"][m], r["spread"][m],
                        contacts=True)
        for k, i in enumerate(m):
            views[i] = grasp_view(b, index=k)
            if abs(float(b.quality[k]) - float(r["quality"][i])) > 1e-9:
                stats["mismatches"].append({"row": int(rows[i]), "stored": float(r["quality"][i]),
                                            "simulated": float(b.quality[k])})
    stats["simulated"] += len(rows)
    return views


def _title(r: dict[str, np.ndarray], i: int, view: Any, what: str) -> str:
    return (f"({r['e1'][i]:g}, {r['e2'][i]:g}) {what}: eta {_DEG(r['eta'][i]):.1f} omega {_DEG(r['omega'][i]):.1f} "
            f"roll {_DEG(r['roll'][i]):.1f} spread {_DEG(r['spread'][i]):.1f} deg; {view.status}, epsilon "
            f"{view.quality:.3f}, {len(view.contact_positions)} contacts")


def _gallery(table: Any, testers: _Testers, stats: dict[str, Any]) -> str:
    """The best, the median and a zero-quality grasp of each training shape."""
    from .report import shape_label

    e1 = table.column("e1").to_numpy()
    e2 = table.column("e2").to_numpy()
    q = table.column("quality").to_numpy()
    status = np.asarray(table.column("status_name").to_numpy(zero_copy_only=False))
    picks: list[tuple[int, str]] = []
    for a, b in sorted(set(zip(e1.tolist(), e2.tolist()))):
        m = np.flatnonzero((e1 == a) & (e2 == b))
        qs = q[m]
        picks.append((int(m[np.argmax(qs)]), "best"))
        # the median grasp: the lower middle one by quality (an element, unlike np.median of an even count)
        picks.append((int(m[np.argsort(qs, kind="stable")[(len(m) - 1) // 2]]), "median"))
        zero = m[qs <= 0.0]
        if len(zero):  # prefer a grasp that closed but is not force closure over one that missed
            ok = zero[status[zero] == "ok"]
            picks.append((int((ok if len(ok) else zero)[0]), "zero quality"))
    rows = np.array([p for p, _ in picks])
    views = _simulate(testers, table, rows, stats)
    r = _rows_of(table, rows)
    v = _Viewer("v-gallery")
    for k, ((_, what), view) in enumerate(zip(picks, views)):
        label = shape_label(f"{r['e1'][k]:g},{r['e2'][k]:g}")
        v.add((r["e1"][k], r["e2"][k]), grasp_traces(view), _title(r, k, view, what), f"{label} {what}", label)
    return v.html("Typical grasps of each training shape: its best, its median by quality, and a "
                  "zero-quality one (one that closed without force closure where there is one). Drag to turn, "
                  "scroll to zoom; the legend switches the object, the hand, the contacts, their friction cones "
                  "and the approach on and off. Each grasp is simulated again from its dataset row.")


def _planned(results: dict[str, Any], testers: _Testers, paper: Any, stats: dict[str, Any]) -> str:
    """Every planned grasp and, for a shape of the training set, the best grasp the sampling found on it."""
    from .viewer import planned_scene

    e1s, e2s = paper.column("e1").to_numpy(), paper.column("e2").to_numpy()
    q = paper.column("quality").to_numpy()
    v = _Viewer("v-planned")
    for key, entry in results["planned"].items():
        e1, e2 = (float(s) for s in key.split(","))
        group = f"({e1:g}, {e2:g}){' novel' if entry.get('novel') else ''}"
        for label in ("candidates", "paper"):
            caption, spec, res = planned_scene(key, entry, label, tester=testers(e1, e2))
            what = "best of the planned maxima" if label == "candidates" else "the paper's single ascent"
            v.add((e1, e2), spec["data"], caption, f"({e1:g}, {e2:g}) {what}", group)
        m = np.flatnonzero(np.isclose(e1s, e1) & np.isclose(e2s, e2))
        if len(m):  # a training shape: the best grasp found by sampling, for comparison
            row = np.array([m[np.argmax(q[m])]])
            view = _simulate(testers, paper, row, stats)[0]
            what = f"best of the {len(m):,} sampled training grasps"
            v.add((e1, e2), grasp_traces(view), _title(_rows_of(paper, row), 0, view, what),
                  f"({e1:g}, {e2:g}) {what} (search)", group)
    return v.html("Every planned grasp of Figs. 8-10: the best simulated of sqgrasp's planned maxima and the paper's "
                  "single gradient ascent, simulated again at the planned parameters; for a shape of the training "
                  "set also the best grasp its sampled dataset holds, to compare planning with search.")


def _fig3(table: Any, grids: dict[str, Any], testers: _Testers, stats: dict[str, Any], png: str | None
          ) -> tuple[str, str]:
    """The two heatmaps of Fig. 3 (hover: position, mean and best quality, grasps) and the viewer that shows
    the best grasp of the clicked cell."""
    e1 = table.column("e1").to_numpy()
    e2 = table.column("e2").to_numpy()
    eta = table.column("eta").to_numpy()
    om = np.mod(table.column("omega").to_numpy(), 2 * math.pi)
    q = table.column("quality").to_numpy()
    viewer = _Viewer("v-fig3")
    charts = []
    shapes = sorted(set(zip(e1.tolist(), e2.tolist())), key=lambda s: -s[1])
    for n, ((a, b), (label, grid)) in enumerate(zip(shapes, grids.items())):
        etas, omegas, mean = grid["etas"], grid["omegas"], grid["mean"]
        s = (e1 == a) & (e2 == b)
        best_rows = np.full(mean.shape, -1, dtype=np.int64)
        count = np.zeros(mean.shape, dtype=np.int64)
        best_q = np.full(mean.shape, np.nan)
        for i, e in enumerate(etas):
            for j, w in enumerate(omegas):
                m = np.flatnonzero(s & (np.abs(eta - e) < 1e-9) & (np.abs(om - w) < 1e-9))
                count[i, j] = len(m)
                if len(m):
                    k = m[np.argmax(q[m])]
                    best_rows[i, j], best_q[i, j] = k, q[k]
        flat = best_rows[best_rows >= 0]
        views = iter(_simulate(testers, table, flat, stats))
        r = _rows_of(table, flat)
        cells: list[list[int | None]] = [[None] * len(omegas) for _ in etas]
        c = 0
        for i in range(len(etas)):
            for j in range(len(omegas)):
                if best_rows[i, j] < 0:
                    continue
                view = next(views)
                what = f"best of {count[i, j]} at this position"
                cells[i][j] = viewer.add((a, b), grasp_traces(view), _title(r, c, view, what),
                                         f"{label}: eta {_DEG(etas[i]):.0f}°, omega {_DEG(omegas[j]):.0f}°", label)
                c += 1
        data = [{"type": "heatmap", "z": np.round(mean, 4).tolist(), "x": [round(_DEG(w), 1) for w in omegas],
                 "y": [round(_DEG(e), 1) for e in etas], "colorscale": "Viridis",
                 "colorbar": {"title": {"text": "mean quality"}},
                 "customdata": np.dstack([count, np.round(np.nan_to_num(best_q), 4)]).tolist(),
                 "hovertemplate": ("eta %{y}°, omega %{x}°<br>mean quality %{z:.3f} over %{customdata[0]} grasps"
                                   "<br>best %{customdata[1]:.3f} (click to see it)<extra></extra>")}]
        layout = {"title": {"text": html.escape(label), "font": {"size": 13}},
                  "xaxis": {"title": {"text": "longitude omega (deg)"}}, "yaxis": {"title": {"text": "latitude eta (deg)"}}}
        charts.append(_chart(f"c-fig3-{n}", data, layout, f"Fig. 3, {label}: mean quality at each position. Hover a "
                             "cell for its numbers; click it to see its best grasp below.", png if n == 0 else None,
                             extra={"cells": cells}, viewer="v-fig3", height=340))
    return "".join(charts), viewer.html("The best grasp of the Fig. 3 cell last clicked (at first: the first cell).",
                                        select=False)


def interactive_report(root: Path, results: dict[str, Any], *, paper: Any, fig3: Any, fig3_grids: dict[str, Any],
                       noise_q: np.ndarray, train: dict[str, Any], test: dict[str, Any], resolution: int = 25,
                       material: str = "metal") -> tuple[dict[str, str], dict[str, Any]]:
    """The report's interactive sections as HTML (keys head, fig3, fig3_viewer, fig4, fig5, fig6, fig7,
    planned, gallery, script) and statistics (grasps simulated, mismatches, seconds). Writes
    `root/assets/plotly.min.js`."""
    t0 = time.perf_counter()
    js = root / PLOTLY_ASSET
    js.parent.mkdir(parents=True, exist_ok=True)
    text = plotly_js()
    if not js.exists() or js.read_text(encoding="utf-8") != text:
        js.write_text(text, encoding="utf-8")
    f = results.get("figures", {})
    stats: dict[str, Any] = {"simulated": 0, "mismatches": []}
    testers = _Testers(resolution, material)
    params = {c: paper.column(c).to_numpy() for c in ("eta", "omega", "roll", "spread")}
    out: dict[str, str] = {"head": f'<script src="{PLOTLY_ASSET}"></script>'}
    out["fig3"], out["fig3_viewer"] = _fig3(fig3, fig3_grids, testers, stats, f.get("fig3"))
    pq = paper.column("quality").to_numpy()
    out["fig4"] = _histogram("c-fig4", pq, 50, "#4472c4", "grasp quality (epsilon)",
                             f"{len(pq):,} grasps of {len(train['groups'])} superquadrics",
                             "Fig. 4: quality histogram of the training dataset (hover a bar for its range and count).",
                             f.get("fig4"))
    out["fig7"] = _histogram("c-fig7", noise_q, 20, "#70ad47", "quality (sphere, spread 60 deg)",
                             f"{len(noise_q)} grasps: std {np.std(noise_q):.4f} (paper 0.0192)",
                             "Fig. 7: qualities of fixed-spread grasps on the polygonal sphere (simulator noise).",
                             f.get("fig7"))
    out["fig5"] = _by_shape("c-fig5", train, params, "training", "Fig. 5: training grasps, simulated (blue) and "
                            "predicted (red); hover a point for the grasp's shape, parameters and qualities.",
                            f.get("fig5"))
    out["fig6"] = _by_shape("c-fig6", test, params, "test", "Fig. 6: test grasps, simulated (blue) and predicted "
                            "(red); hover a point for the grasp's shape, parameters and qualities.", f.get("fig6"))
    out["planned"] = _planned(results, testers, paper, stats)
    out["gallery"] = _gallery(paper, testers, stats)
    out["script"] = f"<script>{REPORT_JS}</script>"
    stats["time_s"] = time.perf_counter() - t0
    return out, stats


REPORT_JS = """
(function () {
  var cfg = {responsive: true, displaylogo: false};
  var pending = [], viewers = {};
  function spec(id) { return JSON.parse(document.getElementById(id).textContent); }
  function merged(V, k) {
    var v = V.variants[k], base = V.bases[v.b];
    var data = v.data.map(function (t) {
      if (t._b === undefined) return t;
      var o = Object.assign({}, base.data[t._b], t); delete o._b; return o;
    });
    return {data: data, layout: Object.assign({}, base.layout, v.layout)};
  }
  document.querySelectorAll('div.sq-viewer').forEach(function (el) {
    var V = spec(el.id + '-data'), plot = el.querySelector('.sq-plot'), sel = el.querySelector('select');
    var cap = el.querySelector('.sq-caption');
    function show(k) {
      var m = merged(V, k);
      if (sel) sel.value = String(k);
      cap.textContent = V.variants[k].label;
      el.setAttribute('data-shown', String(k));
      return Plotly.react(plot, m.data, m.layout, cfg);
    }
    viewers[el.id] = {show: show, count: V.variants.length};
    if (sel) sel.addEventListener('change', function () { show(+sel.value); });
    pending.push(show(0));
  });
  document.querySelectorAll('div.sq-chart').forEach(function (div) {
    var s = spec(div.id + '-data'), target = div.getAttribute('data-viewer');
    pending.push(Plotly.newPlot(div, s.data, s.layout, cfg).then(function (gd) {
      if (target && s.cells) gd.on('plotly_click', function (ev) {
        var p = ev.points[0], ij = p.pointNumber || p.pointIndex, k = s.cells[ij[0]][ij[1]];
        if (k !== null && k !== undefined) viewers[target].show(k);
      });
      return gd;
    }));
  });
  window.sqgraspViewers = viewers;
  Promise.all(pending).then(function () { window.sqgraspReadyAt = performance.now(); window.sqgraspReady = true; });
})();
"""
"""Draws the report's charts and viewers from their JSON, wires the selects and Fig. 3's clicks, then sets
`window.sqgraspReady` (and `sqgraspReadyAt`, ms since navigation) for the browser tests."""
