#!/usr/bin/env bash
# Sets up everything gelatina needs, idempotently: a virtual environment in .venv with the
# pinned Python packages (requirements-lock.txt), and the engine built in release mode and
# installed into it (maturin develop). Needs: python3 >= 3.10 with venv, and Rust (cargo) >= 1.85.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3}
command -v "$PYTHON" >/dev/null || { echo "setup: $PYTHON not found; install Python 3.10 or newer" >&2; exit 1; }
command -v cargo >/dev/null || { echo "setup: cargo not found; install Rust (https://rustup.rs) 1.85 or newer" >&2; exit 1; }

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  "$PYTHON" -m venv .venv
fi
# Reinstall the pinned packages only when the lock file changed.
stamp=.venv/.gelatina-lock
if ! cmp -s requirements-lock.txt "$stamp" 2>/dev/null; then
  echo "setup: installing pinned Python packages"
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -r requirements-lock.txt
  cp requirements-lock.txt "$stamp"
fi
echo "setup: building the engine (release)"
VIRTUAL_ENV="$PWD/.venv" .venv/bin/maturin develop --release --quiet --locked
