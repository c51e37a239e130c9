"""The gelatina command: run, info, bench, help; errors as one line and a non-zero exit code."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

from conftest import EXAMPLES


def gelatina(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gelatina", *args], capture_output=True, text=True, timeout=600)


def test_run_then_info(tmp_path: Path) -> None:
    out = tmp_path / "torus.h5"
    r = gelatina("run", str(EXAMPLES / "torus.toml"), "-o", str(out), "--duration", "0.3", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "19 frames" in r.stderr and "rejected" in r.stderr and "wall time" in r.stderr and "drift" in r.stderr
    assert f"gelatina info {out}" in r.stderr
    r = gelatina("info", str(out))
    assert r.returncode == 0, r.stderr
    assert "complete" in r.stdout and "480 tets" in r.stdout and "19 at 60 fps" in r.stdout


def test_help_everywhere() -> None:
    for args in ([], ["run"], ["info"], ["bench"]):
        r = gelatina(*args, "--help")
        assert r.returncode == 0 and "usage: gelatina" in r.stdout


def test_errors_are_one_line_without_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation]\nfps = -1\n")
    for args, message in [
        (["run", str(bad)], "simulation.fps: -1 is invalid (frames per second): use a positive number"),
        (["run", str(tmp_path / "missing.toml")], "no such scene file"),
        (["info", str(bad)], "not an HDF5 file"),
        (["run", str(EXAMPLES / "torus.toml"), "--rtol", "-1", "-o", str(tmp_path / "x.h5")], "rtol = -1 is invalid"),
    ]:
        r = gelatina(*args)
        assert r.returncode == 2, (args, r.stderr)
        assert "Traceback" not in r.stderr
        assert message in r.stderr, r.stderr
        assert r.stderr.count("\n") == 1 or r.stderr.strip().splitlines()[-1].startswith("gelatina: error:")


def test_bench_quick_prints_the_tables_and_writes_a_record(tmp_path: Path) -> None:
    record = tmp_path / "bench.json"
    r = gelatina("bench", "--quick", "--json", str(record))
    assert r.returncode == 0, r.stderr
    for text in (
        "benchmark torus",
        "rkf45",
        "dopri5",
        "ns/tet",
        "build+factorize",
        "force kernels",
        "machine baseline",
        "stacking",
    ):
        assert text in r.stdout
    doc = json.loads(record.read_text())
    assert doc["format"] == "gelatina-bench" and doc["quick"] is True and doc["machine"]["cores"] >= 1
    triads = doc["machine"]["triad_bytes_per_s"]
    assert len(triads["before"]) == len(triads["after"]) == 2 and min(triads["before"] + triads["after"]) > 1e8
    assert doc["commit"] is None or re.fullmatch(r"[0-9a-f]{40}", doc["commit"])
    figures = doc["figures"]
    for name in (
        "torus[rkf45,rtol=0.0001].wall_s",
        "torus[dopri5,rtol=1e-06].steps",
        "sizes[100k].force_ns_per_tet_2t",
        "sizes[100k].per_tet_force_ns_per_tet_2t",
        "sizes[1k].force_lanes",
        "sizes[1k].solve_over_force",
        "stack.wall_per_simulated_s",
    ):
        assert figures[name] > 0, name
    # A record compared with itself: every ratio 1, nothing marked, exit 0.
    same = gelatina("bench", "--compare", str(record), str(record))
    assert same.returncode == 0 and "worse" not in same.stdout


def test_bench_forces_times_both_kernels() -> None:
    r = gelatina("bench", "--forces", "--quick")
    assert r.returncode == 0, r.stderr
    assert "force kernels" in r.stdout and "per-tet 1 thread" in r.stdout and "100k" in r.stdout
    assert "solve / force loop" in r.stdout
    # The solvers' crossover table: each row names the faster solver and what "auto" picks.
    assert "mass solvers around their crossover" in r.stdout and "chebyshev [ms]" in r.stdout
    assert re.search(r"1,089 .* (cholesky|chebyshev) .* cholesky", r.stdout), r.stdout
    # Each lanes cell reads "T (Rx)": the per-tet time over the lanes' time, a positive ratio.
    ratios = [float(x) for x in re.findall(r"\(([0-9.]+)x\)", r.stdout)]
    assert len(ratios) == 4 and min(ratios) > 0


def _record(path: Path, figures: dict[str, float], *, quick: bool = False) -> Path:
    triads = {"before": [1e10, 2e10], "after": [1e10, 2e10]}
    doc = {"format": "gelatina-bench", "version": 1, "commit": None, "quick": quick, "figures": figures}
    path.write_text(json.dumps(doc | {"machine": {"cpu": "x", "cores": 2, "triad_bytes_per_s": triads}}))
    return path


def test_bench_collision_quick_prints_on_off_and_the_landings() -> None:
    r = gelatina("bench", "--collision", "--quick")
    assert r.returncode == 0, r.stderr
    for text in ("first 0.85 s (no contact yet)", "whole 1.8 s", "examples that land", "incline", "overhead"):
        assert text in r.stdout, text
    # Before contact the torus takes the same steps with self-collision on and off.
    row = next(line for line in r.stdout.splitlines() if "0.001" in line)
    on, off = (int(v) for v in row.split("│")[6].split("/"))
    assert on == off, row


def test_bench_compare_marks_what_got_worse_by_more_than_the_threshold(tmp_path: Path) -> None:
    old = _record(tmp_path / "old.json", {"a.wall_s": 1.0, "b.wall_s": 1.0, "c.queries_per_s": 100.0, "d.steps": 10})
    new = _record(tmp_path / "new.json", {"a.wall_s": 1.05, "b.wall_s": 1.5, "c.queries_per_s": 50.0, "d.steps": 8})
    r = gelatina("bench", "--compare", str(old), str(new))
    assert r.returncode == 1
    assert "2 figures worse by more than ×1.1: b.wall_s, c.queries_per_s" in r.stdout
    assert "better" in r.stdout  # d: fewer steps
    # Quick records are noisier: a 1.2× change is within their threshold.
    quick = _record(tmp_path / "quick.json", {"a.wall_s": 1.2}, quick=True)
    base = _record(tmp_path / "o.json", {"a.wall_s": 1.0})
    assert gelatina("bench", "--compare", str(base), str(quick)).returncode == 0
    (tmp_path / "bad.json").write_text("{}")
    bad = gelatina("bench", "--compare", str(old), str(tmp_path / "bad.json"))
    assert bad.returncode != 0 and "not a benchmark record" in bad.stderr
