#!/usr/bin/env bash
# The main job: set-up, then the paper pipeline (see README).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/sqgrasp reproduce --out report "$@"
