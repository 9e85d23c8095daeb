"""The paper's commands: `shapes`, `generate`, `train` and `reproduce`."""

from __future__ import annotations

import argparse
import sys
from typing import Any
from collections.abc import Sequence

from ._paths import output_file, output_folder, say


def cmd_shapes(args: argparse.Namespace) -> int:
    """`sqgrasp shapes`: the nine training meshes' sizes (written with --out)."""
    from ..shapes import Superquadric, paper_training_set

    out = None if args.out is None else output_folder(args.out, "--out")
    print(f"{'shape':>14} {'vertices':>9} {'faces':>6} {'volume (cm^3)':>14} {'max radius (mm)':>16}")
    for e1, e2 in paper_training_set():
        mesh = Superquadric(e1, e2).mesh(args.resolution)
        path = "" if out is None else f"   {mesh.save(out / f'se_e1_{e1:.1f}_e2_{e2:.1f}.off')}"
        print(f"({e1:.1f}, {e2:.1f}) {len(mesh.vertices):>14} {len(mesh.faces):>6} "
              f"{mesh.volume / 1000:>14.1f} {mesh.max_radius():>16.2f}{path}")
    return 0


def shape_arg(text: str) -> tuple[float, float]:
    """E1,E2 on the command line as a pair of floats."""
    try:
        e1, e2 = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a shape: allowed E1,E2 (e.g. 1.0,0.3)") from None
    return e1, e2


def cmd_generate(args: argparse.Namespace) -> int:
    """`sqgrasp generate`: a protocol's grasps tested into a resumable dataset (exit 1 when chunks failed)."""
    from ..generation import GenerationError, generate, make_protocol

    if args.validate is not None:
        from ..dynamics import PROTOCOLS

        if args.validate not in PROTOCOLS:
            raise ValueError(f"--validate {args.validate!r} is not a protocol: allowed {', '.join(PROTOCOLS)}")
    protocol = make_protocol(args.protocol, seed=args.seed, shapes=args.shapes, n_per_position=args.n_per_position)
    out = args.out or f"data/{args.protocol}"
    output_folder(out, "--out")
    if args.scheduler is not None:
        say(f"connecting to the dask scheduler at {args.scheduler} (waiting up to {args.connect_timeout:g} s; "
             f"--connect-timeout)")
    try:
        summary = generate(protocol, out, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet,
                           resolution=args.resolution, connect_timeout=args.connect_timeout, validate=args.validate,
                           hand=args.hand)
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
    if args.validate is not None:
        from ..dataset import load_dataset

        outcome = load_dataset(out, columns=["dyn_outcome"], verify=False).column("dyn_outcome").to_pylist()
        ran = [o for o in outcome if o != "not_run"]
        print(f"dynamic validation ({args.validate}): held {ran.count('held'):,} of {len(ran):,} validated (ok) grasps")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    """`sqgrasp train`: a quality model trained on a grasp table and saved, its metrics printed."""
    import time

    from ..learn import GraspQualityModel, format_metrics, read_grasp_table, save_model, train_model

    if args.selection == "threshold" and args.threshold is None:
        raise ValueError("--selection threshold needs --threshold Q (the lowest quality kept)")
    if args.threshold is not None and args.selection != "threshold":
        raise ValueError(f"--threshold is only used with --selection threshold, got --selection {args.selection}")
    out = output_file(args.out, "--out")
    if args.learner == "svr":
        if args.learner_param:
            raise ValueError("--learner-param is for the other learners: the SVR takes --epsilon, --gamma, --C, --scale")
        model = GraspQualityModel(epsilon=args.epsilon, gamma=args.gamma, C=args.C, scale_features=args.scale)
    else:
        from ..learn import make_learner

        if (args.epsilon, args.gamma, args.C, args.scale) != (0.02, 0.1, 600.0, False):
            raise ValueError(f"--epsilon, --gamma, --C and --scale set the SVR: with --learner {args.learner} "
                             f"pass its parameters as --learner-param NAME=VALUE")
        model = make_learner(args.learner, **_learner_params(args.learner_param))
    t0 = time.perf_counter()
    say(f"reading {args.data} ...")
    try:
        X, y, digest = read_grasp_table(args.data)
    except FileNotFoundError as exc:
        raise ValueError(str(exc)) from None
    say(f"read {len(y):,} grasps in {time.perf_counter() - t0:.1f} s; selecting ({args.selection}) and fitting "
         f"the {'SVR' if args.learner == 'svr' else args.learner} ...")
    t1 = time.perf_counter()
    result = train_model(X, y, selection=args.selection, seed=args.seed, n_best=args.n_best, n_test=args.n_test,
                         test_fraction=args.test_fraction, threshold=args.threshold, model=model, dataset_id=digest,
                         allow_duplicates=args.allow_duplicates)
    say(f"fitted on {len(result.selection.train):,} grasps in {time.perf_counter() - t1:.1f} s")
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


def cmd_reproduce(args: argparse.Namespace) -> int:
    """`sqgrasp reproduce`: the paper's pipeline into a report folder, its table printed."""
    from ..report import table_rows
    from ..reproduce import reproduce

    output_folder(args.out, "--out")
    results = reproduce(args.out, quick=args.quick, workers=args.workers, seed=args.seed, splits=args.splits,
                        graspit=not args.no_graspit, progress=not args.quiet)
    rows = table_rows(results)
    w = max(len(r[0]) for r in rows)
    print(f"\n{'':{w}}  {'sqgrasp':<40}  paper")
    for a, b, c in rows:
        print(f"{a:{w}}  {b:<40}  {c}")
    return 0
