"""Interactive 3-D scenes of grasps (plotly), and pages that work offline.

- `scene(x)` returns a `plotly.graph_objects.Figure` of `x`: a GraspResult, a BatchResult row (`index=`;
  or `batch.row(i)`, a GraspView that displays itself in notebooks),
  a GraspView, a plan (`PlanTestResult`, `CandidateResult` or `PlannedGrasp`: the planned grasp is
  simulated again, deterministically, on its shape's mesh), a Hand (alone, open, or at `dofs=`), or an
  object (a Mesh or GraspObject), or a superquadric fit (a FitRecord from sqgrasp.fit.load_fit, a
  SuperquadricFit or a multi-part result: each fitted surface, hover its parameters, and the cloud's
  points in one legend entry per part, outliers apart). A grasp's figure holds the object mesh, each hand link at the final pose
  (legend group "hand"), the contact points (hover: link, friction coefficient, normal), their friction
  cones (the 8-edge pyramids the quality uses, drawn out of the surface toward the hand) and the approach
  direction; `points=` adds a point cloud, `parts=` extra meshes (the parts of a composite or fitted
  object), `path=` an object trajectory (N, 3) or (N, 4, 4). Object frame, mm.
- `fig.write_html(path)` (plotly's own) writes a page with plotly.js inline: it opens offline from
  file://. `write_page(path, figures)` writes several figures on one page with plotly.js once, inline
  or as `assets/plotly.min.js` beside it.
- `repr_mimebundle(x)` is what notebooks display for grasp results, batch rows, plans, hands and fits
  (`sqgrasp.viz` attaches it as `_repr_mimebundle_`).

plotly is an optional dependency (`pip install sqgrasp[viz]`); importing this module does not import it.
"""

from __future__ import annotations

import html
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path, PurePath
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["PLOTLY_ASSET", "figure_json", "plotly_js", "repr_mimebundle", "scene", "write_page"]

PLOTLY_ASSET = "assets/plotly.min.js"
"""Where `write_page(..., assets=True)` puts plotly.js, relative to the page."""

_OBJECT = "rgb(115,158,217)"
_PART_COLORS = ("rgb(217,149,83)", "rgb(120,186,120)", "rgb(186,120,186)", "rgb(200,200,90)", "rgb(90,190,200)")
_PART_POINT_COLORS = ("rgb(120,70,25)", "rgb(40,110,40)", "rgb(110,40,110)", "rgb(110,110,20)", "rgb(20,105,115)")
_OUTLIER = "rgb(150,150,150)"
_MATERIAL = {"plastic": "rgb(140,148,158)", "rubber": "rgb(46,46,51)", "wood": "rgb(153,115,77)",
             "metal": "rgb(179,179,191)"}
_CONTACT = "rgb(219,26,26)"
_CONE = "rgb(255,140,0)"
_APPROACH = "rgb(20,120,40)"
_DECIMALS = 2  # coordinates are rounded to 0.01 mm: plenty for a picture, and half the page size


def _go() -> Any:
    try:
        import plotly.graph_objects as go
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("interactive scenes need plotly: pip install 'sqgrasp[viz]' (or plotly)") from exc
    return go


def _r(a: Any) -> NDArray[np.float64]:
    return np.round(np.asarray(a, dtype=np.float64), _DECIMALS)


def _xyz(v: NDArray[np.float64]) -> dict[str, list[float]]:
    v = _r(v).reshape(-1, 3)
    return {"x": v[:, 0].tolist(), "y": v[:, 1].tolist(), "z": v[:, 2].tolist()}


def _mesh_trace(vertices: Any, faces: Any, name: str, color: str, *, group: str | None = None,
                legend: bool = True, opacity: float = 1.0, hover: str | None = None) -> dict[str, Any]:
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return {"type": "mesh3d", **_xyz(vertices), "i": f[:, 0].tolist(), "j": f[:, 1].tolist(), "k": f[:, 2].tolist(),
            "name": name, "color": color, "opacity": opacity, "flatshading": True, "legendgroup": group or name,
            "showlegend": legend, "hovertemplate": f"{html.escape(hover or name)}<extra></extra>",
            "lighting": {"ambient": 0.45, "diffuse": 0.8, "specular": 0.15, "roughness": 0.6},
            "lightposition": {"x": 1000, "y": 600, "z": 2000}}


def _cone_mesh(points: NDArray[np.float64], normals: NDArray[np.float64], mu: NDArray[np.float64], height: float,
               edges: int = 8) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The friction pyramids as one mesh: apex at each contact, axis out of the object (-normal, the
    normal pointing into it), `edges` sides of slope mu, GraspIt!'s tangent frame (docs/conventions.md)."""
    verts, faces = [], []
    ex, ez = np.array([1.0, 0, 0]), np.array([0, 0, 1.0])
    for p, n, m in zip(points, normals, mu):
        n = n / max(np.linalg.norm(n), 1e-300)
        t1 = np.cross(n, ex)
        if np.linalg.norm(t1) < 1e-9:
            t1 = np.cross(n, ez)
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        a = np.arange(edges) * 2 * np.pi / edges
        # Forces on the object lie in n + mu (cos a t1 + sin a t2); drawn reversed, outside the object.
        rim = p - height * (n[None, :] + m * (np.cos(a)[:, None] * t1 + np.sin(a)[:, None] * t2))
        base = sum(len(x) for x in verts)
        verts.append(np.vstack([p, rim]))
        for e in range(edges):
            faces.append([base, base + 1 + e, base + 1 + (e + 1) % edges])
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.vstack(verts), np.asarray(faces, dtype=np.int64)


def _layout(title: str | None, height: int) -> dict[str, Any]:
    axis = {"title": {"text": ""}, "showbackground": False, "gridcolor": "rgb(225,225,225)",
            "zerolinecolor": "rgb(200,200,200)", "ticksuffix": " mm"}
    return {"template": "none", "height": height, "margin": {"l": 0, "r": 0, "t": 40 if title else 10, "b": 0},
            "title": {"text": html.escape(title) if title else "", "font": {"size": 13}, "x": 0.02},
            "legend": {"x": 0.0, "y": 0.98, "bgcolor": "rgba(255,255,255,0.7)", "font": {"size": 11}},
            "scene": {"aspectmode": "data", "xaxis": axis, "yaxis": axis, "zaxis": axis,
                      "camera": {"eye": {"x": 1.3, "y": -1.3, "z": 0.9}}},
            "uirevision": "scene", "paper_bgcolor": "white", "font": {"family": "sans-serif"}}


def _view_of(x: Any, index: int | None, tester: Any) -> tuple[Any, str]:
    """A GraspView and a title for a grasp result, batch row, view or plan."""
    from .planner import CandidateResult, PlannedGrasp, PlanTestResult, default_tester_factory
    from .viz import grasp_view

    grasp, extra = None, ""
    if type(x).__name__ == "PlannedObjectGrasp":  # sqgrasp.plan's answer: the grasp it simulated
        if index is not None:
            raise TypeError("index is only for a BatchResult")
        pred = "" if x.predicted_quality is None else f", predicted {x.predicted_quality:.3f}"
        return grasp_view(x.result), (f"planned ({x.strategy}, {x.simulations} simulations): epsilon "
                                      f"{x.simulated_quality:.3f}{pred} ({x.status})")
    if isinstance(x, PlanTestResult):
        grasp = x.grasp
        extra = f" — best of {len(x.candidates)} planned"
    elif isinstance(x, CandidateResult):
        grasp = x.grasp
    elif isinstance(x, PlannedGrasp):
        grasp = x
    if grasp is not None:
        if index is not None:
            raise TypeError("index is only for a BatchResult")
        t = default_tester_factory(grasp.e1, grasp.e2) if tester is None else tester
        r = t.test(grasp.point, grasp.normal, grasp.roll, grasp.spread)
        d = np.degrees
        title = (f"planned ({grasp.e1:g}, {grasp.e2:g}){extra}: eta {d(grasp.eta):.1f} omega {d(grasp.omega):.1f} "
                 f"roll {d(grasp.roll):.1f} spread {d(grasp.spread):.1f} deg; predicted "
                 f"{grasp.predicted_quality:.3f}, simulated {r.quality:.3f} ({r.status})")
        return grasp_view(r), title
    v = grasp_view(x, index, tester)
    row = "" if v.index is None else f"row {v.index}: "
    return v, f"{row}{v.status}, epsilon {v.quality:.3f}, {len(v.contact_positions)} contacts"


def scene(x: Any, *, index: int | None = None, tester: Any = None, dofs: Any = None, title: str | None = None,
          cones: bool = True, cone_height: float = 12.0, approach: bool = True, points: Any = None,
          parts: Sequence[Any] | None = None, path: Any = None, height: int = 560) -> Any:
    """The interactive 3-D scene of `x` as a plotly Figure (see the module docstring for what `x` may be);
    `index`/`tester` as in `sqgrasp.viz.grasp_view`; `dofs` (rad, or mm per `Hand.dof_units`) poses a Hand
    shown alone. `cones` draws each contact's friction pyramid (`cone_height` mm), `approach` the approach direction; `points` (N, 3),
    `parts` (meshes) and `path` ((N, 3) positions or (N, 4, 4) poses of the object) add layers. `title`
    replaces the default one (status, quality, grasp parameters). `.write_html(path)` writes it offline."""
    go = _go()
    spec = scene_spec(x, index=index, tester=tester, dofs=dofs, title=title, cones=cones, cone_height=cone_height,
                      approach=approach, points=points, parts=parts, path=path, height=height)
    return go.Figure(spec, skip_invalid=False)


def scene_spec(x: Any, *, index: int | None = None, tester: Any = None, dofs: Any = None, title: str | None = None,
               cones: bool = True, cone_height: float = 12.0, approach: bool = True, points: Any = None,
               parts: Sequence[Any] | None = None, path: Any = None, height: int = 560) -> dict[str, Any]:
    """What `scene` draws as a plain {"data": [...], "layout": {...}} dict (plotly's JSON figure format),
    built without plotly (ten times faster than the Figure: what the report uses for its hundreds of
    grasps)."""
    from .hand import Hand
    from .mesh import Mesh
    from .objects import GraspObject

    traces: list[dict[str, Any]] = []
    if isinstance(x, Hand):
        d = np.zeros(x.num_dofs) if dofs is None else dofs
        traces += _hand_traces(x, x.world_meshes(d))
        auto_title = f"{x.name}: {x.num_links} links, {x.num_dofs} DOFs"
    elif isinstance(x, (Mesh, GraspObject)):
        m = x if isinstance(x, Mesh) else x.mesh()
        traces.append(_mesh_trace(m.vertices, m.faces, "object", _OBJECT))
        auto_title = f"object: {len(m.vertices)} vertices, {len(m.faces)} triangles"
    elif _is_fit(x):
        traces, auto_title = fit_traces(x)
    else:
        view, auto_title = _view_of(x, index, tester)
        traces += grasp_traces(view, cones=cones, cone_height=cone_height, approach=approach)
    for k, part in enumerate(parts or ()):
        m = part if isinstance(part, Mesh) else part.mesh()
        traces.append(_mesh_trace(m.vertices, m.faces, f"part {k}", _PART_COLORS[k % len(_PART_COLORS)],
                                  group="parts", opacity=0.55))
    if points is not None:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        traces.append({"type": "scatter3d", **_xyz(p), "mode": "markers", "name": f"points ({len(p)})",
                       "marker": {"size": 1.8, "color": "rgb(60,60,60)"}, "hoverinfo": "skip"})
    if path is not None:
        q = np.asarray(path, dtype=np.float64)
        q = q[:, :3, 3] if q.ndim == 3 else q.reshape(-1, 3)
        traces.append({"type": "scatter3d", **_xyz(q), "mode": "lines+markers", "name": "object path",
                       "line": {"color": "rgb(120,60,160)", "width": 4}, "marker": {"size": 2}})
    return {"data": traces, "layout": _layout(auto_title if title is None else title, height)}


def _is_fit(x: Any) -> bool:
    from .fit import SuperquadricFit
    from .fit_io import FitRecord

    # a multi-part result of sqgrasp.fit: its parts are SuperquadricFits (a composite object's are shapes)
    multi = hasattr(x, "labels") and isinstance(next(iter(getattr(x, "parts", ()) or ()), None), SuperquadricFit)
    return isinstance(x, (FitRecord, SuperquadricFit)) or multi


def fit_traces(fit: Any, resolution: int = 40) -> tuple[list[dict[str, Any]], str]:
    """The traces of a superquadric fit (a FitRecord, SuperquadricFit or multi-part result) and a title:
    one mesh per part ("part k", hover: e1, e2, semi-axes, residual, inliers), then, when the fit keeps
    its cloud, one marker trace per part's points ("points of part k (n)") and the outliers ("outliers
    (n)"), so the legend toggles each."""
    from .fit_io import as_record

    rec = as_record(fit)
    traces = []
    for k, (part, res, n) in enumerate(zip(rec.parts, rec.residuals, rec.inliers)):
        m = part.mesh(resolution)
        a = part.semi_axes
        hover = (f"part {k}: e1 {part.e1:.3f}, e2 {part.e2:.3f}, semi-axes {a[0]:.1f} x {a[1]:.1f} x {a[2]:.1f} mm, "
                 f"residual {res:.3g} mm, {n} inliers")
        traces.append(_mesh_trace(m.vertices, m.faces, f"part {k}", _PART_COLORS[k % len(_PART_COLORS)],
                                  group=f"part {k}", opacity=0.6, hover=hover))
    shown = 0
    if rec.cloud is not None:
        shown = len(rec.cloud)
        for k in [*range(len(rec.parts)), -1]:
            p = rec.cloud[rec.labels == k]
            name = "outliers" if k < 0 else f"points of part {k}"
            color = _OUTLIER if k < 0 else _PART_POINT_COLORS[k % len(_PART_POINT_COLORS)]
            traces.append({"type": "scatter3d", **_xyz(p), "mode": "markers", "name": f"{name} ({len(p)})",
                           "marker": {"size": 1.8, "color": color}, "hoverinfo": "skip",
                           "legendgroup": "outliers" if k < 0 else f"part {k}"})
    src = f" of {PurePath(rec.source).name}" if rec.source else ""  # the whole path would not fit a picture
    cloud = f"{shown} of {rec.points} points shown" if rec.cloud is not None else f"{rec.points} points, none kept"
    title = (f"fit{src}: {len(rec.parts)} superquadric{'s' if len(rec.parts) > 1 else ''}, {cloud}, "
             f"{rec.outliers} outliers")
    return traces, title


def _hand_traces(hand: Any, meshes: Sequence[Any]) -> list[dict[str, Any]]:
    """One mesh per link, in one legend group "hand" (the legend entry toggles the whole hand)."""
    out = []
    for k, (m, name, mat) in enumerate(zip(meshes, hand.link_names, hand.link_materials)):
        out.append(_mesh_trace(m.vertices, m.faces, "hand" if k == 0 else name, _MATERIAL.get(mat, "gray"),
                               group="hand", legend=k == 0, hover=f"{name} ({mat})"))
    return out


def grasp_traces(view: Any, *, cones: bool = True, cone_height: float = 12.0, approach: bool = True
                 ) -> list[dict[str, Any]]:
    """The traces of one grasp (a sqgrasp.viz.GraspView), always in the same order and number — object,
    the hand's links, contacts, friction cones, approach line and arrow head — so that scenes of several
    grasps of one hand differ only in their values (contacts and cones may be empty)."""
    hand = view.hand
    traces = [_mesh_trace(view.mesh.vertices, view.mesh.faces, "object", _OBJECT)]
    traces += _hand_traces(hand, view.link_meshes())
    names = hand.link_names
    pos = np.asarray(view.contact_positions, dtype=np.float64).reshape(-1, 3)
    nrm = None if view.contact_normals is None else np.asarray(view.contact_normals).reshape(-1, 3)
    mu = None if view.contact_mu is None else np.asarray(view.contact_mu).ravel()
    text = []
    for k, b in enumerate(view.contact_links[:len(pos)]):
        link = names[b] if 0 <= b < len(names) else str(b)
        s = f"contact {k}: {link}"
        if mu is not None:
            s += f", mu {mu[k]:.2f}"
        if nrm is not None:
            s += f"<br>normal (into the object) {nrm[k, 0]:.2f}, {nrm[k, 1]:.2f}, {nrm[k, 2]:.2f}"
        text.append(s + f"<br>at {pos[k, 0]:.1f}, {pos[k, 1]:.1f}, {pos[k, 2]:.1f} mm")
    traces.append({"type": "scatter3d", **_xyz(pos), "mode": "markers", "name": f"contacts ({len(pos)})",
                   "marker": {"size": 5, "color": _CONTACT, "line": {"width": 1, "color": "black"}},
                   "text": text, "hovertemplate": "%{text}<extra></extra>", "legendgroup": "contacts"})
    if cones and nrm is not None and mu is not None:
        cv, cf = _cone_mesh(pos, nrm, mu, cone_height)
    else:
        cv, cf = np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    traces.append(_mesh_trace(cv, cf, "friction cones", _CONE, opacity=0.45, hover="friction cone"))
    T = np.asarray(view.palm_pose, dtype=np.float64)
    a = T[:3, :3] @ hand.approach_direction
    p0 = T[:3, :3] @ hand.approach_point + T[:3, 3]
    tail, head = p0 - 230.0 * a, p0 - 125.0 * a
    vis = bool(approach)
    traces.append({"type": "scatter3d", **_xyz(np.array([tail, head])), "mode": "lines", "name": "approach",
                   "legendgroup": "approach", "line": {"color": _APPROACH, "width": 6}, "visible": vis,
                   "hovertemplate": "approach direction<extra></extra>"})
    a_r = np.round(a, 4)
    h = _r(head)
    traces.append({"type": "cone", "x": [h[0]], "y": [h[1]], "z": [h[2]], "u": [a_r[0]], "v": [a_r[1]],
                   "w": [a_r[2]], "sizemode": "absolute", "sizeref": 25, "anchor": "tail", "showscale": False,
                   "legendgroup": "approach", "showlegend": False, "visible": vis, "name": "approach head",
                   "colorscale": [[0, _APPROACH], [1, _APPROACH]], "hovertemplate": "approach direction<extra></extra>"})
    return traces


# ----------------------------------------------------------------------------------------------------
# Pages


def plotly_js() -> str:
    """plotly.js (minified) from the installed plotly package."""
    from plotly.offline import get_plotlyjs

    return str(get_plotlyjs())


def figure_json(fig: Any) -> str:
    """A figure (a plotly Figure or a scene_spec dict) as compact JSON {data, layout}, safe inside a
    <script> element."""
    if isinstance(fig, Mapping):
        d = fig
    else:
        import plotly.io as pio

        d = json.loads(pio.to_json(fig, validate=False))
    return json_for_script({"data": d.get("data", []), "layout": d.get("layout", {})})


def json_for_script(obj: Any) -> str:
    """Compact JSON that cannot end the <script> element it is put in."""
    return json.dumps(obj, separators=(",", ":"), default=_json_default).replace("</", "<\\/")


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def write_page(path: str | os.PathLike[str], figures: Sequence[Any] | Mapping[str, Any], *, title: str = "sqgrasp",
               assets: bool = False, intro: str = "") -> Path:
    """Write `figures` (plotly Figures; a mapping gives each a caption) on one HTML page with plotly.js
    included once: inline (default; one file that opens offline from file://) or, with `assets=True`, as
    `assets/plotly.min.js` beside the page. `intro` is HTML put above the figures. Returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    items = list(figures.items()) if isinstance(figures, Mapping) else [("", f) for f in figures]
    if assets:
        js = out.parent / PLOTLY_ASSET
        js.parent.mkdir(parents=True, exist_ok=True)
        text = plotly_js()
        if not js.exists() or js.read_text(encoding="utf-8") != text:
            js.write_text(text, encoding="utf-8")
        script = f'<script src="{PLOTLY_ASSET}"></script>'
    else:
        script = f"<script>{plotly_js()}</script>"
    blocks = []
    for k, (caption, fig) in enumerate(items):
        blocks.append(f'<figure class="sq-fig"><div id="fig{k}" class="sq-plot"></div>'
                      f'<script type="application/json" id="fig{k}-data">{figure_json(fig)}</script>'
                      + (f"<figcaption>{html.escape(caption)}</figcaption>" if caption else "") + "</figure>")
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
{script}<style>body{{font-family:sans-serif;margin:1em 2em;color:#222}}figure{{margin:0 0 1.5em 0}}
figcaption{{font-size:13px}}</style></head><body>{intro}
{''.join(blocks)}
<script>{DRAW_JS}</script></body></html>"""
    out.write_text(page, encoding="utf-8")
    return out


DRAW_JS = """
(function () {
  var drawn = [];
  document.querySelectorAll('div.sq-plot').forEach(function (div) {
    var spec = JSON.parse(document.getElementById(div.id + '-data').textContent);
    drawn.push(Plotly.newPlot(div, spec.data, spec.layout, {responsive: true, displaylogo: false}));
  });
  Promise.all(drawn).then(function () { window.sqgraspReadyAt = performance.now(); window.sqgraspReady = true; });
})();
"""
"""Draws every `div.sq-plot` from the JSON in the <script> element with id `<div id>-data`, then sets
`window.sqgraspReady` (what the browser tests wait for) and `window.sqgraspReadyAt` (ms since navigation)."""


# ----------------------------------------------------------------------------------------------------
# Notebooks


def repr_mimebundle(x: Any, include: Any = None, exclude: Any = None) -> dict[str, Any]:
    """What Jupyter shows for `x`: its scene through plotly's renderers (the plotly mime type for
    JupyterLab, HTML elsewhere), with the plain text repr beside it; only the text when plotly is missing
    or the scene cannot be built (a GraspResult without its tester; a whole batch: its rows, `batch.row(i)`,
    display themselves)."""
    bundle: dict[str, Any] = {"text/plain": repr(x)}
    try:
        fig = scene(x)
    except (ImportError, TypeError, ValueError):
        return bundle
    try:
        bundle.update(fig._repr_mimebundle_(include, exclude))
    except Exception:  # noqa: BLE001 - a renderer problem must never break displaying the object
        return bundle
    bundle["text/plain"] = repr(x)
    return bundle
