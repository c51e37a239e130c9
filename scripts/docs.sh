#!/usr/bin/env bash
# Builds the documentation site into site/ (mkdocs-material, --strict): renders the gallery's
# videos (scripts/gallery.py, skipping those up to date), executes the notebooks, generates the
# scene-file reference and the API reference. Open site/index.html, or `mkdocs serve`.
# `--built`: the set-up already ran (scripts/test.sh calls it so).
set -euo pipefail
cd "$(dirname "$0")/.."
[ "${1:-}" = "--built" ] || bash scripts/setup.sh
.venv/bin/python scripts/gallery.py
# mkdocs-jupyter executes the notebooks in their folder (the sweep notebook's output folder is
# ignored by git).
NO_MKDOCS_2_WARNING=1 .venv/bin/mkdocs build --strict --quiet
echo "docs: site/index.html"
