"""Exceptions raised by gelatina. Every message says what was wrong, where, and what is valid."""

from __future__ import annotations

from gelatina._core import GelatinaError

__all__ = ["DamagedRecordingError", "GelatinaError", "RecordingError", "SceneError"]


class SceneError(GelatinaError):
    """A scene file or scene description is invalid; the message names the file, key path and line."""


class RecordingError(GelatinaError):
    """A recording file is missing, truncated, or not a gelatina recording."""


class DamagedRecordingError(RecordingError):
    """A recording to resume whose structure cannot be read (a writer killed while HDF5 wrote its
    metadata): nothing in it can be trusted to go on from."""
