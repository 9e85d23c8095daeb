"""The `sqgrasp` command line: one subcommand per job (reproduce, shapes, generate, train, plan, show, test, fit).

Every error is one line on stderr (`sqgrasp COMMAND: error: ...`) and exit status 2 (1 when some
dataset chunks failed, 130 when interrupted by Ctrl-C or SIGTERM). Output paths are checked, and their
missing folders created, before any work starts.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable
from collections.abc import Sequence

Command = Callable[[argparse.Namespace], int]


def _output_file(path: str, flag: str) -> Path:
    """`path` as a file this process can write: its missing folders are made, and a folder, a parent
    that is a file, or an unwritable place is refused now rather than after the work."""
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{flag} {path!r} is a folder: allowed a file path")
    _output_folder(str(p.parent), flag, of=path)  # a bare name's parent is "."
    if p.exists() and not os.access(p, os.W_OK):
        raise ValueError(f"{flag} {path!r} cannot be written: permission denied")
    return p


def _output_folder(path: str, flag: str, of: str | None = None) -> Path:
    """`path` as a folder this process can write into (made if missing)."""
    p = Path(path)
    what = f"{flag} {of or path!r}"
    for parent in [p, *p.parents]:
        if parent.exists():
            if not parent.is_dir():
                raise ValueError(f"{what}: {str(parent)!r} is a file, not a folder")
            break
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError as exc:
        raise ValueError(f"{what}: cannot write in {str(p)!r} ({exc.strerror or exc})") from None
    return p


def _say(text: str) -> None:
    """A progress line on stderr (stdout keeps the results)."""
    print(text, file=sys.stderr, flush=True)


def _cmd_shapes(args: argparse.Namespace) -> int:
    from .shapes import Superquadric, paper_training_set

    out = None if args.out is None else _output_folder(args.out, "--out")
    print(f"{'shape':>14} {'vertices':>9} {'faces':>6} {'volume (cm^3)':>14} {'max radius (mm)':>16}")
    for e1, e2 in paper_training_set():
        mesh = Superquadric(e1, e2).mesh(args.resolution)
        path = "" if out is None else f"   {mesh.save(out / f'se_e1_{e1:.1f}_e2_{e2:.1f}.off')}"
        print(f"({e1:.1f}, {e2:.1f}) {len(mesh.vertices):>14} {len(mesh.faces):>6} "
              f"{mesh.volume / 1000:>14.1f} {mesh.max_radius():>16.2f}{path}")
    return 0


def _shape_arg(text: str) -> tuple[float, float]:
    try:
        e1, e2 = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a shape: allowed E1,E2 (e.g. 1.0,0.3)") from None
    return e1, e2


def _cmd_generate(args: argparse.Namespace) -> int:
    from .generation import GenerationError, generate, make_protocol

    protocol = make_protocol(args.protocol, seed=args.seed, shapes=args.shapes, n_per_position=args.n_per_position)
    out = args.out or f"data/{args.protocol}"
    _output_folder(out, "--out")
    if args.scheduler is not None:
        _say(f"connecting to the dask scheduler at {args.scheduler} (waiting up to {args.connect_timeout:g} s; "
             f"--connect-timeout)")
    try:
        summary = generate(protocol, out, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet,
                           resolution=args.resolution, connect_timeout=args.connect_timeout)
    except GenerationError as exc:
        print(f"sqgrasp generate: error: {exc}", file=sys.stderr)
        return 1
    except (OSError, ImportError) as exc:
        print(f"sqgrasp generate: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sqgrasp generate: interrupted; finished chunks are kept in {out}, rerun to resume", file=sys.stderr)
        return 130
    print(summary)
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    import time

    from .learn import GraspQualityModel, format_metrics, read_grasp_table, save_model, train_model

    if args.selection == "threshold" and args.threshold is None:
        raise ValueError("--selection threshold needs --threshold Q (the lowest quality kept)")
    if args.threshold is not None and args.selection != "threshold":
        raise ValueError(f"--threshold is only used with --selection threshold, got --selection {args.selection}")
    out = _output_file(args.out, "--out")
    if args.learner == "svr":
        if args.learner_param:
            raise ValueError("--learner-param is for the other learners: the SVR takes --epsilon, --gamma, --C, --scale")
        model = GraspQualityModel(epsilon=args.epsilon, gamma=args.gamma, C=args.C, scale_features=args.scale)
    else:
        from .learn import make_learner

        if (args.epsilon, args.gamma, args.C, args.scale) != (0.02, 0.1, 600.0, False):
            raise ValueError(f"--epsilon, --gamma, --C and --scale set the SVR: with --learner {args.learner} "
                             f"pass its parameters as --learner-param NAME=VALUE")
        model = make_learner(args.learner, **_learner_params(args.learner_param))
    t0 = time.perf_counter()
    _say(f"reading {args.data} ...")
    try:
        X, y, digest = read_grasp_table(args.data)
    except FileNotFoundError as exc:
        raise ValueError(str(exc)) from None
    _say(f"read {len(y):,} grasps in {time.perf_counter() - t0:.1f} s; selecting ({args.selection}) and fitting "
         f"the {'SVR' if args.learner == 'svr' else args.learner} ...")
    t1 = time.perf_counter()
    result = train_model(X, y, selection=args.selection, seed=args.seed, n_best=args.n_best, n_test=args.n_test,
                         test_fraction=args.test_fraction, threshold=args.threshold, model=model, dataset_id=digest,
                         allow_duplicates=args.allow_duplicates)
    _say(f"fitted on {len(result.selection.train):,} grasps in {time.perf_counter() - t1:.1f} s")
    path = save_model(result.model, out)
    print(f"data: {args.data} ({len(y)} grasps, {digest[:19]}...)")
    print(format_metrics(result))
    print(f"model: {path}")
    return 0


def _learner_params(items: Sequence[str] | None) -> dict[str, Any]:
    """--learner-param NAME=VALUE pairs as a dict, each VALUE read as JSON (a number, true, [64, 64], ...)
    or else kept as a string."""
    import json

    params: dict[str, Any] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--learner-param {item!r} is not NAME=VALUE")
        try:
            v = json.loads(value)
        except ValueError:
            v = value
        params[name] = tuple(v) if isinstance(v, list) else v
    return params


def _cmd_plan(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from .learn import load_model
    from .planner import plan_and_test, plan_grasps

    if args.mesh is not None or args.cloud is not None:
        return _cmd_plan_object(args)
    if args.model is None or args.e1 is None or args.e2 is None:
        raise ValueError("plan needs MODEL --e1 E1 --e2 E2 (a shape for a trained model), or --mesh FILE or "
                         "--cloud FILE (any object)")
    try:
        model = load_model(args.model)  # its header is checked before the pickle is read
    except FileNotFoundError as exc:
        raise ValueError(str(exc)) from None
    rows = []
    if args.simulate:
        try:
            res = plan_and_test(model, args.e1, args.e2, candidates=args.candidates)
        except ImportError as exc:
            raise ValueError(f"--simulate: {exc}") from None
        chosen = res.grasp
        for c in res.candidates:
            rows.append((c.grasp, c.simulated_quality, c.status))
    else:
        grasps = plan_grasps(model, args.e1, args.e2, args.candidates)
        chosen = grasps[0]
        rows = [(g, None, None) for g in grasps]
    out = []
    for g, sim, status in rows:
        out.append({"eta_deg": float(np.degrees(g.eta)), "omega_deg": float(np.degrees(g.omega)),
                    "roll_deg": float(np.degrees(g.roll)), "spread_deg": float(np.degrees(g.spread)), "point_mm": g.point.tolist(), "normal": g.normal.tolist(),
                    "predicted_quality": g.predicted_quality, "simulated_quality": sim,
                    "status": None if status is None else str(status), "iterations": g.iterations,
                    "chosen": g is chosen})
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"shape e1={args.e1:g} e2={args.e2:g}: {len(out)} candidate(s)")
    print(f"{'eta':>7} {'omega':>7} {'roll':>7} {'spread':>7} (deg) {'predicted':>10} {'simulated':>10}  point (mm)")
    for r in out:
        sim = "-" if r["simulated_quality"] is None else f"{r['simulated_quality']:.4f}"
        p = ", ".join(f"{v:.1f}" for v in r["point_mm"])
        print(f"{r['eta_deg']:7.1f} {r['omega_deg']:7.1f} {r['roll_deg']:7.1f} {r['spread_deg']:7.1f}       "
              f"{r['predicted_quality']:10.4f} {sim:>10}  ({p}){'  <- chosen' if r['chosen'] else ''}")
    return 0


def _cmd_plan_object(args: argparse.Namespace) -> int:
    """`sqgrasp plan --mesh FILE | --cloud FILE`: sqgrasp.plan on any object, the grasp printed (and drawn)."""
    import json
    import math
    import warnings

    import numpy as np

    from .planning import plan

    if args.mesh is not None and args.cloud is not None:
        raise ValueError("give one of --mesh FILE and --cloud FILE, not both")
    if args.e1 is not None or args.e2 is not None:
        raise ValueError("--e1/--e2 name a shape for a model; with --mesh or --cloud the object is the shape")
    if args.png:
        _output_file(args.png, "--png")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if args.mesh is not None:
            from .loading import load_mesh

            obj = load_mesh(args.mesh, units=args.units)
        else:
            from .points import load_points

            obj = load_points(args.cloud, units=args.units or "mm")
        model = None
        if args.model is not None:
            from .learn import load_model

            try:
                model = load_model(args.model)
            except FileNotFoundError as exc:
                raise ValueError(str(exc)) from None
        g = plan(obj, strategy=args.strategy, budget=args.budget, seed=args.seed, model=model)
    for w in caught:
        print(f"sqgrasp plan: warning: {w.message}", file=sys.stderr)
    info = {"object": str(args.mesh or args.cloud), "strategy": g.strategy, "simulations": g.simulations,
            "simulated_quality": g.simulated_quality, "predicted_quality": g.predicted_quality, "status": g.status,
            "point_mm": g.point.round(3).tolist(), "normal": g.normal.round(6).tolist(),
            "roll_deg": round(math.degrees(g.roll), 3), "spread_deg": round(math.degrees(g.spread), 3),
            "links_in_contact": list(g.result.links_in_contact), "time_s": round(g.timings["total_s"], 3),
            "fit": None if g.fit is None else {"e1": g.fit.shape.e1, "e2": g.fit.shape.e2,
                                               "semi_axes_mm": np.round(g.fit.shape.semi_axes, 2).tolist(),
                                               "residual_mm": g.fit.residual}}
    if args.png:
        from .viz import render_grasp

        render_grasp(g.result, args.png, title=f"{g.strategy}, {g.simulations} simulations: epsilon "
                                               f"{g.simulated_quality:.3f}")
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    if g.fit is not None:
        f = info["fit"]
        print(f"fitted superquadric: e1 {f['e1']:.3f} e2 {f['e2']:.3f} semi-axes {f['semi_axes_mm']} mm "
              f"(residual {f['residual_mm']:.2f} mm)")
    pred = "" if g.predicted_quality is None else f", predicted {g.predicted_quality:.4f}"
    print(f"{info['object']}: {g.strategy}, {g.simulations} simulations, {info['time_s']} s: epsilon "
          f"{g.simulated_quality:.4f}{pred} ({g.status}; {', '.join(info['links_in_contact'])})")
    print(f"  point {info['point_mm']} mm, normal {info['normal']}, roll {info['roll_deg']:.1f} deg, "
          f"spread {info['spread_deg']:.1f} deg")
    if args.png:
        print(f"wrote {args.png}")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .report import table_rows
    from .reproduce import reproduce

    _output_folder(args.out, "--out")
    results = reproduce(args.out, quick=args.quick, workers=args.workers, seed=args.seed, splits=args.splits,
                        graspit=not args.no_graspit, progress=not args.quiet)
    rows = table_rows(results)
    w = max(len(r[0]) for r in rows)
    print(f"\n{'':{w}}  {'sqgrasp':<40}  paper")
    for a, b, c in rows:
        print(f"{a:{w}}  {b:<40}  {c}")
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    import json
    import math

    if args.source is not None:
        return _show_source(args)
    if args.shape is None:
        raise ValueError("give a SOURCE (dataset folder, report, model or fit file) or --shape E1 E2 for one grasp")
    from .hand import barrett_hand
    from .shapes import Superquadric
    from .tester import GraspTester
    from .viz import export_scene, render_grasp

    e1, e2 = args.shape
    if not -90.0 <= args.eta <= 90.0:
        raise ValueError(f"--eta {args.eta:g} is outside the latitude range: allowed -90 to 90 (deg)")
    if not 0.0 <= args.spread <= 180.0:
        raise ValueError(f"--spread {args.spread:g} is outside the spread range: allowed 0 to 180 (deg)")
    for flag, v in (("--width", args.width), ("--height", args.height)):
        if not 16 <= v <= 8192:
            raise ValueError(f"{flag} {v} is not a picture size: allowed 16 to 8192 (pixels)")
    args.out = args.out or "grasp.png"
    _output_file(args.out, "--out")
    if args.scene:
        _output_file(args.scene, "--scene")
    if args.html:
        _output_file(args.html, "--html")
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
        from .scene import scene_spec, write_page

        info["html"] = str(_show_page(args, write_page, {title: scene_spec(r, title=title)}))
    print(json.dumps(info, indent=1))
    return 0


def _show_source(args: argparse.Namespace) -> int:
    """`sqgrasp show SOURCE`: a dataset row, a report's planned grasps, a model's plans or a fit file, as a
    page (and, for one grasp or a fit, a picture with --out)."""
    import json

    from . import viewer
    from .scene import write_page

    kind = viewer.source_kind(args.source)
    src = Path(args.source).resolve()
    html_out = args.html or f"{(src.stem if src.is_file() else src.name) or 'sqgrasp'}_{kind}.html"
    _output_file(html_out, "--html")
    args.html = html_out
    if args.out:
        _output_file(args.out, "--out")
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
        from .viz import render_fit, render_grasp

        render = render_fit if kind == "fit" else render_grasp
        info["picture"] = str(render(shown.result, args.out, width=args.width, height=args.height,
                                     title=next(iter(shown.scenes))))
    print(json.dumps(info, indent=1))
    return 0


def _show_page(args: argparse.Namespace, write_page: Any, scenes: dict[str, Any]) -> Path:
    """Write the page of `scenes` to --html (plotly.js inline: it opens offline) and open it when --open."""
    path = write_page(args.html, scenes, title="sqgrasp show")
    _say(f"wrote {path}")
    if args.open:
        import webbrowser

        if not webbrowser.open(path.resolve().as_uri()):
            _say("no web browser to open it with here; open the file above")
    return path


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, Command]]:
    """The argument parser and the function behind each subcommand."""
    parser = argparse.ArgumentParser(prog="sqgrasp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    commands: dict[str, Command] = {}

    p = sub.add_parser("shapes", help="print the sizes of the paper's nine training meshes (and write them with --out)")
    p.add_argument("--out", default=None, help="also write the meshes (.off) into this folder (made if missing)")
    p.add_argument("--resolution", type=int, default=25, help="grid resolution (default 25, the paper's)")
    commands["shapes"] = _cmd_shapes

    p = sub.add_parser("generate", help="test a sampling protocol's grasps into a resumable Parquet dataset")
    p.add_argument("--protocol", choices=("paper", "fig3", "noise"), default="paper",
                   help="paper: 16 positions x 100 grasps on the nine training shapes (14,400); fig3: the 16 x 9 "
                        "grid x 25 on the sphere and the rounded diamond; noise: 160 grasps on the sphere")
    p.add_argument("--out", default=None, help="dataset folder (default data/<protocol>); rerun to resume")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: every core; 0: "
                                                              "this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDR", help="run on a dask.distributed cluster at "
                                                                      "tcp://HOST:PORT instead")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the --scheduler (default 10)")
    p.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    p.add_argument("--resolution", type=int, default=25, help="mesh grid resolution (default 25, the paper's)")
    p.add_argument("--shapes", type=_shape_arg, nargs="+", default=None, metavar="E1,E2",
                   help="other shapes than the protocol's (e.g. --shapes 1,1 0.3,1.7)")
    p.add_argument("--n-per-position", type=int, default=None, metavar="N",
                   help="random (roll, spread) pairs per position (default: the protocol's)")
    p.add_argument("--quiet", action="store_true", help="no progress bar (the summary is still printed)")
    commands["generate"] = _cmd_generate

    p = sub.add_parser("reproduce", help="run the paper's whole pipeline and write a report (index.html, figures, "
                       "results.json); finished work is reused on a rerun")
    p.add_argument("--out", default="report", help="report folder (default: report)")
    p.add_argument("--quick", action="store_true", help="a reduced configuration in well under a minute")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: every core)")
    p.add_argument("--seed", type=int, default=0, help="sampling and selection seed (default 0)")
    p.add_argument("--splits", type=int, default=5,
                   help="random 135/15 train/test splits whose test error spread is reported (default 5)")
    p.add_argument("--no-graspit", action="store_true",
                   help="leave out the comparison with GraspIt!'s own results on its 360 reference grasps")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    commands["reproduce"] = _cmd_reproduce

    p = sub.add_parser("show", help="test one grasp on a superquadric and write its picture and numbers; or show a "
                       "dataset row, a report's planned grasps, a model's plans or a superquadric fit as an "
                       "interactive page")
    p.add_argument("source", nargs="?", default=None, metavar="SOURCE",
                   help="a dataset folder (shows --row), a report folder or its results.json (its planned grasps), "
                        "a model file (plans for --shape) or a fit file from `sqgrasp fit` (the cloud and the fitted "
                        "surfaces; --out draws them too); without it, the grasp given by --shape and the angles")
    p.add_argument("--shape", type=float, nargs=2, default=None, metavar=("E1", "E2"),
                   help="the superquadric's exponents, 0 < E1, E2 <= 2 (e.g. --shape 1 0.3)")
    p.add_argument("--eta", type=float, default=0.0, help="latitude, deg (default 0)")
    p.add_argument("--omega", type=float, default=0.0, help="longitude, deg (default 0)")
    p.add_argument("--roll", type=float, default=0.0, help="roll about the approach, deg (default 0)")
    p.add_argument("--spread", type=float, default=60.0, help="finger spread, deg (default 60)")
    p.add_argument("--material", default="metal", help="object material (default metal)")
    p.add_argument("--resolution", type=int, default=25, help="mesh resolution (default 25)")
    p.add_argument("--out", default=None, help="picture to write (default grasp.png without SOURCE, none with "
                                               "one: a dataset row or a fit; folders are made)")
    p.add_argument("--scene", default=None, help="also export the scene (.glb or .ply)")
    p.add_argument("--html", default=None, help="write the interactive 3-D page here (plotly.js inline, opens "
                                                "offline; default with SOURCE: <name>_<kind>.html)")
    p.add_argument("--open", action="store_true", help="open the page in a web browser, when there is one")
    p.add_argument("--row", type=int, default=None, help="with a dataset: the row to show (default: the best "
                                                         "quality)")
    p.add_argument("--candidates", type=int, default=5, help="with a model: planned maxima to show (default 5)")
    p.add_argument("--width", type=int, default=640, help="picture width, pixels (default 640)")
    p.add_argument("--height", type=int, default=480, help="picture height, pixels (default 480)")
    commands["show"] = _cmd_show

    p = sub.add_parser("train", help="train the grasp quality SVR on a Parquet grasp table and save it")
    p.add_argument("--data", required=True, help="a dataset folder written by `sqgrasp generate` (read through its "
                   "manifest: an unfinished or mixed one is refused), a Parquet file, or a folder of Parquet files "
                   "(columns e1, e2, eta, omega, roll, spread, quality; optional features f0..f8)")
    p.add_argument("--out", default="model.joblib", help="model file to write (default: model.joblib; folders are "
                                                         "made)")
    p.add_argument("--selection", choices=("paper", "all", "threshold"), default="paper",
                   help="paper: best --n-best per shape, --n-test of them for testing (default)")
    p.add_argument("--n-best", type=int, default=150, help="grasps kept per shape (default 150)")
    p.add_argument("--n-test", type=int, default=15, help="of those, test grasps per shape (default 15)")
    p.add_argument("--test-fraction", type=float, default=0.1, help="test share for --selection all/threshold")
    p.add_argument("--threshold", type=float, default=None, help="quality threshold for --selection threshold")
    p.add_argument("--seed", type=int, default=0, help="selection seed (default 0)")
    p.add_argument("--epsilon", type=float, default=0.02, help="SVR epsilon (default 0.02)")
    p.add_argument("--gamma", type=float, default=0.1, help="RBF gamma, the paper's sigma (default 0.1)")
    p.add_argument("--C", type=float, default=600.0, help="SVR C (default 600)")
    p.add_argument("--scale", action="store_true", help="standardise features (the paper did not)")
    p.add_argument("--learner", default="svr",
                   help="svr (the paper's, default), gp, gbt, mlp or two_stage (see sqgrasp.learn.learners())")
    p.add_argument("--learner-param", action="append", metavar="NAME=VALUE",
                   help="a parameter of a --learner other than svr, VALUE as JSON (repeatable), e.g. max_iter=200")
    p.add_argument("--allow-duplicates", action="store_true",
                   help="accept test grasps that repeat training grasps (refused by default: the test error "
                        "would not measure generalisation)")
    commands["train"] = _cmd_train

    p = sub.add_parser("plan", help="plan a grasp: for a shape with a trained model (MODEL --e1 --e2), or the best "
                                    "grasp of any object for a budget of simulations (--mesh FILE or --cloud FILE)")
    p.add_argument("model", nargs="?", default=None,
                   help="model file written by `sqgrasp train` (a pickle: load only files you trust; its header is "
                        "checked before it is read); with --mesh/--cloud optional (default: the shipped prior, the GP "
                        "on the paper's data)")
    p.add_argument("--e1", type=float, default=None, help="shape exponent e1, 0 < e1 <= 2 (with MODEL)")
    p.add_argument("--e2", type=float, default=None, help="shape exponent e2, 0 < e2 <= 2 (with MODEL)")
    p.add_argument("--mesh", default=None, help="plan on this object: a mesh file, URDF or SDF (sqgrasp.plan)")
    p.add_argument("--cloud", default=None, help="plan on this point cloud (PLY, PCD, XYZ, NPY): a superquadric is "
                                                 "fitted and grasped")
    p.add_argument("--units", choices=("mm", "cm", "m"), default=None,
                   help="the object's length unit (default: m for URDF/SDF, mm otherwise)")
    p.add_argument("--budget", type=int, default=200, help="simulations to spend (default 200)")
    p.add_argument("--strategy", default="learned+search",
                   help="random, search, learned or learned+search (default)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--png", default=None, help="write a picture of the planned grasp here")
    p.add_argument("--candidates", type=int, default=5,
                   help="distinct local maxima to keep (default 5; the paper's single ascent is always one of them; "
                        "1 gives the paper's plan alone)")
    p.add_argument("--simulate", action="store_true", help="re-simulate the candidates with the grasp tester")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    commands["plan"] = _cmd_plan

    p = sub.add_parser("test", help="test random grasps on your own object (a mesh file, URDF or SDF) and print "
                                    "what the mesh is, the status counts and the best grasps")
    p.add_argument("object", help="a mesh file (OBJ, STL, PLY, OFF, GLB, ...), or a URDF/SDF object's collision geometry")
    p.add_argument("--units", choices=("mm", "cm", "m"), default=None,
                   help="the file's length unit (default: m for URDF/SDF, mm otherwise); a warning says when the "
                        "object's size suggests other units")
    p.add_argument("--scale", type=float, default=None, help="multiply the coordinates first (default 1)")
    p.add_argument("--repair", action="store_true", help="close small holes and fix winding (trimesh) first")
    p.add_argument("--grasps", type=int, default=200, help="random grasps on the surface (default 200)")
    p.add_argument("--seed", type=int, default=0, help="seed of the grasps (default 0)")
    p.add_argument("--material", default="metal", help="the object's material (default metal)")
    p.add_argument("--out", default=None, help="write every grasp as CSV (point, normal, roll, spread, status, quality)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    commands["test"] = _cmd_test

    p = sub.add_parser("fit", help="fit a superquadric (or several) to a point cloud or a mesh's surface and write "
                                   "a fit file (sqgrasp show FIT draws it)")
    p.add_argument("file", help="a point cloud (PLY without faces, PCD, XYZ, TXT, CSV, PTS, NPY, NPZ) or a mesh "
                                "(OBJ, STL, PLY with faces, OFF, GLB, ..., URDF, SDF: points sampled on its surface)")
    p.add_argument("--units", choices=("mm", "cm", "m"), default=None,
                   help="the file's length unit (default: m for URDF/SDF, mm otherwise); the fit is in mm")
    p.add_argument("--max-parts", type=int, default=1, metavar="K",
                   help="fit up to K superquadrics (default 1: one superquadric)")
    p.add_argument("--outlier-ratio", type=float, default=0.1,
                   help="prior share of outliers, 0 <= R < 1 (default 0.1; 0: plain least squares)")
    p.add_argument("--seed", type=int, default=0, help="seed of the fit, of a mesh's surface points and of the "
                                                       "points the file keeps (default 0)")
    p.add_argument("--points", type=int, default=5000, help="points sampled on a mesh's surface (default 5,000)")
    p.add_argument("--out", default="fit.json", help="fit file to write (default fit.json; folders are made)")
    p.add_argument("--png", default=None, help="also draw the cloud and the fitted surfaces to this PNG")
    commands["fit"] = _cmd_fit
    return parser, commands


def _cmd_test(args: argparse.Namespace) -> int:
    import json
    import math
    import warnings

    import numpy as np

    from .hand import barrett_hand
    from .loading import load_mesh
    from .tester import STATUS_NAMES, GraspTester

    if not 1 <= args.grasps <= 10**7:
        raise ValueError(f"--grasps {args.grasps} is out of range: allowed 1 to 10,000,000")
    if args.out:
        _output_file(args.out, "--out")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obj = load_mesh(args.object, units=args.units, scale=args.scale, repair=args.repair)
        tester = GraspTester(barrett_hand(), obj, object_material=args.material)
    for w in caught:
        print(f"sqgrasp test: warning: {w.message}", file=sys.stderr)
    points, normals = obj.sample_surface(args.grasps, seed=args.seed)
    rng = np.random.default_rng(args.seed + 1)
    rolls, spreads = rng.uniform(0.0, 2.0 * math.pi, args.grasps), rng.uniform(0.0, math.pi / 2, args.grasps)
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
             "roll_deg": round(math.degrees(rolls[i]), 3), "spread_deg": round(math.degrees(spreads[i]), 3)} for i in best]}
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
        print(f"  best {k}: epsilon {b['quality']:.3f} at {b['point']} roll {b['roll_deg']:.1f} spread {b['spread_deg']:.1f} deg")
    if args.out:
        print(f"wrote {args.out}")
    return 0


def _cmd_fit(args: argparse.Namespace) -> int:
    """`sqgrasp fit FILE`: superquadrics fitted to a point cloud or a mesh's surface, saved as a fit file;
    the summary (read back from the file written) on stdout as JSON."""
    import json
    import time
    import warnings

    from . import fit as fitting
    from .fit_io import load_fit, read_points, save_fit
    from .viewer import fit_summary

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
    out = _output_file(args.out, "--out")
    png = _output_file(args.png, "--png") if args.png else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        kind, units, points = read_points(args.file, units=args.units, mesh_points=args.points, seed=args.seed)
    for w in caught:
        print(f"sqgrasp fit: warning: {w.message}", file=sys.stderr)
    _say(f"fitting {'a superquadric' if args.max_parts == 1 else f'up to {args.max_parts} superquadrics'} to "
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
        from .viz import render_fit

        n = len(rec.parts)
        info["png"] = str(render_fit(rec, png, title=f"{Path(args.file).name}: {n} superquadric{'s' if n > 1 else ''}, "
                                                      f"{rec.points:,} points, {rec.outliers:,} outliers"))
    print(json.dumps(info, indent=1))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `sqgrasp` console script."""
    parser, commands = build_parser()
    args = parser.parse_args(argv)
    previous = _sigterm_as_interrupt()
    try:
        return commands[args.command](args)
    except (ValueError, TypeError, ConnectionError) as exc:
        print(f"sqgrasp {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file system error the up-front checks could not foresee (disk full, say)
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"sqgrasp {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sqgrasp {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _sigterm_as_interrupt() -> Any:
    """SIGTERM raises KeyboardInterrupt, as Ctrl-C does, so worker pools are shut down and their
    semaphores released on the way out. Returns the previous handler (None off the main thread)."""

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave signals alone
        return None


if __name__ == "__main__":
    sys.exit(main())
