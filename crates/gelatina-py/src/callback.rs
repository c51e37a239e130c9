//! A Python force callback as an engine force field.

use std::sync::Mutex;

use gelatina::force::{CallbackFailed, ForceCallback};
use gelatina::Vec3;
use numpy::PyReadonlyArray2;
use pyo3::prelude::*;

use crate::errors::GelatinaError;
use crate::mesh::vec3_array;

/// A Python callable `f(t, x, v) -> (n, 3)` as an engine force field. A failure is kept here for
/// the simulator to raise once the step has stopped.
#[derive(Debug)]
pub struct PyForceCallback {
    pub func: Py<PyAny>,
    /// Vertices of the model (the shape of x, v and the returned forces).
    pub vertex_count: usize,
    /// The exception of the last failed call.
    pub error: Mutex<Option<PyErr>>,
}

impl ForceCallback for PyForceCallback {
    fn forces(&self, t: f64, x: &[Vec3], v: &[Vec3], out: &mut [Vec3]) -> Result<(), CallbackFailed> {
        let n = self.vertex_count;
        let result = Python::attach(|py| -> PyResult<()> {
            let value = self.func.call1(py, (t, vec3_array(py, x), vec3_array(py, v)))?;
            let array: PyReadonlyArray2<'_, f64> = value
                .bind(py)
                .extract()
                .map_err(|_| GelatinaError::new_err(format!("the force callback must return a float array of shape ({n}, 3)")))?;
            let a = array.as_array();
            if a.shape() != [n, 3] {
                let shape: Vec<String> = a.shape().iter().map(|d| d.to_string()).collect();
                return Err(GelatinaError::new_err(format!("the force callback returned shape ({}); expected ({n}, 3)", shape.join(", "))));
            }
            for (vertex, (o, row)) in out.iter_mut().zip(a.rows()).enumerate() {
                *o = Vec3::new(row[0], row[1], row[2]);
                if !(o.x.is_finite() && o.y.is_finite() && o.z.is_finite()) {
                    return Err(GelatinaError::new_err(format!(
                        "the force callback returned a non-finite force {:?} on vertex {vertex} at t = {t} s",
                        [o.x, o.y, o.z]
                    )));
                }
            }
            Ok(())
        });
        result.map_err(|e| {
            *self.error.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
            CallbackFailed
        })
    }
}

impl PyForceCallback {
    /// Takes the stored exception, if any.
    pub fn take_error(&self) -> Option<PyErr> {
        self.error.lock().unwrap_or_else(|p| p.into_inner()).take()
    }
}
