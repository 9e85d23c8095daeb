#!/usr/bin/env bash
# Style checks, run by scripts/test.sh: clang-format (.clang-format) on the C++ and ruff (pyproject.toml)
# on the Python. Both only check; `clang-format -i FILES` and `.venv/bin/ruff check --fix` apply them.
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t cxx < <(git ls-files 'cpp/*.cpp' 'cpp/*.hpp' 'bindings/*.cpp' 'bindings/*.hpp' 'tests/cpp/*.cpp' \
                                 'tests/cpp/*.hpp' 'tests/fuzz/*.cpp' 'examples/cpp/*.cpp')
clang-format --dry-run -Werror "${cxx[@]}"
.venv/bin/ruff check --quiet python tests benchmarks scripts
echo "lint: ${#cxx[@]} C++ files formatted, Python clean"
