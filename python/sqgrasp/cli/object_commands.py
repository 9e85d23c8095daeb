"""Commands on one object or one result: `test` (random grasps on your mesh), `fit` (superquadrics for a
cloud) and `show` (a grasp, a dataset row, a report, a model's plans or a fit, as pictures and pages)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ._paths import output_file, say


def hand_from_arg(value: str) -> Any:
    """The hand `--hand` names: one of sqgrasp.hands(), else a hand file or URDF path."""
    from ..hand import hand, hands, load_hand

    if value in hands():
        return hand(value)
    if not Path(value).is_file():
        raise ValueError(f"--hand {value!r} is neither a known hand ({', '.join(hands())}) nor a file")
    return load_hand(value)


def cmd_test(args: argparse.Namespace) -> int:
    """`sqgrasp test OBJECT`: random grasps on a mesh file, what the mesh is and the best grasps."""
    import json
    import math
    import warnings

    import numpy as np

    from ..loading import load_mesh
    from ..tester import STATUS_NAMES, GraspTester

    if not 1 <= args.grasps <= 10**7:
        raise ValueError(f"--grasps {args.grasps} is out of range: allowed 1 to 10,000,000")
    if args.out:
        output_file(args.out, "--out")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obj = load_mesh(args.object, units=args.units, scale=args.scale, repair=args.repair)
        tester = GraspTester(hand_from_arg(args.hand), obj, object_material=args.material)
    for w in caught:
        print(f"sqgrasp test: warning: {w.message}", file=sys.stderr)
    points, normals, rolls, spreads = random_grasps(obj, args.grasps, args.seed)
    batch = tester.test_many(points, normals, rolls, spreads)
    r = obj.input_report
    counts = {name: int(np.count_nonzero(batch.status == i)) for i, name in enumerate(STATUS_NAMES)}
    best = np.argsort(-batch.quality, kind="stable")[:5]
    info = {
        "object": str(args.object), "faces": int(len(obj.mesh().faces)), "extent_mm": obj.mesh().extents.tolist(),
        "closed": obj.is_closed, "components": int(r.components), "boundary_edges": int(r.boundary_edges),
        "nonmanifold_edges": int(r.nonmanifold_edges), "degenerate_faces": int(r.degenerate_faces),
        "merged_vertices": int(obj.repairs.merged_vertices), "center_mm": obj.center_of_mass().tolist(),
        "center_source": obj.center_source, "notes": list(obj.notes), "status": counts,
        "force_closure": int(np.count_nonzero(batch.quality > 0)), "best": [
            {"quality": float(batch.quality[i]), "point": points[i].round(3).tolist(), "normal": normals[i].round(6).tolist(),
             "roll_deg": round(math.degrees(rolls[i]), 3),
             # a hand without a spread DOF (a parallel jaw) ignores the spread: none to report
             "spread_deg": round(math.degrees(spreads[i]), 3) if "spread" in tester.hand.dof_names else None}
            for i in best]}
    if args.out:
        table = np.column_stack([points, normals, rolls, spreads, batch.status, batch.quality])
        np.savetxt(args.out, table, delimiter=",", header="x,y,z,nx,ny,nz,roll,spread,status,quality", comments="",
                   fmt=["%.6f"] * 8 + ["%d", "%.6f"])
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    ext = "x".join(f"{e:.1f}" for e in info["extent_mm"])
    print(f"{args.object}: {info['faces']} faces, {ext} mm; as given {info['components']} pieces, "
          f"{info['boundary_edges']} boundary edges, {info['degenerate_faces']} degenerate faces; prepared "
          f"({info['merged_vertices']} vertices merged): {'closed' if obj.is_closed else 'open'}")
    print(f"centre of mass {np.round(obj.center_of_mass(), 2).tolist()} mm ({obj.center_source}); torque scale "
          f"{tester.object_max_radius:.1f} mm" + "".join(f"\nnote: {n}" for n in obj.notes))
    print(f"{args.grasps} grasps: " + ", ".join(f"{k} {v}" for k, v in counts.items() if v) +
          f"; force closure {info['force_closure']}")
    for k, b in enumerate(info["best"], 1):
        spread = "" if b["spread_deg"] is None else f" spread {b['spread_deg']:.1f}"
        print(f"  best {k}: epsilon {b['quality']:.3f} at {b['point']} roll {b['roll_deg']:.1f}{spread} deg")
    if args.out:
        print(f"wrote {args.out}")
    return 0


def random_grasps(obj: Any, count: int, seed: int) -> tuple[Any, Any, Any, Any]:
    """The grasps `sqgrasp test` (and `sqgrasp validate`) tries on an object: `count` start points uniform
    on its surface with their outward normals (obj.sample_surface(count, seed)), rolls uniform in
    [0, 2 pi) and spreads in [0, pi / 2) from seed + 1. Returns (points, normals, rolls, spreads)."""
    import math

    import numpy as np

    points, normals = obj.sample_surface(count, seed=seed)
    rng = np.random.default_rng(seed + 1)
    rolls, spreads = rng.uniform(0.0, 2.0 * math.pi, count), rng.uniform(0.0, math.pi / 2, count)
    return points, normals, rolls, spreads


def cmd_fit(args: argparse.Namespace) -> int:
    """`sqgrasp fit FILE`: superquadrics fitted to a point cloud or a mesh's surface, saved as a fit file;
    the summary (read back from the file written) on stdout as JSON."""
    import json
    import time
    import warnings

    from .. import fit as fitting
    from ..fit_io import load_fit, read_points, save_fit
    from ..viewer import fit_summary

    several = getattr(fitting, "superquadrics", None)  # several superquadrics: sqgrasp.fit.superquadrics
    if not 1 <= args.max_parts <= 64:
        raise ValueError(f"--max-parts {args.max_parts} is out of range: allowed 1 to 64")
    if args.max_parts > 1 and several is None:
        raise ValueError(f"--max-parts {args.max_parts} needs sqgrasp.fit.superquadrics, which this sqgrasp does not "
                         "have: use --max-parts 1")
    if not 0.0 <= args.outlier_ratio < 1.0:
        raise ValueError(f"--outlier-ratio {args.outlier_ratio:g} is out of range: allowed 0 <= R < 1")
    if not 10 <= args.points <= 10**7:
        raise ValueError(f"--points {args.points} is out of range: allowed 10 to 10,000,000")
    if not 0 <= args.seed < 2**32:
        raise ValueError(f"--seed {args.seed} is out of range: allowed 0 to 2**32 - 1")
    out = output_file(args.out, "--out")
    png = output_file(args.png, "--png") if args.png else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        kind, units, points = read_points(args.file, units=args.units, mesh_points=args.points, seed=args.seed)
    for w in caught:
        print(f"sqgrasp fit: warning: {w.message}", file=sys.stderr)
    say(f"fitting {'a superquadric' if args.max_parts == 1 else f'up to {args.max_parts} superquadrics'} to "
         f"{len(points):,} points ...")
    t0 = time.perf_counter()
    if args.max_parts == 1:
        result = fitting.superquadric(points, outlier_ratio=args.outlier_ratio, seed=args.seed)
    else:
        result = several(points, max_parts=args.max_parts, outlier_ratio=args.outlier_ratio, seed=args.seed)
    seconds = time.perf_counter() - t0
    save_fit(result, out, cloud=points, source=args.file, source_units=units, source_kind=kind, seed=args.seed)
    rec = load_fit(out)
    info = {"source": str(args.file), **fit_summary(rec), "fit_s": round(seconds, 3), "out": str(out), "png": None}
    if png is not None:
        from ..viz import render_fit

        n = len(rec.parts)
        info["png"] = str(render_fit(rec, png, title=f"{Path(args.file).name}: {n} superquadric{'s' if n > 1 else ''}, "
                                                      f"{rec.points:,} points, {rec.outliers:,} outliers"))
    print(json.dumps(info, indent=1))
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    """`sqgrasp show`: one grasp on a superquadric as a picture, numbers and page; or SOURCE as a page."""
    import json
    import math

    if args.source is not None:
        return _show_source(args)
    if args.shape is None:
        raise ValueError("give a SOURCE (dataset folder, report, model or fit file) or --shape E1 E2 for one grasp")
    from ..hand import barrett_hand
    from ..shapes import Superquadric
    from ..tester import GraspTester
    from ..viz import export_scene, render_grasp

    e1, e2 = args.shape
    if not -90.0 <= args.eta <= 90.0:
        raise ValueError(f"--eta {args.eta:g} is outside the latitude range: allowed -90 to 90 (deg)")
    if not 0.0 <= args.spread <= 180.0:
        raise ValueError(f"--spread {args.spread:g} is outside the spread range: allowed 0 to 180 (deg)")
    for flag, v in (("--width", args.width), ("--height", args.height)):
        if not 16 <= v <= 8192:
            raise ValueError(f"{flag} {v} is not a picture size: allowed 16 to 8192 (pixels)")
    args.out = args.out or "grasp.png"
    output_file(args.out, "--out")
    if args.scene:
        output_file(args.scene, "--scene")
    if args.html:
        output_file(args.html, "--html")
    sq = Superquadric(e1, e2)
    eta, omega = math.radians(args.eta), math.radians(args.omega)
    tester = GraspTester(barrett_hand(), sq.mesh(args.resolution), object_material=args.material)
    r = tester.test(sq.surface_point(eta, omega), sq.normal(eta, omega), math.radians(args.roll),
                    math.radians(args.spread))
    title = f"({e1:g}, {e2:g}) eta {args.eta:g} omega {args.omega:g} roll {args.roll:g} spread {args.spread:g} deg: " \
            f"{r.status}, epsilon {r.quality:.3f}"
    out = render_grasp(r, args.out, width=args.width, height=args.height, title=title)
    if args.scene:
        export_scene(r, args.scene)
    info = {"status": r.status, "quality": r.quality, "volume": r.volume,
            "links_in_contact": list(r.links_in_contact), "num_contacts": r.num_contacts,
            "dofs_deg": [round(math.degrees(d), 3) for d in r.dofs], "picture": str(out), "scene": args.scene}
    if args.html:
        from ..scene import scene_spec, write_page

        info["html"] = str(_show_page(args, write_page, {title: scene_spec(r, title=title)}))
    print(json.dumps(info, indent=1))
    return 0


def _show_source(args: argparse.Namespace) -> int:
    """`sqgrasp show SOURCE`: a dataset row, a report's planned grasps, a model's plans or a fit file, as a
    page (and, for one grasp or a fit, a picture with --out)."""
    import json

    from .. import viewer
    from ..scene import write_page

    kind = viewer.source_kind(args.source)
    src = Path(args.source).resolve()
    html_out = args.html or f"{(src.stem if src.is_file() else src.name) or 'sqgrasp'}_{kind}.html"
    output_file(html_out, "--html")
    args.html = html_out
    if args.out:
        output_file(args.out, "--out")
    if kind == "dataset":
        shown = viewer.dataset_grasp(args.source, args.row)
    elif kind == "report":
        shown = viewer.report_scenes(args.source)
    elif kind == "fit":
        shown = viewer.fit_scenes(args.source)
    else:
        if args.shape is None:
            raise ValueError("a model needs --shape E1 E2: the shape to plan grasps for")
        shown = viewer.plan_scenes(args.source, args.shape[0], args.shape[1], args.candidates)
    info = dict(shown.info)
    info["html"] = str(_show_page(args, write_page, shown.scenes))
    if args.out and shown.result is not None:
        from ..viz import render_fit, render_grasp

        render = render_fit if kind == "fit" else render_grasp
        info["picture"] = str(render(shown.result, args.out, width=args.width, height=args.height,
                                     title=next(iter(shown.scenes))))
    print(json.dumps(info, indent=1))
    return 0


def _show_page(args: argparse.Namespace, write_page: Any, scenes: dict[str, Any]) -> Path:
    """Write the page of `scenes` to --html (plotly.js inline: it opens offline) and open it when --open."""
    path = write_page(args.html, scenes, title="sqgrasp show")
    say(f"wrote {path}")
    if args.open:
        import webbrowser

        if not webbrowser.open(path.resolve().as_uri()):
            say("no web browser to open it with here; open the file above")
    return path

