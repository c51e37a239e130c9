#!/usr/bin/env bash
# The installable wheel, as a user gets it: built by maturin (abi3, one wheel for every Python
# from 3.10), installed into a fresh virtual environment with the pinned versions of its
# dependencies, and run from there with no Rust toolchain on the PATH and the source tree out of
# reach: an example scene, then `gelatina info` on its recording.
set -euo pipefail
cd "$(dirname "$0")/.."
here=$PWD
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
VIRTUAL_ENV="$here/.venv" .venv/bin/maturin build --release --locked --quiet --out "$work/dist"
wheel=$(ls "$work"/dist/gelatina-*-abi3-*.whl)
echo "wheel: $(basename "$wheel")"
base=$(.venv/bin/python -c 'import sys; print(sys._base_executable)')
"$base" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet --constraint requirements-lock.txt "$wheel"
# The PATH without cargo, rustc or rustup, and the working directory outside the checkout.
clean_path=$(printf '%s' "$PATH" | tr ':' '\n' | grep -v -e '\.cargo' -e rustup | paste -sd: -)
cd "$work"
run() { env -i HOME="$HOME" PATH="$work/venv/bin:$clean_path" "$@"; }
if run sh -c 'command -v cargo || command -v rustc' >/dev/null; then
  echo "test_wheel: a Rust toolchain is still on the PATH" >&2
  exit 1
fi
run python -c 'import gelatina, sys; assert gelatina.__file__.startswith(sys.prefix), gelatina.__file__'
run gelatina run "$here/examples/torus.toml" -o torus.h5 --duration 0.2 --quiet
run gelatina info torus.h5
