//! The engine's definitions that the Python layer checks against: the valid range of every
//! user-set scalar, the names of every choice, and the run settings' defaults.

use gelatina::integrator::Tolerances;
use gelatina::{limits, vocabulary, RunSettings};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::to_py;

/// Checks one run's settings with the engine's rules; raises GelatinaError naming the bad one.
#[pyfunction]
#[pyo3(signature = (duration, fps, integrator, rtol, atol, max_step=None, fixed_step=None))]
#[allow(clippy::too_many_arguments)]
fn check_run_settings(
    duration: f64,
    fps: f64,
    integrator: &str,
    rtol: f64,
    atol: f64,
    max_step: Option<f64>,
    fixed_step: Option<f64>,
) -> PyResult<()> {
    let integrator = vocabulary::parse("integrator", integrator, &vocabulary::INTEGRATORS).map_err(to_py)?;
    let tolerances = Tolerances { rtol, atol, max_step: max_step.unwrap_or(f64::INFINITY), fixed_step };
    RunSettings { duration, fps, integrator, tolerances, ..RunSettings::default() }.validate().map_err(to_py)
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
    defaults.set_item("store_velocities", d.store_velocities)?;
    defaults.set_item("store_energy_density", d.store_energy_density)?;
    m.add("RUN_SETTINGS_DEFAULTS", defaults)?;
    m.add_function(wrap_pyfunction!(check_run_settings, m)?)?;
    Ok(())
}
