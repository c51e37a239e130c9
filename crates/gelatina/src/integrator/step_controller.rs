//! Step-size control of an adaptive method (Hairer, Nørsett & Wanner I, II.4): the next step
//! from the error norm of the last attempt, after an acceptance, a rejection or a stage that
//! could not be used. An implicit family proposes its steps through the same controller.

/// The controller's factors, a tunable value whose defaults are the engine's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepControl {
    /// Safety factor on the optimal step-size estimate.
    pub safety: f64,
    /// The step may shrink at most by this factor after an error-test failure.
    pub min_factor: f64,
    /// The step may grow at most by this factor after an accepted step.
    pub max_factor: f64,
    /// Shrink factor after a stage that inverted a tet or produced a non-finite value.
    pub stage_failure_shrink: f64,
}

impl Default for StepControl {
    fn default() -> Self {
        StepControl {
            safety: super::STEP_SAFETY,
            min_factor: super::STEP_MIN_FACTOR,
            max_factor: super::STEP_MAX_FACTOR,
            stage_failure_shrink: super::STAGE_FAILURE_SHRINK,
        }
    }
}

impl StepControl {
    /// Checks the factors: safety in (0, 1], min factor in (0, 1], max factor ≥ 1, stage-failure
    /// shrink in (0, 1); the message names the bad one.
    pub fn validate(&self) -> crate::error::Result<()> {
        let ok = |v: f64, lo: f64, hi: f64, lo_open: bool, hi_open: bool| {
            v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && (if hi_open { v < hi } else { v <= hi })
        };
        for (name, value, good, allowed) in [
            ("safety", self.safety, ok(self.safety, 0.0, 1.0, true, false), "a factor in (0, 1]"),
            ("min_factor", self.min_factor, ok(self.min_factor, 0.0, 1.0, true, false), "a factor in (0, 1]"),
            ("max_factor", self.max_factor, ok(self.max_factor, 1.0, f64::MAX, false, false), "a finite factor ≥ 1"),
            ("stage_failure_shrink", self.stage_failure_shrink, ok(self.stage_failure_shrink, 0.0, 1.0, true, true), "a factor in (0, 1)"),
        ] {
            if !good {
                return Err(crate::error::GelatinaError::InvalidArgument(format!(
                    "step control {name} = {value} is invalid: use {allowed}"
                )));
            }
        }
        Ok(())
    }
}

/// Proposes step sizes for a method whose error estimate has order `error_order`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepController {
    /// `1 / (error_order + 1)`: the error scales as h^(error_order + 1).
    exponent: f64,
    /// Its factors.
    pub control: StepControl,
}

impl StepController {
    /// A controller for an error estimate of order `error_order`.
    pub fn new(error_order: u32, control: StepControl) -> Self {
        StepController { exponent: 1.0 / (error_order as f64 + 1.0), control }
    }

    /// The next step after step `h` was accepted with `error_norm` (≤ 1); it does not grow
    /// right after a rejection (a step that just failed bigger would fail again).
    pub fn after_accept(&self, h: f64, error_norm: f64, after_rejection: bool) -> f64 {
        let c = &self.control;
        let grow = if error_norm == 0.0 { c.max_factor } else { c.safety * error_norm.powf(-self.exponent) };
        let limit = if after_rejection { 1.0 } else { c.max_factor };
        h * grow.clamp(c.min_factor, limit)
    }

    /// The step to retry after step `h` was rejected with `error_norm` (> 1).
    pub fn after_reject(&self, h: f64, error_norm: f64) -> f64 {
        let c = &self.control;
        h * (c.safety * error_norm.powf(-self.exponent)).clamp(c.min_factor, 1.0)
    }

    /// The step to retry after a stage of step `h` could not be used.
    pub fn after_stage_failure(&self, h: f64) -> f64 {
        h * self.control.stage_failure_shrink
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grows_and_shrinks_within_its_factors() {
        let c = StepController::new(4, StepControl::default());
        // An error norm of 1 asks for the same step, times the safety factor.
        assert!((c.after_accept(1.0, 1.0, false) - 0.9).abs() < 1e-15);
        assert_eq!(c.after_accept(1.0, 0.0, false), 5.0);
        assert_eq!(c.after_accept(1.0, 1e-12, true), 1.0);
        assert_eq!(c.after_reject(1.0, 1e12), 0.2);
        // Error ∝ h⁵: a norm of 32 asks for half the step (times the safety factor).
        assert!((c.after_reject(1.0, 32.0) - 0.45).abs() < 1e-15);
        assert_eq!(c.after_stage_failure(1.0), 0.25);
    }
}
