"""What `sqgrasp show SOURCE` looks at, as interactive scenes (sqgrasp.scene): a dataset row, a report's
planned grasps, the grasps a model plans for a shape, or a superquadric fit file (its surfaces and the
cloud it kept). Every grasp is simulated again (the tester is deterministic) to get its contacts, which
datasets and reports do not store; a dataset row's simulated quality is checked against the stored one.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .scene import scene_spec

__all__ = ["Shown", "dataset_grasp", "fit_scenes", "fit_summary", "plan_scenes", "report_scenes", "source_kind"]


@dataclass
class Shown:
    """Scenes to put on a page (caption -> scene_spec dict) and a JSON-able summary of what they show."""

    scenes: dict[str, dict[str, Any]]
    info: dict[str, Any] = field(default_factory=dict)
    result: Any = None  # what a PNG shows: the GraspResult of a single grasp, or a fit's FitRecord


def source_kind(path: str | Path) -> str:
    """'dataset' (a folder with manifest.json), 'report' (a folder with results.json, or that file), 'fit'
    (a fit file: JSON whose "format" is sqgrasp.fit) or 'model' (a file written by save_model);
    ValueError otherwise."""
    p = Path(path)
    if p.is_dir():
        if (p / "manifest.json").is_file():
            return "dataset"
        if (p / "results.json").is_file():
            return "report"
        raise ValueError(f"{str(path)!r} is a folder without manifest.json (a dataset) or results.json (a report)")
    if not p.exists():
        raise ValueError(f"{str(path)!r} does not exist")
    if p.name.endswith(".json"):
        return _json_kind(p)
    from .learn import model_info

    try:
        model_info(p)
    except (ValueError, OSError) as exc:
        raise ValueError(f"{str(path)!r} is not a dataset folder, a report (results.json) or a sqgrasp model file "
                         f"({exc}) or a superquadric fit file (.json)") from None
    return "model"


def _json_kind(path: Path) -> str:
    """'fit' for a JSON file that says it is a fit file (its "format"), else 'report' (its reader says
    what is wrong with it); ValueError when it is not JSON at all."""
    from .fit_io import FORMAT

    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"{str(path)!r} is not JSON ({exc}): allowed a report's results.json or a fit file") from None
    return "fit" if isinstance(doc, dict) and doc.get("format") == FORMAT else "report"


def fit_scenes(path: str | Path) -> Shown:
    """A fit file's scene (each fitted surface and the cloud it kept, by part) and a summary of its parts."""
    from .fit_io import load_fit
    from .scene import _layout, fit_traces

    rec = load_fit(path)
    traces, title = fit_traces(rec)
    info = {"source": str(path), "kind": "fit", **fit_summary(rec)}
    return Shown({title: {"data": traces, "layout": _layout(title, 560)}}, info, rec)


def fit_summary(rec: Any) -> dict[str, Any]:
    """A FitRecord as JSON-able numbers (mm): where its points came from, how many, and each part."""
    parts = [{"e1": s.e1, "e2": s.e2, "semi_axes_mm": s.semi_axes.tolist(), "center_mm": s.pose[:3, 3].tolist(),
              "residual_mm": r, "inliers": n} for s, r, n in zip(rec.parts, rec.residuals, rec.inliers)]
    return {"fitted": rec.source, "fitted_units": rec.source_units, "fitted_kind": rec.source_kind,
            "points": rec.points, "points_kept": 0 if rec.cloud is None else len(rec.cloud),
            "outliers": rec.outliers, "parts": parts}


def _tester(e1: float, e2: float, resolution: int = 25, material: str = "metal", options: dict[str, Any] | None = None
            ) -> Any:
    from .hand import barrett_hand
    from .shapes import Superquadric
    from .tester import GraspTester

    keep = ("contact_threshold", "start_distance", "max_backoff", "cone_edges", "compute_quality", "compute_volume",
            "reference_distances")
    kw = {k: v for k, v in (options or {}).items() if k in keep}
    return GraspTester(barrett_hand(), Superquadric(e1, e2).mesh(resolution), object_material=material, **kw)


def dataset_grasp(folder: str | Path, row: int | None = None) -> Shown:
    """Row `row` of a dataset (default: its best-quality grasp), simulated again and shown."""
    from .dataset import load_dataset, read_manifest

    cfg = read_manifest(folder).get("config", {})
    mesh = cfg.get("mesh") or {}
    if mesh.get("kind", "superquadric") != "superquadric":
        raise ValueError(f"dataset {str(folder)!r} is on {mesh.get('kind')!r} objects: show reads superquadric datasets")
    table = load_dataset(folder)
    n = table.num_rows
    q = table.column("quality").to_numpy()
    if row is None:
        row = int(np.argmax(q))
    if not -n <= row < n:
        raise ValueError(f"--row {row} is outside the dataset: allowed -{n} to {n - 1}")
    row %= n
    r = {c: table.column(c)[row].as_py() for c in ("e1", "e2", "eta", "omega", "roll", "spread", "px", "py", "pz",
                                                  "nx", "ny", "nz", "quality", "status_name")}
    tester = _tester(r["e1"], r["e2"], int(mesh.get("resolution", 25)), cfg.get("object_material", "metal"),
                     cfg.get("tester_options"))
    res = tester.test(np.array([r["px"], r["py"], r["pz"]]), np.array([r["nx"], r["ny"], r["nz"]]), r["roll"],
                      r["spread"])
    d = math.degrees
    title = (f"({r['e1']:g}, {r['e2']:g}) row {row}: eta {d(r['eta']):.1f} omega {d(r['omega']):.1f} roll "
             f"{d(r['roll']):.1f} spread {d(r['spread']):.1f} deg; {res.status}, epsilon {res.quality:.3f}")
    info = {"source": str(folder), "kind": "dataset", "row": row, "rows": n, "shape": [r["e1"], r["e2"]],
            "stored_quality": r["quality"], "quality": res.quality, "status": res.status,
            "same_as_stored": bool(abs(res.quality - r["quality"]) <= 1e-9 and res.status == r["status_name"])}
    return Shown({title: scene_spec(res, title=title)}, info, res)


def report_scenes(source: str | Path) -> Shown:
    """The planned grasps of a report (its folder or results.json): the paper's single ascent and the best
    of the planned maxima of each shape, simulated again."""
    p = Path(source)
    path = p / "results.json" if p.is_dir() else p
    try:
        results = json.loads(path.read_text())
        planned = results["planned"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{str(path)!r} is not a report's results.json ({exc})") from None
    scenes: dict[str, dict[str, Any]] = {}
    rows = []
    for key, entry in planned.items():
        caption, spec, res = planned_scene(key, entry, "paper")
        scenes[caption] = spec
        rows.append({"shape": key, "plan": "paper", "simulated": res.quality, "recorded": entry["paper"]["simulated"]})
        caption, spec, res = planned_scene(key, entry, "candidates")
        scenes[caption] = spec
        rows.append({"shape": key, "plan": "candidates", "simulated": res.quality,
                     "recorded": entry["candidates"]["simulated"]})
    return Shown(scenes, {"source": str(path), "kind": "report", "planned": rows})


def planned_scene(key: str, entry: dict[str, Any], label: str, tester: Any = None, height: int = 560
                  ) -> tuple[str, dict[str, Any], Any]:
    """(caption, scene_spec, GraspResult) of one planned grasp of a report's results["planned"][key]
    (label "paper": the paper's single ascent; "candidates": the best of the planned maxima)."""
    from .shapes import Superquadric

    e1, e2 = (float(v) for v in key.split(","))
    e = entry[label]
    sq = Superquadric(e1, e2)
    t = _tester(e1, e2) if tester is None else tester
    res = t.test(sq.surface_point(e["eta"], e["omega"]), sq.normal(e["eta"], e["omega"]), e["roll"], e["spread"])
    what = "the paper's single ascent" if label == "paper" else f"best of {e.get('n_candidates', '?')} planned maxima"
    d = math.degrees
    caption = (f"({e1:g}, {e2:g}){' novel' if entry.get('novel') else ''}, {what}: eta {d(e['eta']):.1f} omega "
               f"{d(e['omega']):.1f} roll {d(e['roll']):.1f} spread {d(e['spread']):.1f} deg; predicted "
               f"{e['predicted']:.3f}, simulated {res.quality:.3f}")
    return caption, scene_spec(res, title=caption, height=height), res


def plan_scenes(model_path: str | Path, e1: float, e2: float, candidates: int = 5) -> Shown:
    """The grasps a saved model plans for Superquadric(e1, e2), each simulated, best simulated first."""
    from .learn import load_model
    from .planner import plan_and_test

    model = load_model(model_path)
    tester = _tester(e1, e2)
    res = plan_and_test(model, e1, e2, candidates=candidates, tester_factory=lambda *_: tester)
    order = sorted(res.candidates, key=lambda c: (c.grasp is not res.grasp, -c.simulated_quality))
    scenes, rows, best = {}, [], None
    d = math.degrees
    for k, c in enumerate(order):
        g = c.grasp
        r = tester.test(g.point, g.normal, g.roll, g.spread)
        best = r if k == 0 else best
        cap = (f"({e1:g}, {e2:g}) {'chosen' if k == 0 else f'candidate {k}'}: eta {d(g.eta):.1f} omega "
               f"{d(g.omega):.1f} roll {d(g.roll):.1f} spread {d(g.spread):.1f} deg; predicted "
               f"{g.predicted_quality:.3f}, simulated {r.quality:.3f} ({r.status})")
        scenes[cap] = scene_spec(r, title=cap)
        rows.append({"predicted": g.predicted_quality, "simulated": r.quality, "status": r.status,
                     "chosen": k == 0})
    return Shown(scenes, {"source": str(model_path), "kind": "plan", "shape": [e1, e2], "candidates": rows}, best)
