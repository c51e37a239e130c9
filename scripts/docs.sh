#!/usr/bin/env bash
# Builds the documentation site into site/ (mkdocs-material, --strict): renders the gallery's
# videos (scripts/gallery.py, skipping those up to date), executes the notebooks, generates the
# scene-file reference and the API reference. Open site/index.html, or `mkdocs serve`.
# `--built`: the set-up already ran (scripts/test.sh calls it so); then the example recordings
# the tests left in build/examples are rendered instead of run again, where they match.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = "--built" ]; then
  .venv/bin/python scripts/gallery.py --recordings build/examples
else
  bash scripts/setup.sh
  .venv/bin/python scripts/gallery.py
fi
# mkdocs-jupyter executes the notebooks in their folder (the sweep notebook's output folder is
# ignored by git).
NO_MKDOCS_2_WARNING=1 .venv/bin/mkdocs build --strict --quiet
echo "docs: site/index.html"
