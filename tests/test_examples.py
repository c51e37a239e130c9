"""Every example scene runs headless, whole, as a test."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import gelatina as gel
from conftest import EXAMPLES


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_example_runs(path: Path, tmp_path: Path) -> None:
    scene = gel.Scene.from_toml(path)
    s = scene.settings
    rec = scene.simulate(
        s.get("duration", 1.0),
        s.get("fps", 60.0),
        integrator=s.get("integrator", "rkf45"),
        rtol=s.get("rtol", 1e-6),
        atol=s.get("atol", 1e-9),
        output=tmp_path / "out.h5",
    )
    assert rec.complete
    assert rec.frame_count == int(np.floor(s.get("duration", 1.0) * s.get("fps", 60.0) + 1e-9)) + 1
    assert np.all(np.isfinite(rec.positions))
    assert rec.energy.relative_drift < 1e-3
