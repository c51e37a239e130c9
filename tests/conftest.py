"""Shared fixtures: paths to the project's examples and to the shared test data."""

from __future__ import annotations

from pathlib import Path

import pytest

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
