"""The documentation's code runs: every Python block of the site's getting-started page and
tutorials is executed as written (in a scratch folder), so a page cannot teach an API that
changed."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BLOCK = re.compile(r"```python\n(.*?)```", re.DOTALL)
#: The pages that teach with Python code (the others show commands, run by their own tests).
PAGES = [
    p
    for p in [ROOT / "docs" / "getting-started.md", *sorted((ROOT / "docs" / "tutorials").glob("*.md"))]
    if BLOCK.search(p.read_text(encoding="utf-8"))
]


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_the_python_blocks_of_a_page_run(page: Path, tmp_path: Path) -> None:
    blocks = BLOCK.findall(page.read_text(encoding="utf-8"))
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        namespace: dict[str, object] = {}
        for block in blocks:
            exec(compile(block, str(page), "exec"), namespace)  # the page's code, as a reader runs it
    finally:
        os.chdir(cwd)
