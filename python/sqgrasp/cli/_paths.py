"""What every command shares: output paths checked (and their folders made) before any work starts, and
progress lines on stderr."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path


def output_file(path: str, flag: str) -> Path:
    """`path` as a file this process can write: its missing folders are made, and a folder, a parent
    that is a file, or an unwritable place is refused now rather than after the work."""
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{flag} {path!r} is a folder: allowed a file path")
    output_folder(str(p.parent), flag, of=path)  # a bare name's parent is "."
    if p.exists() and not os.access(p, os.W_OK):
        raise ValueError(f"{flag} {path!r} cannot be written: permission denied")
    return p


def output_folder(path: str, flag: str, of: str | None = None) -> Path:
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


def say(text: str) -> None:
    """A progress line on stderr (stdout keeps the results)."""
    print(text, file=sys.stderr, flush=True)

