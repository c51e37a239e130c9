"""The engine's names for every choice and the valid range of every user-set scalar, defined
once in the engine (``crates/gelatina/src/vocabulary.rs``, ``limits.rs``) and used here by the
Python API, the scene file and the command line alike."""

from __future__ import annotations

import math
from dataclasses import dataclass

from gelatina import _core

__all__ = [
    "AUTO_INTEGRATOR",
    "CONTACT_INTEGRATOR",
    "IMPACTS",
    "INTEGRATORS",
    "INTEGRATOR_CHOICES",
    "INTERPOLATIONS",
    "LINEAR_SOLVERS",
    "MASS_KINDS",
    "MASS_SOLVERS",
    "MATERIALS",
    "RANGES",
    "Range",
]

_V = _core.VOCABULARIES
#: Time integrators: explicit ``rkf45``, ``dopri5``; implicit ``implicit-euler``, ``bdf2`` (fixed
#: steps) and ``tr-bdf2`` (steps chosen by rtol/atol).
INTEGRATORS: tuple[str, ...] = tuple(_V["integrators"])
#: The run settings' default: the engine picks the integrator from the scene (see
#: :meth:`gelatina.RunSettings.resolved`).
AUTO_INTEGRATOR = "auto"
#: What ``auto`` picks for a scene with contact: the implicit barrier method, one step per frame.
CONTACT_INTEGRATOR = "implicit-euler"
#: Every name a scene file, the command line and ``Scene.simulate`` accept.
INTEGRATOR_CHOICES: tuple[str, ...] = (AUTO_INTEGRATOR, *INTEGRATORS)
#: How implicit methods solve Newton's linear systems.
LINEAR_SOLVERS: tuple[str, ...] = tuple(_V["linear_solvers"])
#: How keyframed paths are interpolated: "linear" (rate jumps at keys) or "smooth" (C¹ cubic,
#: at rest at the first and last key).
INTERPOLATIONS: tuple[str, ...] = tuple(_V["interpolations"])
#: How a body's impacts act: on the touching vertices or on its rigid motion.
IMPACTS: tuple[str, ...] = tuple(_V["impacts"])
#: Mass matrices.
MASS_KINDS: tuple[str, ...] = tuple(_V["mass_kinds"])
#: How the consistent mass is solved.
MASS_SOLVERS: tuple[str, ...] = tuple(_V["mass_solvers"])
#: Elastic models.
MATERIALS: tuple[str, ...] = tuple(_V["materials"])


@dataclass(frozen=True)
class Range:
    """An interval of valid values; either end open or closed, possibly infinite."""

    lo: float
    hi: float
    lo_open: bool
    hi_open: bool
    #: What is valid, in words (for messages).
    allowed: str

    def __contains__(self, value: float) -> bool:
        above = value > self.lo if self.lo_open else value >= self.lo
        below = value < self.hi if self.hi_open else value <= self.hi
        return above and below and (math.isfinite(value) or (value == self.hi and not self.hi_open))


#: Every named range of the engine: "rtol", "atol", "max_step", "fixed_step", "duration", "fps",
#: "young", "poisson", "modulus", "density", "viscosity", "friction", "restitution".
RANGES: dict[str, Range] = {name: Range(*r) for name, r in _core.RANGES.items()}
