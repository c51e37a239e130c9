"""Exceptions raised by gelatina. Every message says what was wrong, where, and what is valid."""

from __future__ import annotations

from gelatina._core import GelatinaError

__all__ = ["GelatinaError", "RecordingError", "SceneError"]


class SceneError(GelatinaError):
    """A scene file or scene description is invalid; the message names the file, key path and line."""


class RecordingError(GelatinaError):
    """A recording file is missing, truncated, or not a gelatina recording."""
