#!/usr/bin/env bash
# Idempotent set-up on Debian 12: system libraries (only when missing), a virtual environment in
# .venv, and sqgrasp installed into it with its test and optional dependencies. Safe to rerun; a
# rerun rebuilds only what changed (the CMake build folder build/python is kept).
set -euo pipefail
cd "$(dirname "$0")/.."

DEBS=(build-essential cmake pkg-config libfcl-dev libccd-dev libeigen3-dev libcgal-dev libgmp-dev libmpfr-dev
      libbullet-dev libgtest-dev nlohmann-json3-dev clang-format)
missing=()
for p in "${DEBS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# cmake may come from pip (the machine image) rather than Debian; only insist on one being there.
if command -v cmake >/dev/null 2>&1; then
  tmp=(); for p in "${missing[@]}"; do [ "$p" = cmake ] || tmp+=("$p"); done; missing=("${tmp[@]+"${tmp[@]}"}")
fi
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

# For the tests only: headless Chromium loads the interactive report (tests/python/test_report_interactive.py,
# skipped where it is missing). Best effort: a machine without it still sets up. SQGRASP_NO_BROWSER=1 skips it.
if [ "${SQGRASP_NO_BROWSER:-0}" != 1 ] && ! command -v chromium >/dev/null 2>&1; then
  echo "setup: installing chromium (headless, for the report's browser test)"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null; } ||
    echo "setup: chromium could not be installed; the browser test will be skipped"
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  "$PY" -m venv .venv
fi
# pip's notes about absent local package mirrors are noise here; real errors still show.
pip_install() { .venv/bin/python -m pip install -q "$@" 2> >(grep -v "^WARNING: Location" >&2); }
pip_install --upgrade pip
# Build requirements are installed once into the venv so rebuilds need no isolated environment.
pip_install "scikit-build-core>=0.10" "pybind11>=2.12" "cmake>=3.18" ninja
pip_install --no-build-isolation -e ".[all,test]" -Ccmake.define.SQGRASP_BUILD_TESTS=ON
echo "setup: done (.venv ready; C++ units built in build/python)"
