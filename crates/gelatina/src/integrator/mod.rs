//! Time integration (DESIGN §8): one embedded Runge–Kutta engine driven by a Butcher tableau,
//! with the Fehlberg 4(5) and Dormand–Prince 5(4) pairs, and Hermite dense output.

mod dense_output;
mod embedded_rk;
mod tableau;

pub use dense_output::{hermite_cubic, hermite_quintic};
pub use embedded_rk::{initial_step, EmbeddedRk, OdeSystem, StepOutcome};
pub use tableau::{ButcherTableau, DOPRI5, RKF45};

use crate::error::{GelatinaError, Result};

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
}

impl IntegratorKind {
    /// Parses "rkf45" or "dopri5".
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "rkf45" => Ok(IntegratorKind::Rkf45),
            "dopri5" => Ok(IntegratorKind::Dopri5),
            other => {
                Err(GelatinaError::InvalidArgument(format!("unknown integrator '{other}'; valid integrators are 'rkf45' and 'dopri5'")))
            }
        }
    }

    /// The canonical name.
    pub fn name(self) -> &'static str {
        match self {
            IntegratorKind::Rkf45 => "rkf45",
            IntegratorKind::Dopri5 => "dopri5",
        }
    }

    /// The Butcher tableau.
    pub fn tableau(self) -> &'static ButcherTableau {
        match self {
            IntegratorKind::Rkf45 => &RKF45,
            IntegratorKind::Dopri5 => &DOPRI5,
        }
    }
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
    /// Checks the values; the message names the bad one.
    pub fn validate(&self) -> Result<()> {
        let bad =
            |name: &str, value: f64, allowed: &str| Err(GelatinaError::InvalidArgument(format!("{name} = {value} is invalid: {allowed}")));
        if !(self.rtol.is_finite() && self.rtol > 0.0 && self.rtol < 1.0) {
            return bad("rtol", self.rtol, "use a relative tolerance between 0 and 1, such as 1e-6");
        }
        if !(self.atol.is_finite() && self.atol > 0.0) {
            return bad("atol", self.atol, "use a positive absolute tolerance, such as 1e-9");
        }
        if self.max_step.is_nan() || self.max_step <= 0.0 {
            return bad("max_step", self.max_step, "use a positive step size in seconds");
        }
        if let Some(h) = self.fixed_step {
            if !(h.is_finite() && h > 0.0) {
                return bad("fixed_step", h, "use a positive step size in seconds");
            }
        }
        Ok(())
    }
}
