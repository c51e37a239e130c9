//! Python bindings of the gelatina engine, built by maturin into `gelatina._core`.
//!
//! Thin by design: array conversion and error mapping only. One file per engine module exposed.

use pyo3::prelude::*;

mod bench;
mod callback;
mod collision;
mod errors;
mod material;
mod mesh;
mod model;
mod settings;
mod simulator;
mod specs;

/// The compiled core of gelatina.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("GelatinaError", m.py().get_type::<errors::GelatinaError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    mesh::register(m)?;
    m.add_class::<material::Material>()?;
    m.add_class::<model::Model>()?;
    m.add_class::<simulator::Simulator>()?;
    m.add_function(wrap_pyfunction!(simulator::solve_static, m)?)?;
    bench::register(m)?;
    collision::register(m)?;
    settings::register(m)?;
    Ok(())
}
