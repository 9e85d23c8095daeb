"""The `sqgrasp` command line: one subcommand per job (reproduce, shapes, generate, train, plan, show)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable, Sequence

Command = Callable[[argparse.Namespace], int]


def _cmd_shapes(args: argparse.Namespace) -> int:
    from .shapes import Superquadric, paper_training_set

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"{'shape':>14} {'vertices':>9} {'faces':>6} {'volume (cm^3)':>14} {'max radius (mm)':>16}")
    for e1, e2 in paper_training_set():
        mesh = Superquadric(e1, e2).mesh(args.resolution)
        path = mesh.save(out / f"se_e1_{e1:.1f}_e2_{e2:.1f}.off")
        print(f"({e1:.1f}, {e2:.1f}) {len(mesh.vertices):>14} {len(mesh.faces):>6} "
              f"{mesh.volume / 1000:>14.1f} {mesh.max_radius():>16.2f}   {path}")
    return 0


def _shape_arg(text: str) -> tuple[float, float]:
    try:
        e1, e2 = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a shape: allowed E1,E2 (e.g. 1.0,0.3)") from None
    return e1, e2


def _cmd_generate(args: argparse.Namespace) -> int:
    from .generate import GenerationError, generate, make_protocol

    protocol = make_protocol(args.protocol, seed=args.seed, shapes=args.shapes, n_per_position=args.n_per_position)
    out = args.out or f"data/{args.protocol}"
    try:
        summary = generate(protocol, out, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet,
                           resolution=args.resolution)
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
    from .learn import GraspQualityModel, format_metrics, read_grasp_table, save_model, train_model

    try:
        X, y, digest = read_grasp_table(args.data)
    except FileNotFoundError as exc:
        raise ValueError(str(exc)) from None
    model = GraspQualityModel(epsilon=args.epsilon, gamma=args.gamma, C=args.C, scale_features=args.scale)
    result = train_model(X, y, selection=args.selection, seed=args.seed, n_best=args.n_best, n_test=args.n_test,
                         test_fraction=args.test_fraction, threshold=args.threshold, model=model, dataset_id=digest)
    path = save_model(result.model, args.out)
    print(f"data: {args.data} ({len(y)} grasps, {digest[:19]}...)")
    print(format_metrics(result))
    print(f"model: {path}")
    return 0


def _cmd_plan(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from .learn import load_model
    from .plan import plan_and_test, plan_grasps

    try:
        model = load_model(args.model)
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


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce, table_rows

    results = reproduce(args.out, quick=args.quick, workers=args.workers, seed=args.seed, progress=not args.quiet)
    rows = table_rows(results)
    w = max(len(r[0]) for r in rows)
    print(f"\n{'':{w}}  {'sqgrasp':<40}  paper")
    for a, b, c in rows:
        print(f"{a:{w}}  {b:<40}  {c}")
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    import json
    import math

    from .hand import barrett_hand
    from .shapes import Superquadric
    from .tester import GraspTester
    from .viz import export_scene, render_grasp

    e1, e2 = args.shape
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
    print(json.dumps({"status": r.status, "quality": r.quality, "volume": r.volume,
                      "links_in_contact": list(r.links_in_contact), "num_contacts": r.num_contacts,
                      "dofs_deg": [round(math.degrees(d), 3) for d in r.dofs], "picture": str(out),
                      "scene": args.scene}, indent=1))
    return 0


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, Command]]:
    """The argument parser and the function behind each subcommand."""
    parser = argparse.ArgumentParser(prog="sqgrasp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    commands: dict[str, Command] = {}

    p = sub.add_parser("shapes", help="write the paper's nine training meshes and print their sizes")
    p.add_argument("--out", default="report/meshes", help="output folder (default: report/meshes)")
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
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    commands["reproduce"] = _cmd_reproduce

    p = sub.add_parser("show", help="test one grasp on a superquadric and write its picture and numbers")
    p.add_argument("--shape", type=float, nargs=2, required=True, metavar=("E1", "E2"))
    p.add_argument("--eta", type=float, default=0.0, help="latitude, deg (default 0)")
    p.add_argument("--omega", type=float, default=0.0, help="longitude, deg (default 0)")
    p.add_argument("--roll", type=float, default=0.0, help="roll about the approach, deg (default 0)")
    p.add_argument("--spread", type=float, default=60.0, help="finger spread, deg (default 60)")
    p.add_argument("--material", default="metal", help="object material (default metal)")
    p.add_argument("--resolution", type=int, default=25, help="mesh resolution (default 25)")
    p.add_argument("--out", default="grasp.png", help="picture to write (default grasp.png)")
    p.add_argument("--scene", default=None, help="also export the scene (.glb or .ply)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    commands["show"] = _cmd_show

    p = sub.add_parser("train", help="train the grasp quality SVR on a Parquet grasp table and save it")
    p.add_argument("--data", required=True, help="a Parquet file or a folder of them (columns e1, e2, eta, omega, "
                   "roll, spread, quality; optional features f0..f8)")
    p.add_argument("--out", default="model.joblib", help="model file to write (default: model.joblib)")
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
    commands["train"] = _cmd_train

    p = sub.add_parser("plan", help="plan a grasp for a shape with a trained model")
    p.add_argument("model", help="model file written by `sqgrasp train`")
    p.add_argument("--e1", type=float, required=True, help="shape exponent e1, 0 < e1 <= 2")
    p.add_argument("--e2", type=float, required=True, help="shape exponent e2, 0 < e2 <= 2")
    p.add_argument("--candidates", type=int, default=1, help="distinct local maxima to keep (default 1, the paper)")
    p.add_argument("--simulate", action="store_true", help="re-simulate the candidates with the grasp tester")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    commands["plan"] = _cmd_plan
    return parser, commands


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `sqgrasp` console script."""
    parser, commands = build_parser()
    args = parser.parse_args(argv)
    try:
        return commands[args.command](args)
    except (ValueError, TypeError) as exc:
        print(f"sqgrasp {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
