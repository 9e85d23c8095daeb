#!/usr/bin/env bash
# Developer loop after scripts/setup.sh: rebuild the C++ (core, units, module) incrementally and put
# the fresh module where the editable install loads it. Much faster than rerunning pip.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --build build/python -j"${JOBS:-2}"
site=$(.venv/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["platlib"])')
cp -f build/python/bindings/_core*.so "$site/sqgrasp/"
