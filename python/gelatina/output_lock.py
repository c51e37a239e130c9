"""One writer per recording: an advisory lock beside the file (``<name>.lock``), held while a run
writes it.

The lock is ``flock`` on the lock file, so the operating system releases it when the writing
process ends, however it ends (a killed run leaves no stale lock to clear by hand). Readers
(`gelatina view`, `info`) take no lock: they read the file in HDF5's single-writer/multiple-reader
mode.
"""

from __future__ import annotations

import os
from pathlib import Path

from gelatina.errors import RecordingError

__all__ = ["OutputLock"]

try:
    import fcntl
except ImportError:  # pragma: no cover - not on Linux or macOS: runs are not locked
    fcntl = None  # type: ignore[assignment]


class OutputLock:
    """The lock on writing `path`."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.lock_path = path.with_name(path.name + ".lock")
        self._fd: int | None = None

    def acquire(self) -> None:
        if fcntl is None:
            return
        self.lock_path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 64).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise RecordingError(
                f"{self.path} is being written by another run (process {holder}); wait for it to finish, "
                "or write to another file"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            self.lock_path.unlink(missing_ok=True)
        finally:
            os.close(self._fd)  # closing releases the flock
            self._fd = None
