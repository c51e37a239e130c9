"""The playback clock: which frame to show, given wall time, speed, looping and the controls.
Kept apart from the user interface so it can be tested on its own."""

from __future__ import annotations

import math
from dataclasses import dataclass

from gelatina.errors import GelatinaError

__all__ = ["Player"]


@dataclass
class Player:
    """Plays `frame_count` frames at `fps`; `speed` 1 is real time."""

    frame_count: int
    fps: float
    speed: float = 1.0
    loop: bool = True
    playing: bool = False
    #: Playback position [s of recording time since frame 0].
    clock: float = 0.0

    def __post_init__(self) -> None:
        if self.frame_count < 1:
            raise GelatinaError("the recording has no frames to play")
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise GelatinaError(f"the recording's frame rate {self.fps} is invalid")

    @property
    def frame(self) -> int:
        """The frame to show now."""
        return min(self.frame_count - 1, math.floor(self.clock * self.fps + 1e-9))

    @property
    def duration(self) -> float:
        return (self.frame_count - 1) / self.fps

    def tick(self, wall_seconds: float) -> int:
        """Advances by `wall_seconds` of wall time when playing; returns the frame to show."""
        if self.playing and self.frame_count > 1:
            self.clock += wall_seconds * self.speed
            if self.clock > self.duration:
                if self.loop:
                    self.clock %= self.duration + 1 / self.fps
                else:
                    self.clock = self.duration
                    self.playing = False
        return self.frame

    def seek(self, frame: int) -> int:
        """Jumps to `frame` (clamped)."""
        self.clock = max(0, min(self.frame_count - 1, int(frame))) / self.fps
        return self.frame

    def step(self, frames: int) -> int:
        """Steps `frames` forward (negative: back) and pauses."""
        self.playing = False
        return self.seek(self.frame + frames)
