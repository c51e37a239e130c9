//! The engine's definitions that the Python layer checks against: the valid range of every
//! user-set scalar, the names of every choice, and the run settings' defaults.

use gelatina::collision::ContactResponse;
use gelatina::integrator::{ImplicitSettings, LinearSolverKind, NewtonSettings, StepControl, Tolerances};
use gelatina::model::CollisionParameters;
use gelatina::{limits, vocabulary, RunSettings};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::to_py;

/// The implicit methods' settings from (newton_tolerance, newton_max_iterations, linear_solver).
pub fn implicit_settings(implicit: Option<(f64, u32, String)>) -> PyResult<ImplicitSettings> {
    let Some((tolerance, max_iterations, solver)) = implicit else { return Ok(ImplicitSettings::default()) };
    let settings = ImplicitSettings {
        newton: NewtonSettings { tolerance, max_iterations },
        linear_solver: LinearSolverKind::from_name(&solver).map_err(to_py)?,
    };
    settings.newton.validate().map_err(to_py)?;
    Ok(settings)
}

/// Checks one run's settings with the engine's rules; raises GelatinaError naming the bad one.
#[pyfunction]
#[pyo3(signature = (duration, fps, integrator, rtol, atol, max_step=None, fixed_step=None, step_control=None, implicit=None))]
#[allow(clippy::too_many_arguments)]
fn check_run_settings(
    duration: f64,
    fps: f64,
    integrator: &str,
    rtol: f64,
    atol: f64,
    max_step: Option<f64>,
    fixed_step: Option<f64>,
    step_control: Option<(f64, f64, f64, f64)>,
    implicit: Option<(f64, u32, String)>,
) -> PyResult<()> {
    let implicit = implicit_settings(implicit)?;
    let integrator = vocabulary::parse("integrator", integrator, &vocabulary::INTEGRATORS).map_err(to_py)?;
    let tolerances = Tolerances { rtol, atol, max_step: max_step.unwrap_or(f64::INFINITY), fixed_step };
    let step_control = step_control
        .map(|(safety, min_factor, max_factor, stage_failure_shrink)| StepControl { safety, min_factor, max_factor, stage_failure_shrink })
        .unwrap_or_default();
    RunSettings { duration, fps, integrator, tolerances, step_control, implicit, ..RunSettings::default() }.validate().map_err(to_py)
}

/// Checks a `gelatina.ContactResponse` with the engine's rules; raises GelatinaError naming the bad value.
#[pyfunction]
fn check_contact_response(spec: crate::specs::ContactResponseSpec) -> PyResult<()> {
    crate::specs::check_contact_response(spec)
}

/// Checks collision parameters (fractions of the model's size); raises GelatinaError naming the bad one.
#[pyfunction]
fn check_collision_parameters(thickness_relative: f64, contact_gap_relative: f64, capture_depth_relative: f64) -> PyResult<()> {
    CollisionParameters { thickness_relative, contact_gap_relative, capture_depth_relative }.validate().map_err(to_py)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let ranges = PyDict::new(py);
    for (name, r) in limits::ALL {
        ranges.set_item(name, (r.lo, r.hi, r.lo_open, r.hi_open, r.allowed))?;
    }
    m.add("RANGES", ranges)?;
    let vocabularies = PyDict::new(py);
    for (name, names) in vocabulary::all() {
        vocabularies.set_item(name, names)?;
    }
    m.add("VOCABULARIES", vocabularies)?;
    let d = RunSettings::default();
    let defaults = PyDict::new(py);
    defaults.set_item("duration", d.duration)?;
    defaults.set_item("fps", d.fps)?;
    defaults.set_item("integrator", d.integrator.name())?;
    defaults.set_item("rtol", d.tolerances.rtol)?;
    defaults.set_item("atol", d.tolerances.atol)?;
    defaults.set_item("max_step", d.tolerances.max_step.is_finite().then_some(d.tolerances.max_step))?;
    defaults.set_item("fixed_step", d.tolerances.fixed_step)?;
    defaults.set_item("newton_tolerance", d.implicit.newton.tolerance)?;
    defaults.set_item("newton_max_iterations", d.implicit.newton.max_iterations)?;
    defaults.set_item("linear_solver", d.implicit.linear_solver.name())?;
    defaults.set_item("store_velocities", d.store_velocities)?;
    defaults.set_item("store_energy_density", d.store_energy_density)?;
    m.add("RUN_SETTINGS_DEFAULTS", defaults)?;
    let c = d.step_control;
    m.add("STEP_CONTROL_DEFAULTS", (c.safety, c.min_factor, c.max_factor, c.stage_failure_shrink))?;
    let p = CollisionParameters::default();
    m.add("COLLISION_DEFAULTS", (p.thickness_relative, p.contact_gap_relative, p.capture_depth_relative))?;
    m.add_function(wrap_pyfunction!(check_run_settings, m)?)?;
    m.add_function(wrap_pyfunction!(check_collision_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(check_contact_response, m)?)?;
    let r = ContactResponse::default();
    let contact = PyDict::new(py);
    contact.set_item("sweeps", r.sweeps)?;
    for (name, value) in r.named_values() {
        contact.set_item(name, value)?;
    }
    m.add("CONTACT_RESPONSE_DEFAULTS", contact)?;
    // The implicit integrators' barrier contact (docs/physics.md §9.4).
    let barrier = PyDict::new(py);
    barrier.set_item("distance_relative", gelatina::simulator::BARRIER_DISTANCE_RELATIVE)?;
    barrier.set_item("stiffness", gelatina::simulator::BARRIER_STIFFNESS)?;
    barrier.set_item("friction_slip_speed", gelatina::simulator::FRICTION_SLIP_SPEED)?;
    barrier.set_item("start_gap_fraction", gelatina::simulator::START_GAP_FRACTION)?;
    m.add("BARRIER_DEFAULTS", barrier)?;
    Ok(())
}
