"""Parameter sweeps: the plan (paths, values, grid/zip/draws), local process pools and a real local
Ray instance, the summary table, going on with a stopped sweep, and workers killed mid-run (their
runs resumed from the recording's checkpoint, equal to the bit to an uninterrupted run)."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import gelatina as gel
from gelatina.errors import GelatinaError
from gelatina.recording import resume_frame, written_frames
from gelatina.sweeps.plan import Range, apply, parse_set, points

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
#: How long a killer waits for a run to get going [s]: long enough on a loaded CI machine.
KILL_WAIT_SECONDS = 120.0
#: Frames a run has written before its worker is killed (past its first checkpoints).
KILL_AFTER_FRAMES = 8


@dataclass
class Kill:
    """What the killer saw: the pid it killed, the recording it was writing, and that recording's
    newest whole checkpoint then (the frame a resumed run goes on after; the file only gets newer
    ones until the kill lands)."""

    pid: int
    recording: Path
    checkpoint: int


def test_set_values_and_ranges_parse() -> None:
    assert parse_set("materials.jelly.young=1e4,1e5") == ("materials.jelly.young", [1e4, 1e5])
    assert parse_set("simulation.integrator=rkf45,'tr-bdf2'") == ("simulation.integrator", ["rkf45", "tr-bdf2"])
    assert parse_set("bodies.torus.velocity=[0, 0, 1],[0, 1, 0]") == ("bodies.torus.velocity", [[0, 0, 1], [0, 1, 0]])
    assert parse_set("simulation.rtol=1e-6..1e-3:log") == ("simulation.rtol", Range(1e-6, 1e-3, log=True))
    with pytest.raises(GelatinaError, match="PATH=V1"):
        parse_set("young")
    with pytest.raises(GelatinaError, match="low < high"):
        parse_set("a=3..1")


def test_points_combine_as_asked() -> None:
    grid = points({"a": [1, 2, 3], "b": ["x", "y"]})
    assert grid == [{"a": a, "b": b} for a in (1, 2, 3) for b in ("x", "y")]
    assert points({"a": [1, 2], "b": [3, 4]}, mode="zip") == [{"a": 1, "b": 3}, {"a": 2, "b": 4}]
    with pytest.raises(GelatinaError, match="one length"):
        points({"a": [1, 2], "b": [3]}, mode="zip")
    drawn = points({"a": Range(1.0, 100.0, log=True), "b": [0, 1]}, samples=5, seed=7)
    assert len(drawn) == 10 and all(1.0 <= p["a"] <= 100.0 for p in drawn)
    assert drawn == points({"a": Range(1.0, 100.0, log=True), "b": [0, 1]}, samples=5, seed=7)
    assert drawn != points({"a": Range(1.0, 100.0, log=True), "b": [0, 1]}, samples=5, seed=8)
    with pytest.raises(GelatinaError, match="samples"):
        points({"a": Range(0.0, 1.0)})


def test_paths_reach_tables_lists_and_named_items() -> None:
    doc = {"bodies": [{"name": "torus", "velocity": [0, 0, 0]}], "simulation": {}}
    out = apply(doc, {"bodies.torus.velocity": [1, 0, 0], "bodies.0.collide": False, "simulation.rtol": 1e-4})
    assert out["bodies"][0] == {"name": "torus", "velocity": [1, 0, 0], "collide": False}
    assert doc["bodies"][0]["velocity"] == [0, 0, 0]  # the base is left as it was
    with pytest.raises(GelatinaError, match=r"no item 'cube'.*torus"):
        apply(doc, {"bodies.cube.velocity": [0, 0, 0]})
    with pytest.raises(GelatinaError, match=r"has no materials\.soft"):
        apply({"materials": {"jelly": {}}}, {"materials.soft.young": 1.0})


def _torus_sweep(tmp_path: Path, **options: object) -> gel.SweepResult:
    return gel.sweep(
        EXAMPLES / "torus.toml",
        {"materials.jelly.young": [1e5, 2e5], "simulation.rtol": [1e-3, 1e-4]},
        output=tmp_path / "sweep",
        metrics=["lowest_point", "final_centre", "max_strain_energy"],
        **options,  # type: ignore[arg-type]
    )


def test_a_local_sweep_writes_recordings_and_a_summary(tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    base = gel.Scene.from_toml(EXAMPLES / "torus.toml")
    base.settings = base.settings.replace(duration=0.2)
    result = gel.sweep(
        base,
        {"materials.jelly.young": [1e5, 2e5], "simulation.rtol": [1e-3, 1e-4]},
        output=tmp_path / "sweep",
        metrics=["lowest_point", "final_centre", "max_strain_energy"],
        workers=2,
    )
    assert [r["run"] for r in result.rows] == [0, 1, 2, 3]
    assert all(r["status"] == "complete" and r["frames"] == 13 for r in result.rows)
    # Each run is its own material: the stiffer torus's motion differs.
    assert len({r["lowest_point"] for r in result.rows if r["simulation.rtol"] == 1e-4}) == 2
    for row in result.rows:
        rec = gel.load(tmp_path / "sweep" / row["recording"])
        assert row["steps"] == rec.stats["steps"] and row["lowest_point"] == rec.positions[..., 2].min()
        assert rec.scene().bodies[0].material.given["young"] == row["materials.jelly.young"]
    with (tmp_path / "sweep" / "summary.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [float(r["materials.jelly.young"]) for r in table] == [1e5, 1e5, 2e5, 2e5]
    assert {"final_centre_x", "final_centre_z", "max_strain_energy", "audit_relative_drift"} <= set(table[0])
    parquet = pq.read_table(tmp_path / "sweep" / "summary.parquet").to_pydict()
    assert parquet["steps"] == [r["steps"] for r in result.rows]


def test_a_sweep_run_again_skips_complete_runs_and_refuses_another_sweep(tmp_path: Path) -> None:
    first = _torus_sweep(tmp_path, workers=2)
    runs = sorted((tmp_path / "sweep" / "runs").glob("*.h5"))
    stamps = [p.stat().st_mtime_ns for p in runs]
    again = _torus_sweep(tmp_path, workers=2)
    assert [p.stat().st_mtime_ns for p in runs] == stamps  # nothing rewritten
    assert [r["wall_time"] for r in again.rows] == [r["wall_time"] for r in first.rows]
    with pytest.raises(GelatinaError, match=r"holds another sweep.*parameters"):
        gel.sweep(EXAMPLES / "torus.toml", {"simulation.rtol": [1e-3]}, output=tmp_path / "sweep")


def test_each_run_is_a_scene_file_gelatina_run_reproduces(tmp_path: Path) -> None:
    result = gel.sweep(
        EXAMPLES / "torus.toml",
        {"materials.jelly.young": [1.5e5], "simulation.duration": [0.1]},
        output=tmp_path / "sweep",
        workers=1,
    )
    scene_file = tmp_path / "sweep" / "runs" / "run-0000.toml"
    alone = tmp_path / "alone.h5"
    subprocess.run([sys.executable, "-m", "gelatina", "run", str(scene_file), "-o", str(alone), "--quiet"], check=True)
    a, b = gel.load(alone), gel.load(tmp_path / "sweep" / result.rows[0]["recording"])
    assert np.array_equal(a.positions, b.positions)


def test_a_bad_point_is_refused_before_anything_runs(tmp_path: Path) -> None:
    with pytest.raises(GelatinaError, match=r"run 1 \(materials.jelly.poisson=0.7\).*poisson"):
        gel.sweep(EXAMPLES / "torus.toml", {"materials.jelly.poisson": [0.3, 0.7]}, output=tmp_path / "s")
    assert not list((tmp_path / "s" / "runs").glob("*.h5"))


def _kill_one_worker(folder: Path, killed: list[Kill]) -> threading.Thread:
    """Kills (SIGKILL) the process writing the first run that has written KILL_AFTER_FRAMES frames
    and checkpointed one past its first: the pid its recording's lock file holds. How often a run
    checkpoints depends on the machine's speed (simulate.CHECKPOINT_MAX_OVERHEAD), so the
    checkpoint seen before the kill, not a count of frames, is what a resumed run must reach."""

    def kill() -> None:
        deadline = time.monotonic() + KILL_WAIT_SECONDS
        while time.monotonic() < deadline and not killed:
            for lock in sorted(folder.glob("runs/*.h5.lock")):
                try:
                    pid = int(lock.read_text().strip() or 0)
                except (OSError, ValueError):
                    continue
                recording = lock.with_suffix("")
                frames, _ = written_frames(recording)
                checkpoint = resume_frame(recording)
                if pid and frames >= KILL_AFTER_FRAMES and checkpoint is not None and checkpoint > 0:
                    os.kill(pid, signal.SIGKILL)
                    killed.append(Kill(pid, recording, checkpoint))
                    return
            time.sleep(0.02)

    thread = threading.Thread(target=kill, daemon=True)
    thread.start()
    return thread


def _uninterrupted(scene_file: Path, tmp_path: Path) -> gel.Recording:
    return gel.Scene.from_toml(scene_file).simulate(output=tmp_path / "uninterrupted.h5", overwrite=True)


def _check_killed_runs_resumed(
    result: gel.SweepResult, killed: list[Kill], tmp_path: Path, *, stopped: tuple[int, ...]
) -> None:
    """Every run complete; as many resumed as `stopped` allows (the killed worker's, and in a local
    pool those of the workers the broken pool stopped with it), each equal to an uninterrupted run."""
    assert killed, "no worker was killed: the runs ended before the killer saw one going"
    assert not result.failed, result.failed
    resumed = [r for r in result.rows if r["resumed_after_frame"] >= 0]
    assert len(resumed) in stopped, [r["resumed_after_frame"] for r in result.rows]
    # The killed run went on from the checkpoint seen before the kill, or a newer one.
    (victim,) = [r for r in resumed if result.folder / r["recording"] == killed[0].recording]
    assert victim["resumed_after_frame"] >= killed[0].checkpoint
    for row in resumed:
        whole = _uninterrupted(result.folder / "runs" / f"run-{row['run']:04d}.toml", tmp_path)
        again = gel.load(result.folder / row["recording"])
        assert np.array_equal(again.positions, whole.positions)
        assert np.array_equal(again.energy.total, whole.energy.total)


def test_a_killed_pool_worker_is_replaced_and_its_run_resumed(tmp_path: Path) -> None:
    folder = tmp_path / "sweep"
    killed: list[Kill] = []
    killer = _kill_one_worker(folder, killed)
    result = gel.sweep(
        EXAMPLES / "torus.toml",
        {"materials.jelly.young": [1e5, 2e5, 3e5], "simulation.duration": [0.6]},
        output=folder,
        workers=2,
    )
    killer.join()
    # The pool's other worker is stopped with it (a broken pool ends every worker), so its run
    # resumes too, unless it was between runs.
    _check_killed_runs_resumed(result, killed, tmp_path, stopped=(1, 2))


def test_a_twelve_point_sweep_on_a_local_ray_instance_survives_a_killed_worker(tmp_path: Path) -> None:
    ray = pytest.importorskip("ray", reason="the sweep extra (pip install 'gelatina[sweep]') installs Ray")
    folder = tmp_path / "sweep"
    killed: list[Kill] = []
    finished: list[int] = []
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        killer = _kill_one_worker(folder, killed)
        result = gel.sweep(
            EXAMPLES / "torus.toml",
            {
                "materials.jelly.young": [1e5, 2e5, 4e5],
                "simulation.rtol": [1e-3, 1e-4],
                "bodies.torus.velocity": [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]],
            },
            output=folder,
            ray="auto",
            metrics=["lowest_point"],
            on_run=lambda row, done, total: finished.append(done),
        )
        killer.join()
    finally:
        ray.shutdown()
    assert len(result.rows) == 12 and finished == list(range(1, 13))  # streamed back one by one
    assert killed[0].pid != os.getpid()
    _check_killed_runs_resumed(result, killed, tmp_path, stopped=(1,))


def test_gelatina_sweep_starts_a_local_ray_instance_with_ray_auto(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="the sweep extra (pip install 'gelatina[sweep]') installs Ray")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "gelatina",
            "sweep",
            str(EXAMPLES / "torus.toml"),
            "--set",
            "materials.jelly.young=1e5,2e5",
            "--set",
            "simulation.duration=0.1",
            "--ray",
            "auto",
            "--workers",
            "2",
            "--metric",
            "final_centre",
            "-o",
            str(tmp_path / "s"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "2 runs, 0 failed" in done.stderr
    with (tmp_path / "s" / "summary.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["complete", "complete"] and rows[0]["final_centre_z"]
