"""Shared fixtures: paths to the project's examples and to the shared test data."""

from __future__ import annotations

import socket
from collections.abc import Callable
from pathlib import Path

import pytest

import gelatina as gel

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
#: Real test data nobody on the project wrote (see ../shared/data/README.md).
SHARED_DATA = ROOT.parent / "shared" / "data"


@pytest.fixture
def shared_meshes() -> Path:
    path = SHARED_DATA / "meshes"
    if not path.is_dir():
        pytest.fail(f"shared test data missing at {path}: tests need ../shared/data beside the project")
    return path


@pytest.fixture(scope="session")
def example_run(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], gel.Recording]:
    """Runs an example whole, with its scene file's settings, at most once per test session
    (several tests check the same run), writing its recording to a temporary file."""
    runs: dict[str, gel.Recording] = {}

    def run(name: str) -> gel.Recording:
        if name not in runs:
            scene = gel.Scene.from_toml(EXAMPLES / name)
            s = scene.settings
            runs[name] = scene.simulate(
                s.get("duration", 1.0),
                s.get("fps", 60.0),
                integrator=s.get("integrator", "rkf45"),
                rtol=s.get("rtol", 1e-6),
                atol=s.get("atol", 1e-9),
                output=tmp_path_factory.mktemp("example") / "out.h5",
            )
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
