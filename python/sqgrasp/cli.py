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


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, Command]]:
    """The argument parser and the function behind each subcommand."""
    parser = argparse.ArgumentParser(prog="sqgrasp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    commands: dict[str, Command] = {}

    p = sub.add_parser("shapes", help="write the paper's nine training meshes and print their sizes")
    p.add_argument("--out", default="report/meshes", help="output folder (default: report/meshes)")
    p.add_argument("--resolution", type=int, default=25, help="grid resolution (default 25, the paper's)")
    commands["shapes"] = _cmd_shapes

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
