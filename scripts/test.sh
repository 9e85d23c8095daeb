#!/usr/bin/env bash
# All tests: set-up, then the style checks (scripts/lint.sh), the C++ units (ctest), the installed C++
# package (scripts/install_check.sh) and the Python tests (pytest).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
echo "== lint (clang-format, ruff) =="
bash scripts/lint.sh
echo "== ctest =="
ctest --test-dir build/python --output-on-failure -j2
echo "== install check (C++ package: installed, moved, used from a separate project) =="
bash scripts/install_check.sh build/python/examples/cpp/sqgrasp_example
echo "== pytest =="
# One pytest worker per core, a test file per worker (module fixtures are built once); the tests that
# use two threads themselves are a small part of the suite's time (--durations).
.venv/bin/python -m pytest -q -n "${SQGRASP_TEST_WORKERS:-auto}" --dist loadfile "$@"
