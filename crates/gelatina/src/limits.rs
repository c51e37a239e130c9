//! The valid range of every scalar a user sets, defined once: the engine checks against these,
//! the bindings export them, and the Python layer and the scene file check against the same
//! values (so a scene file cannot accept what the engine would reject, and the error names the
//! file and line).

/// An interval of valid values; each end is open or closed, and may be infinite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower end (−∞ for none).
    pub lo: f64,
    /// Upper end (+∞ for none).
    pub hi: f64,
    /// Whether `lo` itself is excluded.
    pub lo_open: bool,
    /// Whether `hi` itself is excluded.
    pub hi_open: bool,
    /// What the value is and why the range is what it is, for messages.
    pub allowed: &'static str,
}

impl Range {
    /// Whether `value` lies in the range (NaN never does).
    pub fn contains(&self, value: f64) -> bool {
        let above = if self.lo_open { value > self.lo } else { value >= self.lo };
        let below = if self.hi_open { value < self.hi } else { value <= self.hi };
        above && below && (value.is_finite() || (value == self.hi && !self.hi_open))
    }
}

/// A finite number greater than zero.
const POSITIVE: (f64, f64, bool, bool) = (0.0, f64::INFINITY, true, true);
/// A finite number, zero or greater.
const NON_NEGATIVE: (f64, f64, bool, bool) = (0.0, f64::INFINITY, false, true);

const fn range((lo, hi, lo_open, hi_open): (f64, f64, bool, bool), allowed: &'static str) -> Range {
    Range { lo, hi, lo_open, hi_open, allowed }
}

/// Relative tolerance of the local error.
pub const RTOL: Range = range((0.0, 1.0, true, true), "a relative tolerance strictly between 0 and 1, such as 1e-6");
/// Absolute tolerance of the local error [m, m/s].
pub const ATOL: Range = range(POSITIVE, "a positive absolute tolerance, such as 1e-9");
/// Largest step [s]; +∞ for no limit.
pub const MAX_STEP: Range = range((0.0, f64::INFINITY, true, false), "a positive step size in seconds");
/// A fixed step size [s].
pub const FIXED_STEP: Range = range(POSITIVE, "a positive step size in seconds");
/// Simulated duration [s].
pub const DURATION: Range = range(POSITIVE, "a positive number of seconds");
/// Frames per second [1/s].
pub const FPS: Range = range(POSITIVE, "a positive number of frames per second");
/// Young's modulus [Pa].
pub const YOUNG: Range = range(POSITIVE, "a finite modulus greater than zero, in pascals");
/// Poisson's ratio: 0.5 would be incompressible (infinite bulk modulus).
pub const POISSON: Range = range((-1.0, 0.5, true, true), "a ratio strictly between -1 and 0.5 (0.5 would be incompressible)");
/// An elastic coefficient (α, β, μ, λ, K) [Pa].
pub const MODULUS: Range = range(POSITIVE, "a finite coefficient greater than zero, in pascals");
/// Density [kg/m³].
pub const DENSITY: Range = range(POSITIVE, "a finite density greater than zero, in kg/m³");
/// A viscosity [Pa·s].
pub const VISCOSITY: Range = range(NON_NEGATIVE, "a finite viscosity, zero or greater, in Pa·s");
/// A friction coefficient.
pub const FRICTION: Range = range(NON_NEGATIVE, "a finite friction coefficient, zero or greater");
/// A coefficient of restitution.
pub const RESTITUTION: Range = range((0.0, 1.0, false, false), "a coefficient of restitution between 0 and 1");

/// Every named range, as exported to Python (`gelatina._core.RANGES`).
pub const ALL: [(&str, Range); 13] = [
    ("rtol", RTOL),
    ("atol", ATOL),
    ("max_step", MAX_STEP),
    ("fixed_step", FIXED_STEP),
    ("duration", DURATION),
    ("fps", FPS),
    ("young", YOUNG),
    ("poisson", POISSON),
    ("modulus", MODULUS),
    ("density", DENSITY),
    ("viscosity", VISCOSITY),
    ("friction", FRICTION),
    ("restitution", RESTITUTION),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_open_and_closed() {
        assert!(!RTOL.contains(0.0) && !RTOL.contains(1.0) && RTOL.contains(1e-6));
        assert!(!POISSON.contains(0.5) && !POISSON.contains(-1.0) && POISSON.contains(0.0));
        assert!(RESTITUTION.contains(0.0) && RESTITUTION.contains(1.0) && !RESTITUTION.contains(1.01));
        assert!(MAX_STEP.contains(f64::INFINITY) && !MAX_STEP.contains(0.0));
        assert!(!ATOL.contains(f64::INFINITY) && !ATOL.contains(f64::NAN));
    }
}
