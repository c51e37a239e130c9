"""Real-time playback of recordings in the browser (viser): ``gelatina view RECORDING``."""

from gelatina.viewer.player import Player

__all__ = ["Player"]
