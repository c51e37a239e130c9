"""One run's settings as one typed value. The defaults are the engine's
(``gelatina._core.RUN_SETTINGS_DEFAULTS``); a scene file's ``[simulation]`` table parses into a
:class:`RunSettings`, :meth:`Scene.simulate` runs with the scene's and takes overrides, and the
command line and the benchmarks replace fields of the same value."""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from gelatina import _core
from gelatina.errors import GelatinaError
from gelatina.vocabulary import AUTO_INTEGRATOR, CONTACT_INTEGRATOR

if TYPE_CHECKING:
    from gelatina.model import Model

__all__ = ["DEFAULTS", "FIXED_STEP_INTEGRATORS", "CollisionParameters", "ContactResponse", "RunSettings", "StepControl"]

_D = _core.RUN_SETTINGS_DEFAULTS
#: Integrators without an error estimate: they take fixed steps (one per frame by default).
FIXED_STEP_INTEGRATORS = ("implicit-euler", "bdf2")
_STEP = _core.STEP_CONTROL_DEFAULTS
_COLLISION = _core.COLLISION_DEFAULTS
_CONTACT = _core.CONTACT_RESPONSE_DEFAULTS


@dataclass(frozen=True)
class StepControl:
    """The adaptive step-size controller's factors (Hairer, Nørsett & Wanner); the defaults are
    the engine's. The next step is ``h · clamp(safety · err^(−1/(q+1)), min_factor, max_factor)``."""

    #: Safety factor on the optimal step estimate, in (0, 1].
    safety: float = _STEP[0]
    #: The step shrinks at most by this factor after a rejection, in (0, 1].
    min_factor: float = _STEP[1]
    #: The step grows at most by this factor after an acceptance, ≥ 1.
    max_factor: float = _STEP[2]
    #: Shrink factor after a stage that inverted a barrier material's tet or was not finite, in (0, 1).
    stage_failure_shrink: float = _STEP[3]

    def __post_init__(self) -> None:
        # The engine's rules, through its run-settings check with every other field at its default.
        try:
            _core.check_run_settings(
                _D["duration"], _D["fps"], _D["integrator"], _D["rtol"], _D["atol"], None, None, self.as_tuple(), None
            )
        except (TypeError, ValueError) as e:
            if isinstance(e, GelatinaError):
                raise
            raise GelatinaError(f"step control: {e}") from None

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (float(self.safety), float(self.min_factor), float(self.max_factor), float(self.stage_failure_shrink))


@dataclass(frozen=True)
class CollisionParameters:
    """How far apart surfaces are kept and when they touch, as fractions of the model's size (the
    diagonal of its bounding box); the defaults are the engine's."""

    #: Separation surfaces keep between them (between bodies and within one).
    thickness_relative: float = _COLLISION[0]
    #: A vertex within this of a plane or obstacle touches it.
    contact_gap_relative: float = _COLLISION[1]
    #: A vertex this far behind an obstacle face is still pushed back out.
    capture_depth_relative: float = _COLLISION[2]

    def __post_init__(self) -> None:
        try:
            _core.check_collision_parameters(*self.as_tuple())
        except (TypeError, ValueError) as e:
            if isinstance(e, GelatinaError):
                raise
            raise GelatinaError(f"collision parameters: {e}") from None

    def as_tuple(self) -> tuple[float, float, float]:
        return (float(self.thickness_relative), float(self.contact_gap_relative), float(self.capture_depth_relative))


@dataclass(frozen=True)
class ContactResponse:
    """How contacts respond; the defaults are the engine's (docs/physics.md §9)."""

    #: Sweeps of projected Gauss–Seidel over the contacts.
    sweeps: int = _CONTACT["sweeps"]
    #: A sweep changing no force by more than this fraction of the largest ends the iteration.
    tolerance: float = _CONTACT["tolerance"]
    #: Normal approach speed [m/s] below which an impact is perfectly inelastic.
    resting_speed: float = _CONTACT["resting_speed"]
    #: A touching vertex approaching a plane or obstacle faster than this [m/s] gets an impulse.
    approach_speed: float = _CONTACT["approach_speed"]
    #: Slip speed [m/s] below which a sliding contact starts sticking.
    stick_speed: float = _CONTACT["stick_speed"]
    #: Slip speed [m/s] above which a sticking contact starts sliding.
    slip_speed: float = _CONTACT["slip_speed"]
    #: Rate [1/s] at which a sticking contact's slip is driven to zero.
    stick_rate: float = _CONTACT["stick_rate"]
    #: Rate [1/s] at which a sliding contact's friction would stop its slip (capped at μ_k f_n).
    slide_rate: float = _CONTACT["slide_rate"]
    #: Drift stabilization of closed contacts: ω [rad/s].
    frequency: float = _CONTACT["frequency"]
    #: Drift stabilization of closed contacts: ζ.
    damping_ratio: float = _CONTACT["damping_ratio"]

    def __post_init__(self) -> None:
        try:
            _core.check_contact_response(self)
        except (TypeError, ValueError) as e:
            if isinstance(e, GelatinaError):
                raise
            raise GelatinaError(f"contact response: {e}") from None


@dataclass(frozen=True)
class RunSettings:
    """How long to simulate, how many frames, with which integrator and tolerances, and what each
    frame stores."""

    #: Simulated seconds.
    duration: float = _D["duration"]
    #: Frames per second (frames at t = k / fps).
    fps: float = _D["fps"]
    #: Time integrator (see :data:`gelatina.vocabulary.INTEGRATORS`), or ``auto`` (the default):
    #: the implicit barrier method where bodies touch anything but themselves, the paper's
    #: ``rkf45`` otherwise (:meth:`resolved`).
    integrator: str = AUTO_INTEGRATOR
    #: Relative tolerance of the local error.
    rtol: float = _D["rtol"]
    #: Absolute tolerance of the local error [m, m/s].
    atol: float = _D["atol"]
    #: Largest step [s] (None: no limit).
    max_step: float | None = _D["max_step"]
    #: Every step of this size [s], the time step dt, no error control (None: adaptive; the
    #: fixed-step implicit methods ``implicit-euler`` and ``bdf2`` then step once per frame).
    fixed_step: float | None = _D["fixed_step"]
    #: Implicit methods: Newton stops when no vertex moves more than this fraction of the
    #: step's error tolerance (τ · (atol + rtol · |v|max)) in an iteration, in (0, 1].
    newton_tolerance: float = _D["newton_tolerance"]
    #: Implicit methods: a stage fails (and the step is retried smaller) after this many Newton
    #: iterations.
    newton_max_iterations: int = _D["newton_max_iterations"]
    #: Implicit methods: how Newton's linear systems are solved: ``auto`` (sparse Cholesky up to
    #: a size, PCG above), ``cholesky`` or ``pcg``.
    linear_solver: str = _D["linear_solver"]
    #: Solve for the static equilibrium instead of the motion (a one-frame recording).
    static: bool = False
    #: Where the recording is written (None: kept in memory).
    output: str | None = None
    #: Whether an existing recording at ``output`` may be replaced (otherwise the run is refused).
    overwrite: bool = False
    #: Whether frames store vertex velocities.
    store_velocities: bool = _D["store_velocities"]
    #: Whether frames store each tet's strain energy density (float32).
    store_energy_density: bool = _D["store_energy_density"]
    #: The step-size controller's factors.
    step_control: StepControl = StepControl()

    def __post_init__(self) -> None:
        try:
            _core.check_run_settings(
                float(self.duration),
                float(self.fps),
                _D["integrator"] if self.integrator == AUTO_INTEGRATOR else str(self.integrator),
                float(self.rtol),
                float(self.atol),
                None if self.max_step is None else float(self.max_step),
                None if self.fixed_step is None else float(self.fixed_step),
                self.step_control.as_tuple(),
                self.implicit_tuple(),
            )
        except (TypeError, ValueError) as e:
            if isinstance(e, GelatinaError):
                raise
            raise GelatinaError(f"run settings: {e}") from None
        if not isinstance(self.static, bool):
            raise GelatinaError(f"static = {self.static!r} is invalid: use true or false")

    def implicit_tuple(self) -> tuple[float, int, str]:
        """(newton_tolerance, newton_max_iterations, linear_solver) as the engine takes them."""
        if isinstance(self.newton_max_iterations, bool) or not isinstance(self.newton_max_iterations, int):
            raise GelatinaError(
                f"newton_max_iterations = {self.newton_max_iterations!r} is invalid: use a whole number of iterations"
            )
        return (float(self.newton_tolerance), int(self.newton_max_iterations), str(self.linear_solver))

    @property
    def step(self) -> float | None:
        """The fixed step the engine runs with: ``fixed_step``, or one frame (1 / fps) for the
        implicit methods without error control (``implicit-euler``, ``bdf2``)."""
        if self.fixed_step is None and self.integrator in FIXED_STEP_INTEGRATORS:
            return 1.0 / float(self.fps)
        return self.fixed_step

    def resolved(self, model: Model) -> RunSettings:
        """These settings with ``integrator = "auto"`` replaced by the one `model` gets: where
        bodies touch a plane, an obstacle or another body, ``implicit-euler`` (one step per frame
        unless ``fixed_step`` says otherwise) — only the implicit barrier contact guarantees that
        no surfaces pass through each other (docs/physics.md §9.5) —, otherwise the paper's
        ``rkf45``; and ``rkf45`` with a warning saying why when the bodies start closer to each
        other or to a collider than the barrier allows (resting exactly on the floor). Name an
        integrator to choose it yourself."""
        if self.integrator != AUTO_INTEGRATOR:
            return self
        chosen = str(_D["integrator"])
        if model.has_contact:
            problem = model.barrier_start_problem()
            if problem is None:
                chosen = CONTACT_INTEGRATOR
            else:
                what, d_hat = problem
                warnings.warn(
                    f"integrator auto: bodies touch each other or colliders, but the barrier contact cannot start "
                    f"here ({what}; it needs {d_hat:.3g} m): running the explicit {chosen}, whose impulses do not "
                    f"guarantee that surfaces never pass through each other — lift the bodies by {d_hat:.3g} m, "
                    "or name an integrator",
                    stacklevel=4,
                )
        return dataclasses.replace(self, integrator=chosen)

    def replace(self, **changes: Any) -> RunSettings:
        """A copy with the given fields changed; a change of None keeps the field as it is (so
        unset command-line flags and keyword arguments pass straight through)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            valid = ", ".join(f.name for f in dataclasses.fields(self))
            raise GelatinaError(f"unknown run setting(s) {', '.join(sorted(unknown))}; valid ones are {valid}")
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})

    def in_memory(self) -> RunSettings:
        """A copy that writes no file (the recording stays in memory)."""
        return dataclasses.replace(self, output=None)


#: The engine's defaults.
DEFAULTS = RunSettings()
