"""Shared fixtures: paths to the project's examples and to the shared test data."""

from __future__ import annotations

import os
import socket
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import gelatina as gel

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
#: Real test data nobody on the project wrote (see ../shared/data/README.md).
SHARED_DATA = ROOT.parent / "shared" / "data"
#: Set (to 1) where the shared data must be present: `.ci/run` sets it, so CI fails when the data
#: goes missing, while a clone from a public host (which never has it) skips those tests.
REQUIRE_SHARED_DATA = "GELATINA_REQUIRE_SHARED_DATA"


def shared_data(*parts: str) -> Path:
    """The path of the shared test data under ../shared/data; where it is absent, the test skips
    with a reason (or fails, where $GELATINA_REQUIRE_SHARED_DATA is set)."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        message = (
            f"needs the project's shared test data at {path}: check the project out beside its shared/ "
            "folder (../shared/data, see docs/ARCHITECTURE.md, 'Test data')"
        )
        if os.environ.get(REQUIRE_SHARED_DATA, "") not in ("", "0"):
            pytest.fail(f"{message}; ${REQUIRE_SHARED_DATA} is set, so this data is required here")
        pytest.skip(message)
    return path


@pytest.fixture
def shared_meshes() -> Path:
    return shared_data("meshes")


@pytest.fixture(scope="session")
def example_run(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], gel.Recording]:
    """Runs an example whole, with its scene file's settings, at most once per test session
    (several tests check the same run), writing its recording to a temporary file — or, where
    ``GELATINA_EXAMPLE_RECORDINGS`` names a folder (scripts/test.sh), to NAME.h5 there, which
    the documentation's gallery then renders instead of running every example again."""
    runs: dict[str, gel.Recording] = {}
    keep = os.environ.get("GELATINA_EXAMPLE_RECORDINGS")

    def run(name: str) -> gel.Recording:
        if name not in runs:
            scene = gel.Scene.from_toml(EXAMPLES / name)
            if keep:
                Path(keep).mkdir(parents=True, exist_ok=True)
                output = Path(keep) / Path(name).with_suffix(".h5").name
            else:
                output = tmp_path_factory.mktemp("example") / "out.h5"
            runs[name] = scene.simulate(output=output, overwrite=True)
        return runs[name]

    return run


def hanging_torus_scene() -> gel.Scene:
    """The paper's torus (E = 1e5 Pa, ν = 0.3), vertex 0 at the origin and pinned."""
    scene = gel.Scene()
    body = scene.add_body(gel.mesh.torus(), gel.Material(young=1e5, poisson=0.3), name="torus", position=(-1.3, 0, 0))
    scene.pin(body, [0])
    return scene


def free_port() -> int:
    """A TCP port on the loopback interface that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def surface_groups(rec: gel.Recording) -> np.ndarray:
    """Body index of each surface triangle of a recording (for the exact intersection check)."""
    starts = np.array([b.vertex_start for b in rec.bodies])
    return np.searchsorted(starts, rec.surface_faces[:, 0], side="right") - 1


#: A soft box on three pins swinging: with fps 200 each frame takes a few milliseconds, so a run
#: signalled or killed is mid-flight (docs/reliability.md's tests).
SWINGING_BOX = """
[simulation]
duration = {duration}
fps = {fps}
rtol = 1e-7
atol = 1e-10
integrator = "rkf45"

[materials.soft]
young = {young}
poisson = 0.3

[[bodies]]
name = "box"
material = "soft"
mesh = {{ primitive = "box", size = [2.0, 1.0, 1.0], cells = [8, 4, 4] }}
pin = [0, 9, 45]
"""


def swinging_box(path: Path, *, duration: float = 1000.0, fps: float = 200.0, young: float = 1e5) -> Path:
    """Writes the swinging box's scene file at `path`; returns it."""
    path.write_text(SWINGING_BOX.format(duration=duration, fps=fps, young=young))
    return path
