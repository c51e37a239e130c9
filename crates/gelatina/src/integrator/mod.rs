//! Time integration (docs/physics.md §8): one embedded Runge–Kutta engine driven by a Butcher tableau,
//! with the Fehlberg 4(5) and Dormand–Prince 5(4) pairs, and Hermite dense output; for the
//! implicit family, Newton's method on an incremental potential and its sparse matrix (the
//! stages themselves, which need the model, are the simulator's).

mod dense_output;
mod embedded_rk;
mod newton;
mod newton_matrix;
mod stage_failure;
mod step_controller;
mod tableau;

pub use dense_output::{hermite_cubic, hermite_quintic};
pub use embedded_rk::{initial_step, initial_step_of_order, EmbeddedRk, OdeSystem, StepOutcome};
pub use newton::{minimize, IncrementalPotential, NewtonSettings, NewtonStats, NewtonWorkspace, NEWTON_MAX_ITERATIONS, NEWTON_TOLERANCE};
pub use newton_matrix::{Blocks, LinearSolverKind, NewtonMatrix, SharedBlocks};
pub use stage_failure::StageFailure;
pub use step_controller::{StepControl, StepController};
pub use tableau::{ButcherTableau, DOPRI5, RKF45};

use crate::error::{GelatinaError, Result};
use crate::limits::{self, Range};

/// `value` if it lies in `range`; an error naming `name` and what is valid otherwise.
pub(crate) fn check(name: &str, value: f64, range: &Range) -> Result<f64> {
    if range.contains(value) {
        Ok(value)
    } else {
        Err(GelatinaError::InvalidArgument(format!("{name} = {value} is invalid: use {}", range.allowed)))
    }
}

/// Safety factor on the optimal step-size estimate.
pub const STEP_SAFETY: f64 = 0.9;
/// The step may shrink at most by this factor after an error-test failure.
pub const STEP_MIN_FACTOR: f64 = 0.2;
/// The step may grow at most by this factor after an accepted step.
pub const STEP_MAX_FACTOR: f64 = 5.0;
/// Shrink factor after a stage that inverted a tet or produced a non-finite value.
pub const STAGE_FAILURE_SHRINK: f64 = 0.25;
/// The integration stops with an error when the step falls below this fraction of max(1 s, t).
pub const MIN_STEP_RELATIVE: f64 = 1e-14;

/// Which integrator to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntegratorKind {
    /// Runge–Kutta–Fehlberg 4(5), propagating the 4th-order solution (Burden & Faires), as the paper.
    Rkf45,
    /// Dormand–Prince 5(4) with FSAL, propagating the 5th-order solution.
    Dopri5,
    /// Backward Euler: first order, L-stable, fixed steps.
    ImplicitEuler,
    /// BDF2 (variable-step two-step backward differentiation): second order, L-stable, fixed
    /// steps (a backward Euler step starts it and follows every restart).
    Bdf2,
    /// TR-BDF2 (Hosea & Shampine 1996): a trapezoidal stage then a BDF2 stage, second order,
    /// L-stable, with an embedded error estimate: steps chosen by rtol/atol.
    TrBdf2,
}

impl IntegratorKind {
    /// The Butcher tableau of an explicit method; None for the implicit ones.
    pub fn tableau(self) -> Option<&'static ButcherTableau> {
        match self {
            IntegratorKind::Rkf45 => Some(&RKF45),
            IntegratorKind::Dopri5 => Some(&DOPRI5),
            IntegratorKind::ImplicitEuler | IntegratorKind::Bdf2 | IntegratorKind::TrBdf2 => None,
        }
    }

    /// Whether each step solves an incremental potential by Newton's method.
    pub fn is_implicit(self) -> bool {
        self.tableau().is_none()
    }

    /// Whether the method estimates its error (and so can choose its steps from rtol/atol).
    pub fn is_adaptive(self) -> bool {
        !matches!(self, IntegratorKind::ImplicitEuler | IntegratorKind::Bdf2)
    }

    /// Order of the error estimate (the local error is O(h^(order+1))).
    pub fn error_order(self) -> u32 {
        match self {
            IntegratorKind::Rkf45 | IntegratorKind::Dopri5 => 4,
            IntegratorKind::ImplicitEuler => 1,
            IntegratorKind::Bdf2 | IntegratorKind::TrBdf2 => 2,
        }
    }
}

/// What an implicit run's Newton iterations and linear solves do.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImplicitSettings {
    /// Newton's tolerance and iteration limit.
    pub newton: NewtonSettings,
    /// How Newton's linear systems are solved.
    pub linear_solver: LinearSolverKind,
}

/// Accuracy settings of an adaptive run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance of the local error.
    pub rtol: f64,
    /// Absolute tolerance of the local error, in the units of each state component (m, m/s).
    pub atol: f64,
    /// Largest step allowed [s].
    pub max_step: f64,
    /// When set, every step has this size [s] and the error test is skipped (for order studies
    /// and comparisons with fixed-step simulators).
    pub fixed_step: Option<f64>,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances { rtol: 1e-6, atol: 1e-9, max_step: f64::INFINITY, fixed_step: None }
    }
}

impl Tolerances {
    /// Checks the values against [`crate::limits`]; the message names the bad one.
    pub fn validate(&self) -> Result<()> {
        check("rtol", self.rtol, &limits::RTOL)?;
        check("atol", self.atol, &limits::ATOL)?;
        check("max_step", self.max_step, &limits::MAX_STEP)?;
        if let Some(h) = self.fixed_step {
            check("fixed_step", h, &limits::FIXED_STEP)?;
        }
        Ok(())
    }
}
