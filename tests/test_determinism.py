"""The same scene gives the same recording, bit for bit, run after run and for any number of
threads: every parallel reduction adds in a fixed order (docs/ARCHITECTURE.md, "Determinism")."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

#: A box above the engine's parallel threshold (4,096 tets): 16 × 8 × 8 cubes of 6 tets.
RUN_SCRIPT = """
import sys, gelatina as gel
scene = gel.Scene()
scene.add_plane((0, 0, 0), (0, 0, 1), friction=0.5)
soft = gel.Material("neo-hookean", young=1e5, poisson=0.3, shear_viscosity=5.0)
box = scene.add_body(gel.mesh.box(size=(1.0, 0.5, 0.5), cells=(16, 8, 8)), soft, position=(0, 0, 0.26),
                     angular_velocity=(0.5, 0.3, 0.0))
integrator = sys.argv[2]
options = dict(fixed_step=1 / 60) if integrator == "implicit-euler" else dict(rtol=1e-4)
scene.simulate(duration=0.08, fps=60, integrator=integrator, output=sys.argv[1], store_energy_density=True, **options)
"""
#: Summary attributes that measure the machine, not the run.
TIMING_KEYS = ("wall_time", "collision_seconds", "newton_seconds", "barrier_contact")


def record(out: Path, integrator: str, threads: int) -> None:
    env = os.environ | {"RAYON_NUM_THREADS": str(threads)}
    r = subprocess.run(
        [sys.executable, "-c", RUN_SCRIPT, str(out), integrator], env=env, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr


def contents(path: Path) -> dict[str, bytes]:
    """Every dataset's bytes and every attribute (timings left out)."""
    out: dict[str, bytes] = {}
    with h5py.File(path, "r") as f:

        def visit(name: str, obj: object) -> None:
            if isinstance(obj, h5py.Dataset):
                value = obj[()]
                # Strings come back as object arrays (pointers): compare their text.
                out[name] = repr(value.tolist()).encode() if value.dtype.kind == "O" else value.tobytes()

        f.visititems(visit)
        for group in (f, f["summary"]):
            for key, value in group.attrs.items():
                if key not in TIMING_KEYS:
                    out[f"{group.name}@{key}"] = repr(value).encode()
    return out


@pytest.mark.parametrize("integrator", ["rkf45", "implicit-euler"])
def test_recordings_are_identical_run_after_run_and_for_any_thread_count(tmp_path: Path, integrator: str) -> None:
    runs = {}
    for label, threads in (("1 thread", 1), ("2 threads", 2), ("2 threads again", 2), ("4 threads", 4)):
        path = tmp_path / f"{label.replace(' ', '_')}.h5"
        record(path, integrator, threads)
        runs[label] = contents(path)
    reference = runs["1 thread"]
    assert len(reference) > 30
    for label, data in runs.items():
        differing = sorted(k for k in reference if data.get(k) != reference[k])
        assert not differing, f"{integrator}, {label}: differs from 1 thread in {differing}"
