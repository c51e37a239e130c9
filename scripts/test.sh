#!/usr/bin/env bash
# Every check, as CI runs it: set up, then formatting, lints, type checks, Rust and Python tests.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
echo "== cargo fmt --check";  cargo fmt --all -- --check
echo "== cargo clippy";       cargo clippy --workspace --all-targets --locked --release -- -D warnings
echo "== cargo test";         cargo test --release --locked -p gelatina
echo "== ruff";               .venv/bin/ruff check python tests && .venv/bin/ruff format --check python tests
echo "== mypy";               .venv/bin/mypy
echo "== pytest";             .venv/bin/python -m pytest -q tests
