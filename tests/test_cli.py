"""The gelatina command: run, info, bench, help; errors as one line and a non-zero exit code."""

from __future__ import annotations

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


def test_bench_quick_prints_the_tables() -> None:
    r = gelatina("bench", "--quick")
    assert r.returncode == 0, r.stderr
    for text in ("benchmark torus", "rkf45", "dopri5", "ns/tet", "build+factorize", "machine baseline", "stacking"):
        assert text in r.stdout
