"""What hours of running bring: Ctrl-C and SIGTERM, a second Ctrl-C, a full disk, a vanished
output folder, an existing or busy output file, a reader while the run writes, divergence."""

from __future__ import annotations

import os
import re
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import gelatina as gel
from conftest import swinging_box

#: How long a test waits for a run to have written frames, or to end [s].
WAIT_SECONDS = 60


def long_scene(tmp_path: Path, fps: float = 200.0) -> Path:
    """The swinging box for 1000 s: a run that is mid-flight whenever it is signalled."""
    return swinging_box(tmp_path / "long.toml", fps=fps)


def start_run(scene: Path, out: Path, *extra: str, **popen: object) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "gelatina", "run", str(scene), "-o", str(out), "--quiet", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **popen,  # type: ignore[call-overload]
    )


def wait_for_frames(out: Path, at_least: int) -> int:
    deadline = time.monotonic() + WAIT_SECONDS
    while True:
        try:
            n = gel.load(out).frame_count
            if n >= at_least:
                return n
        except gel.GelatinaError:
            pass
        assert time.monotonic() < deadline, f"{out} never reached {at_least} frames"
        time.sleep(0.2)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_finishes_the_frame_and_closes_the_file_marked_interrupted(tmp_path: Path, sig: int) -> None:
    out = tmp_path / "run.h5"
    proc = start_run(long_scene(tmp_path), out)
    seen = wait_for_frames(out, 5)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=WAIT_SECONDS)
    assert proc.returncode == 130, err
    name = signal.Signals(sig).name
    assert f"interrupted by {name}: the run stopped after" in err and "marked interrupted" in err, err
    assert "Traceback" not in err
    rec = gel.load(out)
    assert rec.status == "interrupted" and not rec.complete
    assert rec.frame_count >= seen and rec.stats["interrupted"] == name
    # Every frame is whole: times k / fps, finite positions, an audit per frame.
    np.testing.assert_allclose(rec.times, np.arange(rec.frame_count) / 200.0)
    assert np.all(np.isfinite(rec.positions)) and rec.energy.total.shape == (rec.frame_count,)
    assert not out.with_name(out.name + ".lock").exists()


def test_a_second_ctrl_c_stops_at_once_and_leaves_a_readable_file(tmp_path: Path) -> None:
    # Frames 10 s of simulated time apart: one frame takes seconds (2 s took 0.8 s on the
    # reference machine), so the first Ctrl-C waits for it and the second must not.
    out = tmp_path / "run.h5"
    proc = start_run(long_scene(tmp_path, fps=0.1), out)
    wait_for_frames(out, 1)  # the first frame (t = 0) is written before any step
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.3)
    stopped = time.monotonic()
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=WAIT_SECONDS)
    assert time.monotonic() - stopped < 2.0, "the second Ctrl-C did not stop the run at once"
    assert proc.returncode == -signal.SIGINT
    rec = gel.load(out)
    assert rec.status == "incomplete" and rec.frame_count >= 1 and np.all(np.isfinite(rec.positions))


def test_a_full_disk_stops_the_run_with_the_frames_written(tmp_path: Path) -> None:
    out = tmp_path / "full.h5"
    limit = 3_000_000  # bytes: the file reaches it after some tens of frames

    def small_disk() -> None:
        # The file-size limit makes the kernel refuse writes past it (EFBIG), as a full disk does
        # (ENOSPC); SIGXFSZ would kill the process instead of failing the write.
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = start_run(long_scene(tmp_path), out, preexec_fn=small_disk)
    _, err = proc.communicate(timeout=WAIT_SECONDS)
    assert proc.returncode == 2, err
    # Stopped while the file could still be closed whole, two frames ahead of the limit.
    assert "MB left for the recording" in err and "which the file keeps" in err, err
    assert "Traceback" not in err
    rec = gel.load(out)
    assert rec.frame_count > 10 and rec.status == "incomplete"
    np.testing.assert_allclose(rec.times, np.arange(rec.frame_count) / 200.0)
    assert np.all(np.isfinite(rec.positions))


@pytest.mark.parametrize(("which", "kept"), [(1, 9), (2, 10)], ids=["frame", "checkpoint"])
def test_a_write_that_fails_anyway_stops_the_run_with_the_frames_before(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, which: int, kept: int
) -> None:
    # An I/O error the space check cannot foresee, injected at the tenth frame's flush (which =
    # 1) or at the flush of its checkpoint after it (which = 2); then the run resumes.
    import h5py

    real_flush = h5py.File.flush
    calls = {"n": 0}

    def failing_flush(self: h5py.File) -> None:
        if self["frames/time"].shape[0] == 10:
            calls["n"] += 1
            if calls["n"] == which:
                raise OSError(5, "Input/output error")
        real_flush(self)

    monkeypatch.setattr(h5py.File, "flush", failing_flush)
    # Every frame checkpointed, however small its share of the time.
    monkeypatch.setattr("gelatina.simulate.CHECKPOINT_MAX_OVERHEAD", float("inf"))
    scene = gel.Scene()
    scene.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2)), gel.Material(young=1e5, poisson=0.3))
    out = tmp_path / "io.h5"
    what = "frame 9" if which == 1 else "the checkpoint of frame 9"
    with pytest.raises(
        gel.RecordingError, match=rf"writing {what} failed \(\[Errno 5\] Input/output error\).*keeps .*{kept} frames"
    ):
        scene.simulate(duration=1.0, fps=30, output=out)
    monkeypatch.setattr(h5py.File, "flush", real_flush)
    rec = gel.load(out)
    assert rec.frame_count == kept and rec.status == "incomplete"
    np.testing.assert_allclose(rec.times, np.arange(kept) / 30)
    # The file goes on from its last whole checkpoint to the run's end.
    whole = scene.simulate(duration=1.0, fps=30, output=tmp_path / "whole.h5")
    resumed = scene.simulate(duration=1.0, fps=30, resume=out)
    assert resumed.complete and resumed.stats["resumed_after_frame"] <= kept - 1
    np.testing.assert_array_equal(resumed.positions, whole.positions)


def test_a_vanished_output_folder_stops_the_run(tmp_path: Path) -> None:
    folder = tmp_path / "results"
    out = folder / "run.h5"
    proc = start_run(long_scene(tmp_path), out)
    wait_for_frames(out, 3)
    for p in folder.iterdir():
        p.unlink()
    folder.rmdir()
    _, err = proc.communicate(timeout=WAIT_SECONDS)
    assert proc.returncode == 2, err
    assert "was removed or replaced while the run was writing it" in err and "Traceback" not in err, err


def test_an_existing_recording_needs_overwrite_and_a_busy_one_is_refused(tmp_path: Path) -> None:
    scene = gel.Scene()
    scene.add_body(gel.mesh.single_tet(), gel.Material(young=1e5, poisson=0.3))
    out = tmp_path / "a.h5"
    scene.simulate(duration=0.05, fps=20, output=out)
    with pytest.raises(gel.RecordingError, match=r"a\.h5 exists: pass --overwrite"):
        scene.simulate(duration=0.05, fps=20, output=out)
    assert gel.load(out).complete  # untouched
    scene.simulate(duration=0.1, fps=20, output=out, overwrite=True)
    assert gel.load(out).frame_count == 3
    # A run writing the file holds its lock: a second writer is refused, even with --overwrite,
    # while readers (info, view) read it as it grows.
    busy = tmp_path / "busy.h5"
    proc = start_run(long_scene(tmp_path), busy)
    try:
        wait_for_frames(busy, 3)
        second = subprocess.run(
            [sys.executable, "-m", "gelatina", "run", str(long_scene(tmp_path)), "-o", str(busy), "--overwrite"],
            capture_output=True,
            text=True,
        )
        assert second.returncode == 2 and "is being written by another run (process" in second.stderr, second.stderr
        info = subprocess.run([sys.executable, "-m", "gelatina", "info", str(busy)], capture_output=True, text=True)
        assert info.returncode == 0 and "incomplete" in info.stdout, info.stderr
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=WAIT_SECONDS)
    # A killed writer leaves no lock behind that blocks the next run.
    killed = start_run(long_scene(tmp_path), tmp_path / "killed.h5")
    wait_for_frames(tmp_path / "killed.h5", 2)
    os.kill(killed.pid, signal.SIGKILL)
    killed.communicate(timeout=WAIT_SECONDS)
    again = subprocess.run(
        [
            sys.executable,
            "-m",
            "gelatina",
            "run",
            str(tmp_path / "long.toml"),
            "-o",
            str(tmp_path / "killed.h5"),
            "--overwrite",
            "--duration",
            "0.02",
            "--quiet",
        ],
        capture_output=True,
        text=True,
    )
    assert again.returncode == 0, again.stderr


def test_a_diverging_run_stops_naming_the_time_step_vertex_and_what_to_try() -> None:
    scene = gel.Scene(gravity=(0, 0, 0))
    scene.add_body(gel.mesh.box(size=(0.2, 0.2, 0.2), cells=(2, 2, 2)), gel.Material(young=1e5, poisson=0.3))

    def forces(t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        f = np.zeros_like(x)
        if t > 0.05:
            f[7] = np.nan  # a load that goes bad at 0.05 s
        return f

    scene.add_force_callback(forces)
    with pytest.raises(gel.GelatinaError) as info:
        scene.simulate(duration=0.2, fps=30, integrator="rkf45")
    message = str(info.value)
    print(message)
    assert re.search(r"the integration stopped at t = 0\.0(49999|5)", message)
    assert re.search(r"step \d+ failed \d+ times and its size fell to", message)
    assert "non-finite force [NaN, NaN, NaN] on vertex 7" in message
    # A fixed step too large for the mesh: the step, the tet, and the remedy.
    fast = gel.Scene(gravity=(0, 0, 0))
    fast.add_body(
        gel.mesh.box(size=(0.2, 0.2, 0.2), cells=(2, 2, 2)),
        gel.Material(young=1e5, poisson=0.3),
        velocity=(0, 0, 0),
        angular_velocity=(0, 0, 0),
    )
    fast.add_force(fast.bodies[0], [0], (0.0, 0.0, -5e3))
    with pytest.raises(
        gel.GelatinaError, match=r"step \d+: a step of the fixed size inverts tet \d+.*try a smaller fixed_step"
    ):
        fast.simulate(duration=0.2, fps=30, integrator="rkf45", fixed_step=0.01)
