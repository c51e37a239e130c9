//! The built model: mass matrix, energies and forces as numpy arrays.

use std::sync::Arc;

use gelatina::dynamics::{reactions, DynamicsWorkspace};
use gelatina::force::{elastic_energy, inverted_tet_count, tet_forces};
use gelatina::Vec3;
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::callback::PyForceCallback;
use crate::errors::{to_py, GelatinaError};
use crate::mesh::{index_array, vec3_array};
use crate::specs::ModelSpec;

/// A built, read-only model.
#[pyclass(module = "gelatina._core", frozen)]
pub struct Model {
    pub inner: Arc<gelatina::Model>,
    /// The model's Python force callbacks (their exceptions are raised by the simulator).
    pub callbacks: Vec<Arc<PyForceCallback>>,
}

/// Reads positions of shape (vertex_count, 3).
pub fn read_positions(a: &PyReadonlyArray2<'_, f64>, n: usize, what: &str) -> PyResult<Vec<Vec3>> {
    let v = a.as_array();
    if v.shape() != [n, 3] {
        return Err(GelatinaError::new_err(format!("{what} must have shape ({n}, 3); got {:?}", v.shape())));
    }
    Ok(v.rows().into_iter().map(|r| Vec3::new(r[0], r[1], r[2])).collect())
}

#[pymethods]
impl Model {
    /// Builds the model of a `gelatina.specs.ModelSpec` (the engine checks every index and value).
    #[new]
    fn new(py: Python<'_>, spec: ModelSpec<'_>) -> PyResult<Self> {
        let (builder, callbacks) = spec.builder(py)?;
        let model = py.detach(|| builder.finalize()).map_err(to_py)?;
        Ok(Model { inner: Arc::new(model), callbacks })
    }

    /// Number of vertices.
    #[getter]
    fn vertex_count(&self) -> usize {
        self.inner.vertex_count()
    }

    /// Number of tets.
    #[getter]
    fn tet_count(&self) -> usize {
        self.inner.tet_count()
    }

    /// Whether bodies touch a plane, an obstacle or another body.
    #[getter]
    fn has_contact(&self) -> bool {
        self.inner.collision.has_contact()
    }

    /// Why the implicit barrier contact cannot start here (what is closer than 0.9 d̂), with
    /// d̂ [m]; None when it can.
    fn barrier_start_problem(&self) -> Option<(String, f64)> {
        gelatina::simulator::barrier_start_problem(&self.inner)
    }

    /// Rest positions [m], shape (n,3).
    #[getter]
    fn rest_positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec3_array(py, &self.inner.mesh.vertex_rest_x)
    }

    /// Global vertex indices of each tet, shape (k,4).
    #[getter]
    fn tets<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        index_array(py, self.inner.mesh.tet_vertices.iter().map(|t| t.iter().map(|&i| i as usize).collect()), 4)
    }

    /// Rest volume of each tet [m³], shape (k,).
    #[getter]
    fn tet_rest_volume<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from_iter(self.inner.mesh.tet_rest.iter().map(|r| r.volume)).into_pyarray(py)
    }

    /// Pinned vertices (global indices), sorted.
    #[getter]
    fn pinned_vertices(&self) -> Vec<usize> {
        self.inner.holds.pinned_vertices.clone()
    }

    /// Vertices with a reaction force: pinned, then prescribed (global indices).
    #[getter]
    fn reaction_vertices(&self) -> Vec<usize> {
        self.inner.holds.reaction_vertices.clone()
    }

    /// Prescribed vertices (global indices).
    #[getter]
    fn prescribed_vertices(&self) -> Vec<usize> {
        self.inner.holds.prescribed_vertices.clone()
    }

    /// Names of the constraints, in order.
    #[getter]
    fn constraint_names(&self) -> Vec<String> {
        self.inner.constraints.constraints.iter().map(|c| c.name.clone()).collect()
    }

    /// The vertex each constraint's reported force acts on (global index), in order.
    #[getter]
    fn constraint_vertices(&self) -> Vec<usize> {
        self.inner.constraints.constraints.iter().map(|c| c.kind.primary_vertex()).collect()
    }

    /// Whether the model has anything to collide with (planes, obstacles, or surfaces that
    /// collide with each other or themselves): then runs record contacts and impulses.
    #[getter]
    fn detects_collisions(&self) -> bool {
        self.inner.collision.is_active()
    }

    /// Boundary triangles of every body (outward, global vertex indices), shape (f, 3).
    #[getter]
    fn surface_faces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        index_array(py, self.inner.mesh.surface_faces.iter().map(|f| f.iter().map(|&i| i as usize).collect()), 3)
    }

    /// Number of tets with zero or negative volume at positions x (n,3).
    fn inverted_tet_count(&self, py: Python<'_>, x: PyReadonlyArray2<'_, f64>) -> PyResult<usize> {
        let x = read_positions(&x, self.inner.vertex_count(), "x")?;
        Ok(py.detach(|| inverted_tet_count(&self.inner.elastic, &x)))
    }

    /// Times at which velocities jump (impulses, keys of linear paths) [s].
    #[getter]
    fn event_times(&self) -> Vec<f64> {
        self.inner.event_times.clone()
    }

    /// Bodies as (name, vertex_start, vertex_count, tet_start, tet_count).
    #[getter]
    fn bodies(&self) -> Vec<(String, usize, usize, usize, usize)> {
        self.inner.bodies.iter().map(|b| (b.name.clone(), b.vertex_start, b.vertex_count, b.tet_start, b.tet_count)).collect()
    }

    /// Gravity [m/s²].
    #[getter]
    fn gravity(&self) -> [f64; 3] {
        self.inner.gravity.acceleration.into()
    }

    /// Which mass matrix drives the dynamics: "consistent" or "lumped".
    #[getter]
    fn mass_kind(&self) -> &'static str {
        gelatina::vocabulary::name_of(self.inner.mass.matrix.kind, &gelatina::vocabulary::MASS_KINDS)
    }

    /// Lumped (row-sum) mass of each vertex [kg], shape (n,).
    fn lumped_mass<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.mass.matrix.lumped.clone().into_pyarray(py)
    }

    /// Scalar consistent mass matrix as COO triplets (rows, cols, values [kg]).
    #[allow(clippy::type_complexity)]
    fn mass_matrix_coo<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>) {
        let m = &self.inner.mass.matrix;
        let mut rows = Vec::with_capacity(m.col.len());
        for i in 0..m.vertex_count() {
            rows.extend(std::iter::repeat_n(i as i64, m.row_start[i + 1] - m.row_start[i]));
        }
        let cols: Vec<i64> = m.col.iter().map(|&c| c as i64).collect();
        (rows.into_pyarray(py), cols.into_pyarray(py), m.val.clone().into_pyarray(py))
    }

    /// How the free mass block is solved: "cholesky", "chebyshev" or "lumped".
    #[getter]
    fn mass_solve_method(&self) -> &'static str {
        self.inner.mass.solver.method_name()
    }

    /// Number of stored entries in the Cholesky factor of the free mass block.
    #[getter]
    fn mass_factor_nnz(&self) -> usize {
        self.inner.mass.solver.factor_nnz()
    }

    /// Elastic energy [J] at positions x (n,3).
    fn elastic_energy(&self, py: Python<'_>, x: PyReadonlyArray2<'_, f64>) -> PyResult<f64> {
        let x = read_positions(&x, self.inner.vertex_count(), "x")?;
        Ok(py.detach(|| elastic_energy(&self.inner.elastic, &x)))
    }

    /// Elastic (and, with v, viscous) forces [N] on each vertex, shape (n,3).
    #[pyo3(signature = (x, v=None))]
    fn elastic_forces<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
        v: Option<PyReadonlyArray2<'py, f64>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.vertex_count();
        let x = read_positions(&x, n, "x")?;
        let v = match v {
            Some(v) => read_positions(&v, n, "v")?,
            None => vec![Vec3::zeros(); n],
        };
        let f = py.detach(|| {
            let mut f = vec![Vec3::zeros(); n];
            tet_forces(&self.inner.elastic, &x, &v, &mut f);
            f
        });
        Ok(vec3_array(py, &f))
    }

    /// Gravitational potential energy [J] at positions x.
    fn gravitational_energy(&self, x: PyReadonlyArray2<'_, f64>) -> PyResult<f64> {
        Ok(self.inner.gravitational_energy(&read_positions(&x, self.inner.vertex_count(), "x")?))
    }

    /// Kinetic energy ½vᵀMv [J] for velocities v (n,3).
    fn kinetic_energy(&self, v: PyReadonlyArray2<'_, f64>) -> PyResult<f64> {
        Ok(self.inner.mass.matrix.kinetic_energy(&read_positions(&v, self.inner.vertex_count(), "v")?))
    }

    /// Linear momentum [kg·m/s] for velocities v.
    fn linear_momentum(&self, v: PyReadonlyArray2<'_, f64>) -> PyResult<[f64; 3]> {
        Ok(self.inner.linear_momentum(&read_positions(&v, self.inner.vertex_count(), "v")?).into())
    }

    /// Angular momentum about the origin [kg·m²/s].
    fn angular_momentum(&self, x: PyReadonlyArray2<'_, f64>, v: PyReadonlyArray2<'_, f64>) -> PyResult<[f64; 3]> {
        let n = self.inner.vertex_count();
        Ok(self.inner.angular_momentum(&read_positions(&x, n, "x")?, &read_positions(&v, n, "v")?).into())
    }

    /// The initial state (x, v), each (n,3).
    fn initial_state<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>) {
        let s = self.inner.initial_state();
        (vec3_array(py, &s.x), vec3_array(py, &s.v))
    }

    /// Reaction forces [N] at the pinned then prescribed vertices, shape (r, 3), at time t and
    /// state (x, v).
    #[pyo3(signature = (x, v, t=0.0))]
    fn reactions<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
        v: PyReadonlyArray2<'py, f64>,
        t: f64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.vertex_count();
        let (x, v) = (read_positions(&x, n, "x")?, read_positions(&v, n, "v")?);
        let mut ws = DynamicsWorkspace::new(&self.inner);
        let r = reactions(&self.inner, t, &x, &v, &mut ws)
            .map_err(|e| GelatinaError::new_err(format!("the state is not admissible: {e:?}")))?;
        Ok(vec3_array(py, &r))
    }

    /// Per-tet energy density ψ(C) [J/m³] at positions x, shape (k,).
    fn energy_density<'py>(&self, py: Python<'py>, x: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = read_positions(&x, self.inner.vertex_count(), "x")?;
        let mut psi = vec![0.0; self.inner.tet_count()];
        py.detach(|| self.inner.tet_energy_density(&x, &mut psi));
        Ok(psi.into_pyarray(py))
    }
}
