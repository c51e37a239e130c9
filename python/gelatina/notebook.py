"""What Jupyter shows of gelatina's objects: HTML summaries of scenes, recordings and sweeps
(their ``_repr_html_``), and the progress of a run in a notebook cell.

Plain HTML with the values escaped, no scripts and no widgets: it renders in JupyterLab,
classic Notebook, VS Code and in the documentation site's rendered notebooks alike.
"""

from __future__ import annotations

import html
import time
from collections.abc import Iterable, Sequence
from types import TracebackType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from gelatina.recording import Recording
    from gelatina.scene import Scene
    from gelatina.sweeps import SweepResult

__all__ = ["NotebookProgress", "SweepProgress", "in_notebook", "recording_html", "scene_html", "sweep_html"]

#: The notebook's progress line is redrawn at most this often [s] (each redraw is a message to
#: the browser).
REDRAW_SECONDS = 0.25
#: Rows of a sweep's table shown inline (the rest are in its summary files).
SWEEP_ROWS_SHOWN = 50


def in_notebook() -> bool:
    """Whether this runs in a Jupyter kernel (where IPython's display reaches a browser)."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


def _table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_shown(v))}</td>" for v in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _shown(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, tuple | list):
        return "(" + ", ".join(_shown(x) for x in v) + ")"
    return str(v)


def _fields(pairs: Iterable[tuple[str, Any]]) -> str:
    rows = "".join(
        f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
        f"<td style='text-align:left'>{html.escape(_shown(v))}</td></tr>"
        for k, v in pairs
    )
    return f"<table>{rows}</table>"


def scene_html(scene: Scene) -> str:
    """A scene's bodies (vertices, tets, materials, pins), its colliders and interactions, and
    the settings :meth:`Scene.simulate` runs with."""
    s = scene.settings
    bodies = _table(
        ("body", "vertices", "tets", "materials", "pinned", "collides"),
        (
            (
                b.name,
                b.mesh.vertex_count,
                b.mesh.tet_count,
                ", ".join(f"{n} ({m.model}, E = {m.young:.3g} Pa)" for n, m in b.materials.items()),
                len(b.pinned),
                "yes" if b.collide else "no",
            )
            for b in scene.bodies
        ),
    )
    parts = [
        ("gravity [m/s²]", scene.gravity),
        ("planes, obstacles", f"{len(scene.planes)}, {len(scene.obstacles)}"),
        ("constraints, prescribed paths", f"{len(scene.constraints)}, {len(scene.prescriptions)}"),
        ("forces, springs, impulses", f"{len(scene.point_forces)}, {len(scene.springs)}, {len(scene.impulses)}"),
        ("runs", f"{s.duration:g} s at {s.fps:g} fps, {s.integrator}, rtol {s.rtol:g}, atol {s.atol:g}"),
    ]
    return f"<div><b>gelatina.Scene</b> with {len(scene.bodies)} bodies{bodies}{_fields(parts)}</div>"


def recording_html(rec: Recording) -> str:
    """A recording's file, frames, integrator, bodies and run summary."""
    st = rec.stats
    frames = rec.frame_count
    parts: list[tuple[str, Any]] = [
        ("file", rec.path or "in memory"),
        ("frames", f"{frames} at {rec.fps:g} fps" + (f", t = 0 … {rec.times[-1]:g} s" if frames else "")),
        ("integrator", f"{rec.attrs.get('integrator', '')}, rtol {float(rec.attrs.get('rtol', 0.0)):g}"),
        ("bodies", ", ".join(b.name for b in rec.bodies)),
        ("vertices, tets", f"{rec.rest_positions.shape[0]}, {rec.tets.shape[0]}"),
    ]
    if "steps" in st:
        parts.append(("steps (rejected)", f"{st['steps']} ({st.get('rejected', 0)})"))
    if "wall_time" in st:
        parts.append(("wall time [s]", float(st["wall_time"])))
    if "audit_relative_drift" in st:
        parts.append(("energy audit drift", f"{float(st['audit_relative_drift']):.2e} of the energy exchanged"))
    return f"<div><b>gelatina.Recording</b>{_fields(parts)}<small>rec.show() plays it here</small></div>"


def sweep_html(result: SweepResult) -> str:
    """A sweep's runs: parameters, status, counts and metrics, one row per run."""
    from gelatina.sweeps.summary import columns

    names = [c for c in columns(result.parameters, result.rows) if c not in ("recording", "error")]
    rows = [[row.get(c, "") for c in names] for row in result.rows[:SWEEP_ROWS_SHOWN]]
    more = len(result.rows) - len(rows)
    tail = f"<small>{more} more runs in {html.escape(str(result.folder))}/summary.csv</small>" if more > 0 else ""
    failed = len(result.failed)
    return (
        f"<div><b>gelatina sweep</b> of {len(result.rows)} runs ({failed} failed) in "
        f"{html.escape(str(result.folder))}{_table(names, rows)}{tail}</div>"
    )


class NotebookProgress:
    """A run's progress in a notebook cell: a bar of simulated time, the steps and the current
    step size, redrawn in place (IPython's display handles) at most every REDRAW_SECONDS."""

    def __init__(self, duration: float) -> None:
        self.duration = duration
        self._handle: Any = None
        self._last = 0.0
        self._line = self._html(0.0, 0, "—")

    def _html(self, t: float, steps: int, h: str) -> str:
        return (
            f"<progress value='{t:.6g}' max='{self.duration:.6g}' style='width:40%'></progress> "
            f"<code>t = {t:.3f} / {self.duration:.3f} s, {steps} steps, h = {html.escape(h)}</code>"
        )

    def __enter__(self) -> NotebookProgress:
        from IPython.display import HTML, display

        self._handle = display(HTML(self._line), display_id=True)  # type: ignore[no-untyped-call]
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None, tb: TracebackType | None) -> None:
        self._draw()

    def _draw(self) -> None:
        from IPython.display import HTML

        if self._handle is not None:
            self._handle.update(HTML(self._line))  # type: ignore[no-untyped-call]

    def __call__(self, frame: int, frame_count: int, t: float, stats: dict[str, float]) -> None:
        self._line = self._html(t, int(stats["steps"]), f"{stats['last_step']:.2e} s")
        now = time.monotonic()
        if now - self._last >= REDRAW_SECONDS or frame == frame_count - 1:
            self._last = now
            self._draw()


class SweepProgress:
    """A sweep's progress in a notebook cell: runs done of the total and how many failed, with
    the last finished run's parameters, redrawn in place as each run finishes."""

    def __init__(self) -> None:
        from IPython.display import HTML, display

        self._handle: Any = display(HTML("<code>sweep: starting</code>"), display_id=True)  # type: ignore[no-untyped-call]
        self._failed = 0

    def __call__(self, row: dict[str, Any], done: int, total: int) -> None:
        from IPython.display import HTML

        self._failed += row.get("status") != "complete"
        shown = ", ".join(f"{k}={_shown(v)}" for k, v in row.items() if "." in k)
        self._handle.update(
            HTML(  # type: ignore[no-untyped-call]
                f"<progress value='{done}' max='{total}' style='width:40%'></progress> "
                f"<code>{done} / {total} runs, {self._failed} failed; last: run {row.get('run')} "
                f"{html.escape(shown)}</code>"
            )
        )
