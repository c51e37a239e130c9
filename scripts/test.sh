#!/usr/bin/env bash
# Every check, as CI runs it: set up, then formatting, lints, type checks, Rust and Python tests,
# the documentation site built with --strict, and the wheel built, installed and run.
set -euo pipefail
cd "$(dirname "$0")/.."
# Each phase says how long the run has taken so far (CI has a budget; see the README).
phase() { echo "== $1 (${SECONDS} s in)"; }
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
phase "cargo fmt --check";  cargo fmt --all -- --check
phase "cargo clippy";       cargo clippy --workspace --all-targets --locked --release -- -D warnings
phase "cargo test";         cargo test --release --locked -p gelatina
phase "ruff";               .venv/bin/ruff check python tests && .venv/bin/ruff format --check python tests
phase "mypy";               .venv/bin/mypy
# The examples' recordings stay in build/examples for the documentation's gallery.
phase "pytest";             GELATINA_EXAMPLE_RECORDINGS="$PWD/build/examples" .venv/bin/python -m pytest -q --durations=10 tests
phase "docs";               bash scripts/docs.sh --built
phase "wheel";              bash scripts/test_wheel.sh
phase "done"
