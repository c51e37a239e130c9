//! A running simulation: advance to frame times (without the GIL), read frames and the audit.

use gelatina::integrator::StepControl;
use gelatina::{IntegratorKind, State, Tolerances};
use numpy::{PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{to_py, GelatinaError};
use crate::mesh::vec3_array;
use crate::model::{read_positions, Model};

/// Drives one run of a model.
#[pyclass(module = "gelatina._core")]
pub struct Simulator {
    inner: gelatina::Simulator,
    callbacks: Vec<std::sync::Arc<crate::callback::PyForceCallback>>,
}

impl Simulator {
    /// The engine's error, with a force callback's own exception as its cause when one failed.
    fn error(&self, py: Python<'_>, err: gelatina::GelatinaError) -> PyErr {
        let e = to_py(err);
        if let Some(cause) = self.callbacks.iter().find_map(|c| c.take_error()) {
            let e = GelatinaError::new_err(format!("{}: {}", e.value(py), cause.value(py)));
            e.set_cause(py, Some(cause));
            return e;
        }
        e
    }
}

#[pymethods]
impl Simulator {
    #[new]
    #[pyo3(signature = (model, integrator="rkf45", rtol=1e-6, atol=1e-9, max_step=None, fixed_step=None, x=None, v=None, step_control=None, implicit=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model: &Model,
        integrator: &str,
        rtol: f64,
        atol: f64,
        max_step: Option<f64>,
        fixed_step: Option<f64>,
        x: Option<PyReadonlyArray2<'_, f64>>,
        v: Option<PyReadonlyArray2<'_, f64>>,
        step_control: Option<(f64, f64, f64, f64)>,
        implicit: Option<(f64, u32, String)>,
    ) -> PyResult<Self> {
        let implicit = crate::settings::implicit_settings(implicit)?;
        let kind = IntegratorKind::from_name(integrator).map_err(to_py)?;
        let tol = Tolerances { rtol, atol, max_step: max_step.unwrap_or(f64::INFINITY), fixed_step };
        let m = model.inner.clone();
        let mut state = m.initial_state();
        let n = m.vertex_count();
        if let Some(x) = x {
            state.x = read_positions(&x, n, "x")?;
        }
        if let Some(v) = v {
            state.v = read_positions(&v, n, "v")?;
        }
        let state = State { t: 0.0, ..state };
        let callbacks = model.callbacks.clone();
        let made: gelatina::error::Result<gelatina::Simulator> = py.detach(|| {
            let mut sim = gelatina::Simulator::with_state(m, kind, tol, &state)?;
            sim.set_implicit_settings(implicit)?;
            Ok(sim)
        });
        match made {
            Ok(mut inner) => {
                if let Some((safety, min_factor, max_factor, stage_failure_shrink)) = step_control {
                    inner.set_step_control(StepControl { safety, min_factor, max_factor, stage_failure_shrink }).map_err(to_py)?;
                }
                Ok(Simulator { inner, callbacks })
            }
            Err(err) => {
                let e = to_py(err);
                match callbacks.iter().find_map(|c| c.take_error()) {
                    Some(cause) => {
                        let e = GelatinaError::new_err(format!("{}: {}", e.value(py), cause.value(py)));
                        e.set_cause(py, Some(cause));
                        Err(e)
                    }
                    None => Err(e),
                }
            }
        }
    }

    /// Steps never go past this time [s].
    fn set_stop_time(&mut self, t: f64) -> PyResult<()> {
        if !t.is_finite() {
            return Err(GelatinaError::new_err(format!("stop time {t} must be finite")));
        }
        self.inner.set_stop_time(t);
        Ok(())
    }

    /// Integrates to `t` [s]; the frame is then the state at exactly `t`.
    fn advance_to(&mut self, py: Python<'_>, t: f64) -> PyResult<()> {
        let inner = &mut self.inner;
        let result = py.detach(|| inner.advance_to(t));
        result.map_err(|e| self.error(py, e))
    }

    /// The run's complete state after the current frame, as a checkpoint's words (uint64,
    /// see the engine's `checkpoint` module): `restore` of them in a simulator of the same model
    /// and settings goes on exactly as this one.
    fn checkpoint<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray1<u64>>> {
        use numpy::IntoPyArray;
        let words = self.inner.checkpoint().map_err(to_py)?;
        Ok(words.into_pyarray(py))
    }

    /// Goes on from a checkpoint's words; refused with the reason when they are of another
    /// run or damaged (the simulator is then unusable).
    fn restore(&mut self, py: Python<'_>, words: numpy::PyReadonlyArray1<'_, u64>) -> PyResult<()> {
        let words = words.as_slice().map_err(|_| GelatinaError::new_err("checkpoint words must be a contiguous uint64 array"))?.to_vec();
        let inner = &mut self.inner;
        py.detach(|| inner.restore(&words)).map_err(to_py)
    }

    /// Time of the current frame [s].
    #[getter]
    fn frame_time(&self) -> f64 {
        self.inner.frame_time()
    }

    /// Time reached by the integrator [s].
    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }

    /// Step size the next step will try [s].
    #[getter]
    fn next_step(&self) -> f64 {
        self.inner.next_step()
    }

    /// Positions at the frame [m], shape (n,3).
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec3_array(py, self.inner.frame_positions())
    }

    /// Velocities at the frame [m/s], shape (n,3).
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec3_array(py, self.inner.frame_velocities())
    }

    /// Reaction forces at the frame [N] at the pinned then prescribed vertices, shape (r,3).
    fn reactions<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let r = self.inner.frame_reactions().map_err(|e| self.error(py, e))?;
        Ok(vec3_array(py, &r))
    }

    /// At the frame: reactions (r,3) [N], constraint forces on each constraint's first vertex
    /// (c,3) [N] and constraint drift |h| (c,) [m].
    #[allow(clippy::type_complexity)]
    fn constraints<'py>(
        &mut self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, numpy::PyArray1<f64>>)> {
        use numpy::IntoPyArray;
        let c = self.inner.frame_constraints().map_err(|e| self.error(py, e))?;
        Ok((vec3_array(py, &c.reactions), vec3_array(py, &c.forces), c.drift.into_pyarray(py)))
    }

    /// Contacts in force at the frame: vertices (c,) and the force each takes from its collider
    /// (c,3) [N].
    fn contacts<'py>(&mut self, py: Python<'py>) -> PyResult<(Vec<usize>, Bound<'py, PyArray2<f64>>)> {
        let c = self.inner.frame_constraints().map_err(|e| self.error(py, e))?;
        let forces: Vec<gelatina::Vec3> = c.contacts.iter().map(|(_, f)| *f).collect();
        Ok((c.contacts.iter().map(|(v, _)| *v).collect(), vec3_array(py, &forces)))
    }

    /// Impact impulses since the last call: vertices (i,) and impulses (i,3) [N·s].
    fn impulses<'py>(&mut self, py: Python<'py>) -> (Vec<usize>, Bound<'py, PyArray2<f64>>) {
        let taken = self.inner.take_impulses();
        let j: Vec<gelatina::Vec3> = taken.iter().map(|(_, j)| *j).collect();
        (taken.iter().map(|(v, _)| *v).collect(), vec3_array(py, &j))
    }

    /// Energy audit at the frame [J]: kinetic, elastic, gravitational, dissipated, total.
    fn audit<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let a = py.detach(|| self.inner.audit());
        let d = PyDict::new(py);
        d.set_item("time", a.time)?;
        d.set_item("kinetic", a.kinetic)?;
        d.set_item("elastic", a.elastic)?;
        d.set_item("gravitational", a.gravitational)?;
        d.set_item("dissipated", a.dissipated)?;
        d.set_item("drag_dissipated", a.drag_dissipated)?;
        d.set_item("external_work", a.external_work)?;
        d.set_item("prescribed_work", a.prescribed_work)?;
        d.set_item("constraint_work", a.constraint_work)?;
        d.set_item("contact_dissipated", a.contact_dissipated)?;
        d.set_item("barrier_energy", a.barrier_energy)?;
        d.set_item("numerical_dissipated", a.numerical_dissipated)?;
        d.set_item("total", a.total)?;
        Ok(d)
    }

    /// Step counters: steps, rejected_error, rejected_stage, rhs_evaluations, last/min/max step.
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.inner.stats();
        let d = PyDict::new(py);
        d.set_item("steps", s.steps)?;
        d.set_item("rejected_error", s.rejected_error)?;
        d.set_item("rejected_stage", s.rejected_stage)?;
        d.set_item("rejected", s.rejected())?;
        d.set_item("rhs_evaluations", s.rhs_evaluations)?;
        d.set_item("last_step", s.last_step)?;
        d.set_item("min_step", if s.steps > 0 { s.min_step } else { f64::NAN })?;
        d.set_item("max_step", s.max_step)?;
        d.set_item("collision_seconds", s.collision_seconds)?;
        d.set_item("pair_searches", s.pair_searches)?;
        d.set_item("pair_candidates", s.pair_candidates)?;
        let n = s.newton;
        d.set_item("newton_iterations", n.iterations)?;
        d.set_item("line_search_cuts", n.line_search_cuts)?;
        d.set_item("factorizations", n.factorizations)?;
        d.set_item("assembly_seconds", n.assembly_seconds)?;
        d.set_item("factor_seconds", n.factor_seconds)?;
        d.set_item("solve_seconds", n.solve_seconds)?;
        d.set_item("line_search_seconds", n.line_search_seconds)?;
        let c = s.contact;
        d.set_item("contact_searches", c.searches)?;
        d.set_item("contact_candidates", c.candidates)?;
        d.set_item("ccd_queries", c.ccd_queries)?;
        d.set_item("pair_hessians", c.hessians)?;
        d.set_item("contact_search_seconds", c.search_seconds)?;
        d.set_item("contact_pair_seconds", c.pair_seconds)?;
        d.set_item("friction_passes", c.friction_passes)?;
        d.set_item("friction_residual", c.friction_residual)?;
        d.set_item("barrier_stiffness_scale", c.stiffness_scale)?;
        if let Some((solver, nnz)) = self.inner.newton_solver() {
            d.set_item("linear_solver", solver)?;
            d.set_item("factor_nnz", nnz)?;
        }
        Ok(d)
    }
}

/// The static equilibrium of `model`: {x (n,3), reactions (r,3), residual, load_scale,
/// load_steps, newton_iterations, seconds}; `implicit` as for `Simulator`.
#[pyfunction]
#[pyo3(signature = (model, implicit=None))]
pub fn solve_static<'py>(py: Python<'py>, model: &Model, implicit: Option<(f64, u32, String)>) -> PyResult<Bound<'py, PyDict>> {
    let settings = crate::settings::implicit_settings(implicit)?;
    let m = model.inner.clone();
    let start = std::time::Instant::now();
    let solution = py.detach(|| gelatina::solve_static(&m, settings)).map_err(to_py)?;
    let d = PyDict::new(py);
    d.set_item("x", vec3_array(py, &solution.x))?;
    d.set_item("reactions", vec3_array(py, &solution.reactions))?;
    d.set_item("residual", solution.residual)?;
    d.set_item("load_scale", solution.load_scale)?;
    d.set_item("load_steps", solution.load_steps)?;
    d.set_item("newton_iterations", solution.newton.iterations)?;
    d.set_item("seconds", start.elapsed().as_secs_f64())?;
    Ok(d)
}
