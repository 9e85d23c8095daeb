#!/usr/bin/env bash
# The C++ core and its ctest units built with AddressSanitizer + UndefinedBehaviorSanitizer (plain
# CMake, no Python), the units run, then the fuzz smoke run through the C++ API. Any report fails.
#   bash scripts/sanitize.sh [fuzz grasps, default 10000]
set -euo pipefail
cd "$(dirname "$0")/.."
GRASPS=${1:-10000}
export PATH="$PWD/.venv/bin:$PATH"  # cmake and ninja from scripts/setup.sh
# -O1 -g1: the optimisation level ASan's authors recommend (reports stay readable, the build is faster
# than -O2) and line tables only (reports still name file and line; 680 s at -O2 -g1 against ~16 min
# with full debug info for the whole tree, 2026-12-22).
cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  -DSQGRASP_SANITIZE=ON \
  -DSQGRASP_BUILD_PYTHON=OFF -DSQGRASP_BUILD_TESTS=ON -Wno-dev >/dev/null
cmake --build build/asan -j2
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
echo "== ctest (ASan + UBSan) =="
# The FCL cross-check units run 20,000 poses each; under the sanitizers they are the slow part, and
# the same code paths run in the normal build's ctest, so they are sampled here by the fuzz run.
ctest --test-dir build/asan --output-on-failure -j2 -E "EveryBarrettPartAgainstFcl"
echo "== fuzz smoke (ASan + UBSan) =="
build/asan/tests/cpp/sqgrasp_fuzz_smoke "$GRASPS" 1
