#!/usr/bin/env bash
# Developer loop after scripts/setup.sh: rebuild the C++ (core, units, module) incrementally and put
# the fresh module where the editable install loads it. Much faster than rerunning pip.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --build build/python -j"${JOBS:-2}"
site=$(.venv/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["platlib"])')
# Copy, then rename into place: a process that has the old module loaded keeps its own (unlinked) file
# instead of crashing on one rewritten under it.
for so in build/python/bindings/_core*.so; do
  cp -f "$so" "$site/sqgrasp/.$(basename "$so").new"
  mv -f "$site/sqgrasp/.$(basename "$so").new" "$site/sqgrasp/$(basename "$so")"
done
