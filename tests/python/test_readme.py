"""The README's Python examples run as written: each ```python block is saved as a script and run in
one fresh folder, in order (the dataset example writes data/paper, which later blocks may read)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_the_readme_has_python_examples() -> None:
    assert len(BLOCKS) >= 4


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("readme")


@pytest.mark.parametrize("k", range(len(BLOCKS)))
def test_readme_example_runs(k: int, folder: Path) -> None:
    script = folder / f"example_{k}.py"
    script.write_text(BLOCKS[k], encoding="utf-8")
    done = subprocess.run([sys.executable, script.name], cwd=folder, capture_output=True, text=True, timeout=900,
                          env=dict(os.environ, MPLBACKEND="Agg"))
    assert done.returncode == 0, f"README example {k} failed:\n{BLOCKS[k]}\n--- stderr ---\n{done.stderr[-3000:]}"
    assert "Traceback" not in done.stderr
