"""Ctrl-C and SIGTERM during a run: the first finishes the frame in progress and stops cleanly,
the second stops at once.

While a run is interruptible the engine advances on a worker thread and the main thread waits
for it in short slices, so Python's signal handlers run at once even while a frame takes long.
The first SIGINT or SIGTERM only asks the run to stop after the frame in progress (the run
loop then closes the recording marked "interrupted") and restores the default action of both
signals: a second one ends the process immediately, like SIGKILL, leaving every frame written
before it readable (frames are flushed one by one, their time written last).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout
from contextlib import contextmanager
from types import FrameType
from typing import Any

__all__ = ["Interruption", "RunInterrupted", "interruptible"]

#: The signals that stop a run.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: How often the waiting main thread wakes to let signal handlers run [s].
WAIT_SLICE_SECONDS = 0.05


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by SIGINT or SIGTERM after finishing a frame; its recording (if any) is
    closed, marked interrupted, with every frame up to ``time``."""

    def __init__(self, signal_name: str, frames: int, time: float, output: str | None) -> None:
        self.signal_name, self.frames, self.time, self.output = signal_name, frames, time, output
        where = (
            f"; {output} holds them, marked interrupted: go on with Scene.simulate(..., resume={str(output)!r}) "
            f"or gelatina run SCENE --resume {output}"
            if output
            else ""
        )
        super().__init__(f"{signal_name}: the run stopped after {frames} frames (t = {time:g} s){where}")


class Interruption:
    """Whether a stop was asked, and by which signal; runs the engine's calls so that it is heard."""

    def __init__(self, executor: ThreadPoolExecutor | None) -> None:
        self.signal_name: str | None = None
        self._executor = executor

    @property
    def requested(self) -> bool:
        return self.signal_name is not None

    def call(self, fn: Callable[[], Any]) -> Any:
        """fn() on the worker thread (when signals are handled), waited for in slices."""
        if self._executor is None:
            return fn()
        future = self._executor.submit(fn)
        while True:
            try:
                return future.result(timeout=WAIT_SLICE_SECONDS)
            except FutureTimeout:
                continue


@contextmanager
def interruptible() -> Iterator[Interruption]:
    """Handles SIGINT and SIGTERM for the block (only from the main thread, where Python
    delivers signals; elsewhere the block runs as it is)."""
    if threading.current_thread() is not threading.main_thread():
        yield Interruption(None)
        return
    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="gelatina-run") as executor:
        state = Interruption(executor)

        def ask_to_stop(signum: int, _frame: FrameType | None) -> None:
            state.signal_name = signal.Signals(signum).name
            # A second signal ends the process at once (the default action).
            for s in STOP_SIGNALS:
                signal.signal(s, signal.SIG_DFL)

        for s in STOP_SIGNALS:
            signal.signal(s, ask_to_stop)
        try:
            yield state
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler if handler is not None else signal.SIG_DFL)
