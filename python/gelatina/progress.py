"""Progress bar of a run: simulated time, steps (and Newton iterations for implicit methods),
current step size and ETA; and the display a run gets by default (:func:`automatic`)."""

from __future__ import annotations

from types import TracebackType
from typing import TYPE_CHECKING

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

if TYPE_CHECKING:
    from gelatina.notebook import NotebookProgress

__all__ = ["RunProgress", "automatic"]


class RunProgress:
    """A rich progress bar fed one call per frame; a no-op when disabled."""

    def __init__(self, console: Console, duration: float, *, enabled: bool = True) -> None:
        self.duration = duration
        self.enabled = enabled
        self._progress = Progress(
            TextColumn("t = {task.completed:.3f} / {task.total:.3f} s"),
            BarColumn(),
            TextColumn("{task.fields[steps]} steps{task.fields[newton]}, h = {task.fields[h]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=console,
            transient=False,
            disable=not enabled,
        )
        self._task = self._progress.add_task("run", total=duration, steps=0, newton="", h="—")

    def __enter__(self) -> RunProgress:
        self._progress.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None, tb: TracebackType | None) -> None:
        self._progress.stop()

    def __call__(self, frame: int, frame_count: int, t: float, stats: dict[str, float]) -> None:
        iterations = int(stats.get("newton_iterations", 0))
        newton = f" ({iterations} Newton iterations)" if iterations else ""
        self._progress.update(
            self._task, completed=t, steps=int(stats["steps"]), newton=newton, h=f"{stats['last_step']:.2e} s"
        )


def automatic(duration: float) -> NotebookProgress | RunProgress | None:
    """The progress display a run gets by default: a bar in the cell in a Jupyter notebook, a
    rich bar on standard error in a terminal, none otherwise (scripts with their output
    redirected, tests, workers)."""
    import sys

    from gelatina.notebook import NotebookProgress, in_notebook

    if in_notebook():
        return NotebookProgress(duration)
    if sys.stderr.isatty():
        return RunProgress(Console(stderr=True), duration)
    return None
