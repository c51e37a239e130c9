#!/usr/bin/env bash
# Records the benchmark figures of the checked-out commit in benchmarks/history/ (one JSON record
# per commit, named by date and commit), and compares them with the newest record before it.
# `--full` runs the whole benchmark; by default the quick one (about a minute). Run it on the
# same machine each time: the records carry its triad, and the comparison takes the machine's
# speed change out of the times, but not a change of machine.
set -euo pipefail
cd "$(dirname "$0")/.."
quick=--quick
[ "${1:-}" = "--full" ] && quick=
mkdir -p benchmarks/history
previous=$(ls -1 benchmarks/history/*.json 2>/dev/null | tail -n 1 || true)
record="benchmarks/history/$(date -u +%Y-%m-%dT%H%M)-$(git rev-parse --short HEAD).json"
.venv/bin/gelatina bench $quick --json "$record"
if [ -n "$previous" ]; then
  .venv/bin/gelatina bench --compare "$previous" "$record" || echo "bench_history: see the figures marked worse above"
fi
