"""Notebooks: the HTML summaries Jupyter shows, the inline player (rec.show()) drawn in a real
browser, a run's progress in a cell, and the three notebooks of the documentation executed with a
real Jupyter kernel (nbclient)."""

from __future__ import annotations

import base64
import re
import shutil
import subprocess
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

import gelatina as gel
from gelatina.viewer.server import BODY_COLOURS

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ("first_scene", "your_own_mesh", "a_sweep")
#: A cell of a notebook may take this long [s] (the mesh tetrahedralization, the sweep).
CELL_TIMEOUT_SECONDS = 600


@pytest.fixture(scope="module")
def torus(tmp_path_factory: pytest.TempPathFactory) -> gel.Recording:
    path = tmp_path_factory.mktemp("nb") / "torus.h5"
    scene = gel.Scene.from_toml(ROOT / "examples" / "torus.toml")
    scene.simulate(duration=0.5, output=path)
    return gel.load(path)


def test_scenes_recordings_and_sweeps_show_escaped_html_summaries(torus: gel.Recording, tmp_path: Path) -> None:
    scene = gel.Scene()
    scene.add_body(gel.mesh.single_tet(), gel.Material(young=1e5, poisson=0.3), name="<tag>")
    page = scene._repr_html_()
    assert "&lt;tag&gt;" in page and "<tag>" not in page and "4</td>" in page  # 4 vertices
    page = torus._repr_html_()
    assert "31 at 60 fps" in page and "torus" in page and "energy audit drift" in page
    result = gel.sweep(
        ROOT / "examples" / "torus.toml",
        {"simulation.duration": [0.05, 0.1]},
        output=tmp_path / "s",
        workers=1,
    )
    page = result._repr_html_()
    assert "2 runs (0 failed)" in page and page.count("<tr>") == 3  # a header and two rows


def test_show_embeds_the_frames_in_a_page_a_browser_draws(torus: gel.Recording, tmp_path: Path) -> None:
    player = torus.show(max_frames=10)
    assert player.recording_frames == 31 and player.frames == 8  # every fourth frame: 0, 4, …, 28
    payload = re.search(r'__VISER_EMBED_DATA__="([A-Za-z0-9+/=]+)"', player.page)
    assert payload is not None and len(base64.b64decode(payload.group(1))) > 1000
    assert player._repr_html_().startswith("<iframe srcdoc=")
    page = player.save(tmp_path / "torus.html")
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("the browser check needs Debian's chromium (scripts/test.sh installs it)")
    from test_viewer_browser import CHROMIUM_FLAGS

    shot = tmp_path / "shot.png"
    subprocess.run(
        [
            chromium,
            *CHROMIUM_FLAGS,
            "--window-size=640,400",
            "--virtual-time-budget=4000",
            f"--screenshot={shot}",
            page.as_uri(),
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    image = iio.imread(shot)[..., :3].astype(int)
    # The torus is drawn in its colour (shaded: within a band around it).
    colour = np.array(BODY_COLOURS[0])
    close = np.abs(image - colour).max(axis=-1) < 60
    assert close.sum() > 1000, f"{close.sum()} pixels of the torus's colour"


def _execute(name: str, folder: Path) -> object:
    import nbclient
    import nbformat

    book = nbformat.read(folder / f"{name}.ipynb", as_version=4)
    nbclient.NotebookClient(
        book, timeout=CELL_TIMEOUT_SECONDS, kernel_name="python3", resources={"metadata": {"path": str(folder)}}
    ).execute()
    return book


@pytest.fixture(scope="module")
def notebook_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The notebooks where they live relative to the examples (docs/notebooks), in a scratch
    copy so that what they write stays out of the checkout."""
    root = tmp_path_factory.mktemp("notebooks")
    (root / "examples").symlink_to(ROOT / "examples")
    shutil.copytree(ROOT / "docs" / "notebooks", root / "docs" / "notebooks")
    return root / "docs" / "notebooks"


def _outputs(book: object, kind: str) -> list[str]:
    out = []
    for cell in book.cells:  # type: ignore[attr-defined]
        for o in cell.get("outputs", []):
            if kind == "stream" and o["output_type"] == "stream":
                out.append(o["text"])
            elif kind in o.get("data", {}):
                out.append(o["data"][kind])
    return out


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_the_documentation_notebooks_run(name: str, notebook_folder: Path) -> None:
    pytest.importorskip("nbclient", reason="the notebooks run with nbclient and ipykernel (dev dependencies)")
    book = _execute(name, notebook_folder)
    html = "\n".join(_outputs(book, "text/html"))
    # Errors raise in execute(); nothing went to stderr either (warnings, banners).
    assert not [o for c in book.cells for o in c.get("outputs", []) if o.get("name") == "stderr"]  # type: ignore[attr-defined]
    if name == "first_scene":
        assert "<b>gelatina.Scene</b>" in html and "<b>gelatina.Recording</b>" in html
        assert "<progress value='1' max='1'" in html  # the run's progress, drawn to the end
        assert "<iframe srcdoc=" in html
    elif name == "your_own_mesh":
        assert "implicit-euler lowest point" in "".join(_outputs(book, "stream"))
        assert "<iframe srcdoc=" in html
    else:
        assert "6 runs (0 failed)" in html
        assert "image/png" in {k for c in book.cells for o in c.get("outputs", []) for k in o.get("data", {})}  # type: ignore[attr-defined]
