#!/usr/bin/env bash
# The main job: set up, then run the paper's torus (examples/torus.toml) and write out/torus.h5.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
mkdir -p out
.venv/bin/gelatina run examples/torus.toml -o out/torus.h5 --overwrite
