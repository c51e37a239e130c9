//! One run's settings: how long, how many frames, which integrator with which tolerances, and
//! what each frame stores. The defaults are defined here once; the Python layer reads them
//! (`gelatina._core.RUN_SETTINGS_DEFAULTS`), and its scene file, `Scene.simulate`, the command
//! line and the benchmarks replace fields of the same value.

use crate::error::Result;
use crate::integrator::{check, ImplicitSettings, IntegratorKind, StepControl, Tolerances};
use crate::limits;

/// What one run does. Where the recording goes is the Python layer's (the engine writes no files).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSettings {
    /// Simulated time [s].
    pub duration: f64,
    /// Frames per second [1/s]: frames at t = k / fps.
    pub fps: f64,
    /// The time integrator.
    pub integrator: IntegratorKind,
    /// Error tolerances and step limits.
    pub tolerances: Tolerances,
    /// The step-size controller's factors.
    pub step_control: StepControl,
    /// The implicit methods' Newton and linear-solver settings.
    pub implicit: ImplicitSettings,
    /// Whether each frame stores vertex velocities.
    pub store_velocities: bool,
    /// Whether each frame stores every tet's strain energy density.
    pub store_energy_density: bool,
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            duration: 1.0,
            fps: 60.0,
            integrator: IntegratorKind::Rkf45,
            tolerances: Tolerances::default(),
            step_control: StepControl::default(),
            implicit: ImplicitSettings::default(),
            store_velocities: true,
            store_energy_density: true,
        }
    }
}

impl RunSettings {
    /// Checks every value against [`crate::limits`]; the message names the bad one.
    pub fn validate(&self) -> Result<()> {
        check("duration", self.duration, &limits::DURATION)?;
        check("fps", self.fps, &limits::FPS)?;
        self.tolerances.validate()?;
        self.implicit.newton.validate()?;
        self.step_control.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        assert!(RunSettings::default().validate().is_ok());
        let bad = RunSettings { tolerances: Tolerances { rtol: 1.0, ..Tolerances::default() }, ..RunSettings::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("rtol = 1"));
        let bad = RunSettings { fps: 0.0, ..RunSettings::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("fps = 0"));
    }
}
