#!/usr/bin/env bash
# All tests: set-up, then the C++ units (ctest) and the Python tests (pytest).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
echo "== ctest =="
ctest --test-dir build/python --output-on-failure -j2
echo "== pytest =="
.venv/bin/python -m pytest -q "$@"
