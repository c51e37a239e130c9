"""Resume: a run killed (SIGKILL, at a chosen frame) or interrupted (SIGINT) goes on from its
last checkpoint and finishes the same recording, equal bit for bit to the uninterrupted run's —
every dataset and attribute but the summary's wall-clock timings — for each integrator family
and each kind of state a run carries (contacts and impulses, barrier contact and friction,
constraints, prescribed paths, drag); and a resume of another run is refused with the reason."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

import gelatina as gel
from conftest import swinging_box
from gelatina.errors import DamagedRecordingError, RecordingError
from gelatina.hdf5_check import clear_write_flags
from gelatina.output_lock import OutputLock
from gelatina.scene import Scene

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
#: Summary entries that are wall-clock timings of the process that ran (or say it resumed), and
#: the explicit path's pair searches (its kept pair lists are not saved: a resumed run searches
#: once more, with no effect on the motion).
TIMINGS = {
    "wall_time",
    "collision_seconds",
    "newton_seconds",
    "barrier_contact",
    "resumed_after_frame",
    "pair_searches",
    "pair_candidates",
}
#: The timings inside the barrier contact's summary (its counters must match).
CONTACT_TIMINGS = {"contact_search_seconds", "contact_pair_seconds"}
#: How long a killed or resumed run may take [s].
RUN_SECONDS = 120

#: Example, duration [s] and the frame the run is killed after: each kill lands where the run
#: carries state worth losing (the torus's sides touching, the chain swinging on its joints, the
#: pebble resting on the floor with friction, the stack's impacts).
CASES = [
    ("torus.toml", 1.3, 62),  # rkf45, self-collision impulses and resting contact
    ("chain.toml", 1.0, 33),  # rkf45, joints (multipliers)
    ("shake.toml", 1.0, 40),  # prescribed paths
    ("stack.toml", 1.5, 25),  # rkf45, bodies on bodies, rigid impacts
    ("incline.toml", 1.0, 35),  # rkf45, sliding friction
    ("stiff.toml", 1.0, 30),  # tr-bdf2, error-controlled implicit steps
    ("wind.toml", 0.6, 20),  # drag
    ("pebble.toml", 0.8, 30),  # implicit-euler, barrier contact and friction
]


def datasets(f: h5py.Group, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, item in f.items():
        if isinstance(item, h5py.Group):
            out |= datasets(item, f"{prefix}{name}/")
        else:
            out[prefix + name] = item[()]
    return out


def assert_same_recording(a: Path, b: Path) -> None:
    """Every dataset and attribute equal, bit for bit; the summary equal but for timings."""
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        da, db = datasets(fa), datasets(fb)
        assert da.keys() == db.keys()
        for name in da:
            x, y = np.asarray(da[name]), np.asarray(db[name])
            assert x.dtype == y.dtype and x.shape == y.shape, name
            if x.dtype.kind == "f":
                assert np.array_equal(x.view(np.uint8), y.view(np.uint8)), f"{name} differs"
            else:
                assert np.array_equal(x, y), f"{name} differs"
        assert dict(fa.attrs).keys() == dict(fb.attrs).keys()
        for key, value in fa.attrs.items():
            assert np.array_equal(
                np.asarray(value),
                np.asarray(fb.attrs[key]),
                equal_nan=value.dtype.kind == "f" if isinstance(value, np.ndarray | np.generic) else False,
            ), key
        sa, sb = dict(fa["summary"].attrs), dict(fb["summary"].attrs)
        assert "resumed_after_frame" in sb
        assert {k for k in sa if k not in TIMINGS} == {k for k in sb if k not in TIMINGS}
        for key in sa.keys() - TIMINGS:
            assert str(sa[key]) == str(sb[key]), f"summary {key}: {sa[key]} vs {sb[key]}"
        if "barrier_contact" in sa:
            import json

            ca, cb = json.loads(sa["barrier_contact"]), json.loads(sb["barrier_contact"])
            assert {k: v for k, v in ca.items() if k not in CONTACT_TIMINGS} == {
                k: v for k, v in cb.items() if k not in CONTACT_TIMINGS
            }


def kill_at_frame(scene: Path, out: Path, duration: float, frame: int) -> None:
    """Runs `scene` in a child process that SIGKILLs itself right after frame `frame`."""
    script = textwrap.dedent(
        f"""
        import os, signal
        from gelatina.scene import Scene

        def progress(k, count, t, stats):
            if k == {frame}:
                os.kill(os.getpid(), signal.SIGKILL)

        Scene.from_toml({str(scene)!r}).simulate(output={str(out)!r}, duration={duration!r}, progress=progress)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=RUN_SECONDS)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert gel.load(out).frame_count == frame + 1


@pytest.mark.parametrize(("example", "duration", "frame"), CASES, ids=[c[0].removesuffix(".toml") for c in CASES])
def test_a_killed_run_resumes_bit_for_bit(tmp_path: Path, example: str, duration: float, frame: int) -> None:
    scene = EXAMPLES / example
    whole, killed = tmp_path / "whole.h5", tmp_path / "killed.h5"
    Scene.from_toml(scene).simulate(output=whole, duration=duration)
    kill_at_frame(scene, killed, duration, frame)
    with h5py.File(killed, "r", swmr=True) as f:
        checkpointed = int(f["resume/slots"][()][:, 0].max()) - 1
    assert 0 <= checkpointed <= frame
    rec = Scene.from_toml(scene).simulate(resume=killed, duration=duration)
    assert rec.complete and rec.stats["resumed_after_frame"] == checkpointed
    assert_same_recording(whole, killed)


def whole_and_killed(tmp_path: Path, duration: float, frame: int) -> tuple[Path, Path, Path]:
    """The torus run whole and killed after `frame`, the killed file's write flags cleared (as a
    resume clears them) so that a test can damage it: (scene, whole, killed)."""
    scene = EXAMPLES / "torus.toml"
    whole, killed = tmp_path / "whole.h5", tmp_path / "killed.h5"
    Scene.from_toml(scene).simulate(output=whole, duration=duration)
    kill_at_frame(scene, killed, duration, frame)
    clear_write_flags(killed)
    return scene, whole, killed


def test_a_damaged_checkpoint_falls_back_to_the_other_one(tmp_path: Path) -> None:
    # A run killed while writing a checkpoint leaves that slot half written: its checksum tells,
    # and the run goes on from the slot before.
    scene, whole, killed = whole_and_killed(tmp_path, 1.0, 40)
    with h5py.File(killed, "r+", libver="latest") as f:
        slots = f["resume/slots"][()]
        newest = int(np.argmax(slots[:, 0]))
        older = int(slots[1 - newest, 0]) - 1
        words = f[f"resume/words_{newest}"]
        words[len(words) // 2 :] = 0
    rec = Scene.from_toml(scene).simulate(resume=killed, duration=1.0)
    assert rec.stats["resumed_after_frame"] == older
    assert_same_recording(whole, killed)


def test_ctrl_c_then_resume_from_the_command_line_finishes_the_same_recording(tmp_path: Path) -> None:
    scene = swinging_box(tmp_path / "box.toml", duration=1.5)
    whole, out = tmp_path / "whole.h5", tmp_path / "run.h5"
    Scene.from_toml(scene).simulate(output=whole)
    command = [sys.executable, "-m", "gelatina", "run", str(scene), "-o", str(out), "--quiet"]
    proc = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    import time

    deadline = time.monotonic() + RUN_SECONDS
    while not (out.exists() and _frames(out) >= 20):
        assert time.monotonic() < deadline and proc.poll() is None, "the run never reached 20 frames"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=RUN_SECONDS)
    assert proc.returncode == 130, err
    assert f"go on with: gelatina run {scene} --resume {out}" in err, err
    assert gel.load(out).status == "interrupted"
    info = subprocess.run(
        [sys.executable, "-m", "gelatina", "info", str(out)],
        capture_output=True,
        text=True,
        timeout=RUN_SECONDS,
        env=os.environ | {"COLUMNS": "400"},
    )
    assert "incomplete (stopped by a signal); resumable after frame" in info.stdout, info.stdout
    resumed = subprocess.run(
        [sys.executable, "-m", "gelatina", "run", str(scene), "--resume", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=RUN_SECONDS,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert "resumed after frame" in resumed.stderr
    assert_same_recording(whole, out)
    # Resuming a complete recording leaves it as it is.
    again = subprocess.run(
        [sys.executable, "-m", "gelatina", "run", str(scene), "--resume", str(out)],
        capture_output=True,
        text=True,
        timeout=RUN_SECONDS,
    )
    assert again.returncode == 0 and "is complete: nothing to resume" in again.stderr, again.stderr
    assert_same_recording(whole, out)


def _frames(path: Path) -> int:
    try:
        return gel.load(path).frame_count
    except gel.GelatinaError:
        return 0


def test_resume_of_a_missing_recording_starts_it_and_of_a_complete_one_returns_it(tmp_path: Path) -> None:
    scene = EXAMPLES / "torus.toml"
    out = tmp_path / "run.h5"
    rec = Scene.from_toml(scene).simulate(resume=out, duration=0.2)
    assert rec.complete and "resumed_after_frame" not in rec.stats
    with h5py.File(out, "r") as f:
        assert "resume" not in f  # a complete recording carries no checkpoints
    stamp = out.stat().st_mtime_ns
    again = Scene.from_toml(scene).simulate(resume=out, duration=0.2)
    assert again.complete and out.stat().st_mtime_ns == stamp
    np.testing.assert_array_equal(again.positions, rec.positions)


@pytest.fixture(scope="module")
def killed_box(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("killed")
    scene = swinging_box(folder / "box.toml", duration=0.5)
    out = folder / "run.h5"
    kill_at_frame(scene, out, 0.5, 10)
    return scene, out


def _resume_error(scene: Scene, out: Path, **settings: Any) -> str:
    copy = out.with_name(f"copy-{len(settings)}-{sorted(settings)}.h5")
    copy.write_bytes(out.read_bytes())
    with pytest.raises(RecordingError) as e:
        scene.simulate(resume=copy, **settings)
    return str(e.value)


def test_resume_of_another_scene_or_settings_is_refused_with_the_reason(killed_box: tuple[Path, Path]) -> None:
    scene_path, out = killed_box
    other = swinging_box(scene_path.with_name("stiffer.toml"), duration=0.5, young=2e5)
    message = _resume_error(Scene.from_toml(other), out)
    assert "its scene (bodies, meshes, materials" in message and "--overwrite" in message, message
    message = _resume_error(Scene.from_toml(scene_path), out, rtol=1e-6)
    assert "it was run with rtol = 1e-07, and this run has rtol = 1e-06" in message, message
    message = _resume_error(Scene.from_toml(scene_path), out, max_step=1e-3)
    assert "its run settings (max_step" in message, message
    message = _resume_error(Scene.from_toml(scene_path), out, duration=0.6)
    assert "duration" in message, message


def writable_copy(out: Path, name: str) -> Path:
    """A copy of the killed recording `out` beside it, its write flags cleared for a test to
    change it."""
    copy = out.with_name(name)
    copy.write_bytes(out.read_bytes())
    clear_write_flags(copy)
    return copy


def test_resume_of_another_version_or_a_busy_file_is_refused(killed_box: tuple[Path, Path]) -> None:
    scene_path, out = killed_box
    copy = writable_copy(out, "old.h5")
    with h5py.File(copy, "r+", libver="latest") as f:
        f.attrs["gelatina_version"] = "0.0.1"
    with pytest.raises(RecordingError, match=r"gelatina 0\.0\.1 wrote it and this is gelatina"):
        Scene.from_toml(scene_path).simulate(resume=copy)
    busy = out.with_name("busy.h5")
    busy.write_bytes(out.read_bytes())
    lock = OutputLock(busy)
    lock.acquire()
    try:
        with pytest.raises(RecordingError, match="another"):
            Scene.from_toml(scene_path).simulate(resume=busy)
    finally:
        lock.release()


def test_a_damaged_file_is_refused_as_damaged_and_a_sweep_runs_its_point_again(killed_box: tuple[Path, Path]) -> None:
    # A killed writer can leave objects HDF5 cannot read (h5py raises KeyError or OSError on
    # them); one the file lacks reads the same way.
    scene_path, out = killed_box
    copy = writable_copy(out, "damaged.h5")
    with h5py.File(copy, "r+", libver="latest") as f:
        del f["resume/slots"]
    with pytest.raises(DamagedRecordingError, match=r"damaged\.h5: cannot resume from this file, it is damaged"):
        Scene.from_toml(scene_path).simulate(resume=copy)
    # A sweep's point sets the damaged file aside and runs again, to the uninterrupted recording.
    from gelatina.sweeps.task import PointTask, run_point

    row = run_point(PointTask(index=0, scene_file=str(scene_path), recording=str(copy), parameters={}))
    assert row["status"] == "complete" and row["resumed_after_frame"] == -1, row
    aside = copy.with_name("damaged.damaged-1.h5")
    assert aside.exists()
    with h5py.File(aside, "r") as f:
        assert "slots" not in f["resume"]
    whole = Scene.from_toml(scene_path).simulate(output=out.with_name("whole-for-damaged.h5"))
    np.testing.assert_array_equal(gel.load(copy).positions, whole.positions)


def test_a_checkpoint_of_another_layout_is_refused_by_the_engine(killed_box: tuple[Path, Path]) -> None:
    scene_path, out = killed_box
    copy = writable_copy(out, "layout.h5")
    from gelatina.recording import checkpoint_checksum

    with h5py.File(copy, "r+", libver="latest") as f:
        for s in range(2):
            words = f[f"resume/words_{s}"][()]
            if len(words):
                words[1] += 1  # the layout word
                f[f"resume/words_{s}"][:] = words
                f["resume/slots"][s, 2] = checkpoint_checksum(words)
    with pytest.raises(gel.GelatinaError, match="cannot resume from its checkpoint: the checkpoint has layout"):
        Scene.from_toml(scene_path).simulate(resume=copy)
    # The refused file keeps every frame, and is closed and unlocked.
    assert gel.load(copy).frame_count == gel.load(out).frame_count
    assert not copy.with_name(copy.name + ".lock").exists()


def test_a_scene_fingerprint_is_stable_and_sees_every_change() -> None:
    def scene(young: float = 1e5, force: Any = None, pin: int = 0) -> Scene:
        s = Scene(gravity=(0.0, 0.0, -9.81))
        body = s.add_body(gel.mesh.box(size=(0.2, 0.1, 0.1)), gel.Material(young=young, poisson=0.3))
        s.pin(body, [pin])
        if force is not None:
            s.add_force_callback(force)
        return s

    base = scene().build().fingerprint
    assert base is not None and base == scene().build().fingerprint
    # The same in another process (no hashing of addresses or of Python's salted hashes).
    child = subprocess.run(
        [
            sys.executable,
            "-c",
            "import gelatina as gel; from gelatina.scene import Scene\n"
            "s = Scene(gravity=(0.0, 0.0, -9.81))\n"
            "b = s.add_body(gel.mesh.box(size=(0.2, 0.1, 0.1)), gel.Material(young=1e5, poisson=0.3))\n"
            "s.pin(b, [0]); print(s.build().fingerprint)",
        ],
        capture_output=True,
        text=True,
        timeout=RUN_SECONDS,
    )
    assert child.stdout.strip() == base, child.stderr
    assert scene(young=1e5 * (1 + 1e-15)).build().fingerprint != base
    assert scene(pin=1).build().fingerprint != base

    def push(t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.zeros_like(x)

    def pull(t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.ones_like(x)

    with_push, with_pull = scene(force=push).build().fingerprint, scene(force=pull).build().fingerprint
    assert len({base, with_push, with_pull}) == 3

    # Callables that are not plain functions: by what they carry.
    import functools

    def scaled(t: float, x: np.ndarray, v: np.ndarray, k: float = 1.0) -> np.ndarray:
        return k * np.ones_like(x)

    class Field:
        def __init__(self, k: float) -> None:
            self.k = k

        def force(self, t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
            return self.k * np.ones_like(x)

    prints = {
        scene(force=f).build().fingerprint
        for f in (
            functools.partial(scaled, k=1.0),
            functools.partial(scaled, k=2.0),
            Field(1.0).force,
            Field(2.0).force,
        )
    }
    assert len(prints) == 4
    assert scene(force=Field(1.0).force).build().fingerprint == scene(force=Field(1.0).force).build().fingerprint


def test_a_file_without_a_whole_checkpoint_starts_again_in_place(tmp_path: Path) -> None:
    # Both slots damaged (or a run killed before its first checkpoint): the resume starts the run
    # again in the same file, and still ends with the uninterrupted run's recording.
    scene, whole, killed = whole_and_killed(tmp_path, 0.5, 12)
    with h5py.File(killed, "r+", libver="latest") as f:
        f["resume/slots"][:, 2] += np.uint64(1)  # every checksum wrong
    rec = Scene.from_toml(scene).simulate(resume=killed, duration=0.5)
    assert rec.complete and "resumed_after_frame" not in rec.stats
    with h5py.File(whole, "r") as fa, h5py.File(killed, "r") as fb:
        for name in ("frames/positions", "frames/velocities", "energy/total", "contacts/force"):
            assert np.array_equal(fa[name][()], fb[name][()]), name


def test_a_static_solve_resumes_by_solving_again(tmp_path: Path) -> None:
    scene = Scene.from_toml(EXAMPLES / "torus.toml")
    out = tmp_path / "static.h5"
    first = scene.simulate(output=out, static=True)
    stamp = out.stat().st_mtime_ns
    again = scene.simulate(resume=out, static=True)
    assert again.complete and np.array_equal(first.positions, again.positions)
    assert out.stat().st_mtime_ns == stamp  # complete: left as it is
