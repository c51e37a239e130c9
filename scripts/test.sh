#!/usr/bin/env bash
# Every check, as CI runs it: set up, then formatting, lints, type checks, Rust and Python tests,
# the documentation site built with --strict, and the wheel built, installed and run.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# The viewer's browser test drives Debian's Chromium.
if ! command -v chromium >/dev/null; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "setup: installing Debian's chromium for the viewer's browser test"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  else
    echo "setup: the viewer's browser test needs Chromium: install Debian's package (apt-get install chromium)" >&2
    exit 1
  fi
fi
echo "== cargo fmt --check";  cargo fmt --all -- --check
echo "== cargo clippy";       cargo clippy --workspace --all-targets --locked --release -- -D warnings
echo "== cargo test";         cargo test --release --locked -p gelatina
echo "== ruff";               .venv/bin/ruff check python tests && .venv/bin/ruff format --check python tests
echo "== mypy";               .venv/bin/mypy
echo "== pytest";             .venv/bin/python -m pytest -q tests
echo "== docs";               bash scripts/docs.sh --built
echo "== wheel";              bash scripts/test_wheel.sh
