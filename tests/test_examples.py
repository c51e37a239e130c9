"""Every example scene runs headless, whole, as a test."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import gelatina as gel
from conftest import EXAMPLES


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_example_runs(path: Path, example_run: Callable[[str], gel.Recording]) -> None:
    s = gel.Scene.from_toml(path).settings
    rec = example_run(path.name)
    assert rec.complete
    assert rec.frame_count == int(np.floor(s.duration * s.fps + 1e-9)) + 1
    assert np.all(np.isfinite(rec.positions))
    assert rec.energy.relative_drift < 1e-3
