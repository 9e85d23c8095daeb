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

    p = sub.add_parser("reproduce", help="run the paper's pipeline and write a report")
    p.add_argument("--out", default="report", help="report folder (default: report)")
    p.add_argument("--resolution", type=int, default=25, help=argparse.SUPPRESS)
    commands["reproduce"] = lambda a: _cmd_shapes(argparse.Namespace(out=str(Path(a.out) / "meshes"),
                                                                      resolution=a.resolution))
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
