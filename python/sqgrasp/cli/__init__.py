"""The `sqgrasp` command line: one subcommand per job (reproduce, shapes, generate, train, plan, show, test, fit,
validate).

Every error is one line on stderr (`sqgrasp COMMAND: error: ...`) and exit status 2 (1 when some
dataset chunks failed, 130 when interrupted by Ctrl-C or SIGTERM). Output paths are checked, and their
missing folders created, before any work starts.
"""

from __future__ import annotations

import signal
import sys
from typing import Any
from collections.abc import Sequence

from .parser import Command, build_parser

__all__ = ["Command", "build_parser", "main"]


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
