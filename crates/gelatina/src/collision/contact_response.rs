//! How contacts respond, as a tunable value: the solver's sweeps and tolerance, the speeds that
//! decide bounces, impulses and sticking, the friction rates and the stabilization of closed
//! contacts. The constants here are the defaults.

use crate::error::{GelatinaError, Result};

/// Sweeps of projected Gauss–Seidel over the contacts.
pub const PGS_SWEEPS: usize = 40;
/// A sweep whose largest change of force (or impulse) is below this fraction of the largest
/// value ends the iteration early.
pub const PGS_TOLERANCE: f64 = 1e-7;
/// Normal approach speed [m/s] below which an impact is perfectly inelastic: slow contacts come
/// to rest instead of bouncing forever with ever smaller bounces (Zeno).
pub const RESTING_SPEED: f64 = 0.1;
/// Slip speed [m/s] below which a sliding contact starts sticking (static friction).
pub const STICK_SPEED: f64 = 1e-4;
/// Slip speed [m/s] above which a sticking contact starts sliding (its static friction could not
/// hold it): ten times [`STICK_SPEED`], so that contacts do not flip at every step.
pub const SLIP_SPEED: f64 = 1e-3;
/// Rate [1/s] at which a sticking contact's slip is driven to zero.
pub const STICK_RATE: f64 = 50.0;
/// Rate [1/s] at which the friction of a sliding contact would stop its slip, were it not
/// capped at `μ_k f_n`: a slip faster than about `μ_k g / SLIDE_RATE` (5 mm/s for μ = 0.5)
/// feels the full kinetic friction; a slower one is stopped smoothly within about a millisecond.
pub const SLIDE_RATE: f64 = 1000.0;
/// Drift stabilization of closed contacts: ω [rad/s] and ζ, as `Baumgarte::default`.
pub const CONTACT_FREQUENCY: f64 = 50.0;
/// See [`CONTACT_FREQUENCY`].
pub const CONTACT_DAMPING_RATIO: f64 = 1.0;

/// A touching vertex approaching its collider faster than this [m/s] gets an impulse (inelastic
/// below [`RESTING_SPEED`]): contact forces alone would stop it only over the stabilization
/// time, about a millimetre deep at 0.1 m/s.
pub const APPROACH_SPEED: f64 = 1e-3;

/// How contacts respond (defaults: the constants above).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactResponse {
    /// Sweeps of projected Gauss–Seidel over the contacts.
    pub sweeps: usize,
    /// A sweep changing no force by more than this fraction of the largest ends the iteration.
    pub tolerance: f64,
    /// Normal approach speed [m/s] below which an impact is perfectly inelastic.
    pub resting_speed: f64,
    /// A touching vertex approaching a static collider faster than this [m/s] gets an impulse.
    pub approach_speed: f64,
    /// Slip speed [m/s] below which a sliding contact starts sticking.
    pub stick_speed: f64,
    /// Slip speed [m/s] above which a sticking contact starts sliding.
    pub slip_speed: f64,
    /// Rate [1/s] at which a sticking contact's slip is driven to zero.
    pub stick_rate: f64,
    /// Rate [1/s] at which a sliding contact's friction would stop its slip (capped at μ_k f_n).
    pub slide_rate: f64,
    /// Drift stabilization of closed contacts: ω [rad/s].
    pub frequency: f64,
    /// Drift stabilization of closed contacts: ζ.
    pub damping_ratio: f64,
}

impl Default for ContactResponse {
    fn default() -> Self {
        ContactResponse {
            sweeps: PGS_SWEEPS,
            tolerance: PGS_TOLERANCE,
            resting_speed: RESTING_SPEED,
            approach_speed: APPROACH_SPEED,
            stick_speed: STICK_SPEED,
            slip_speed: SLIP_SPEED,
            stick_rate: STICK_RATE,
            slide_rate: SLIDE_RATE,
            frequency: CONTACT_FREQUENCY,
            damping_ratio: CONTACT_DAMPING_RATIO,
        }
    }
}

impl ContactResponse {
    /// Checks every value (finite and positive; sweeps at least one; the slip speed at least
    /// the stick speed); the message names the bad one.
    pub fn validate(&self) -> Result<()> {
        if self.sweeps == 0 {
            return Err(GelatinaError::Model("contact sweeps = 0 is invalid: use at least one sweep".into()));
        }
        for (name, value) in self.named_values() {
            if !(value.is_finite() && value > 0.0) {
                return Err(GelatinaError::Model(format!("contact {name} = {value} is invalid: use a finite number greater than zero")));
            }
        }
        if self.slip_speed < self.stick_speed {
            return Err(GelatinaError::Model(format!(
                "contact slip_speed = {} is below stick_speed = {}: a contact would flip between sticking and sliding",
                self.slip_speed, self.stick_speed
            )));
        }
        Ok(())
    }

    /// Every value but `sweeps`, by field name (for checks and for the bindings' defaults).
    pub fn named_values(&self) -> [(&'static str, f64); 9] {
        [
            ("tolerance", self.tolerance),
            ("resting_speed", self.resting_speed),
            ("approach_speed", self.approach_speed),
            ("stick_speed", self.stick_speed),
            ("slip_speed", self.slip_speed),
            ("stick_rate", self.stick_rate),
            ("slide_rate", self.slide_rate),
            ("frequency", self.frequency),
            ("damping_ratio", self.damping_ratio),
        ]
    }

    /// The approach speed [m/s] above which a touching pair of surface primitives, kept
    /// `thickness` apart, takes an impulse: `e ω thickness` (at least `approach_speed`). From zero
    /// gap the stabilized force (critically damped) stops an approach at speed u within
    /// `u / (e ω)`, so a slower pair stops within one thickness, before its surfaces meet.
    pub fn pair_approach_speed(&self, thickness: f64) -> f64 {
        (std::f64::consts::E * self.frequency * thickness).max(self.approach_speed)
    }
}
