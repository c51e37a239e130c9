"""``gelatina plot``: the energy audit and the step-size history of a recording, as a PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gelatina.errors import GelatinaError
from gelatina.recording import Recording

__all__ = ["plot_recording"]

#: Figure size [inches] and resolution [dots per inch] of the PNG.
FIGURE_SIZE = (9.0, 7.0)
FIGURE_DPI = 120


def plot_recording(recording: Recording, path: Path) -> Path:
    """Draws the energy audit (kinetic, elastic, gravitational change, dissipated, balance) and the
    step size over time into a PNG at `path`."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise GelatinaError(
            "plotting needs the optional package 'matplotlib': install it with "
            "`.venv/bin/pip install 'gelatina[plot]'` (or `pip install matplotlib`)"
        ) from None
    if recording.frame_count == 0:
        raise GelatinaError("the recording has no frames to plot")
    t = recording.times
    e = recording.energy
    fig, (top, middle, bottom) = plt.subplots(3, 1, figsize=FIGURE_SIZE, sharex=True, height_ratios=(3, 1.2, 1.5))
    top.plot(t, e.kinetic, label="kinetic")
    top.plot(t, e.elastic, label="elastic")
    top.plot(t, e.gravitational - e.gravitational[0], label="gravitational (change)")
    top.plot(t, e.dissipated, label="dissipated by viscosity")
    top.plot(t, e.total - e.total[0], "k--", label="balance: total − initial")
    top.set_ylabel("energy [J]")
    top.legend(loc="best", fontsize="small")
    top.grid(alpha=0.3)
    top.set_title(f"{recording.path.name if recording.path else 'recording'}: energy audit")
    middle.plot(t, e.drift / max(e.scale, np.finfo(float).tiny), color="k")
    middle.set_ylabel("drift / energy\nexchanged")
    middle.grid(alpha=0.3)
    steps = recording.frame_step_size
    bottom.semilogy(t[1:], steps[1:], ".-", ms=3)
    bottom.set_ylabel("step size [s]")
    bottom.set_xlabel("time [s]")
    bottom.grid(alpha=0.3, which="both")
    bottom.set_title("last accepted step before each frame", fontsize="small")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=FIGURE_DPI)
    plt.close(fig)
    return path
