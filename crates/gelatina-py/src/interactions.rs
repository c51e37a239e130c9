//! Constraints, prescribed motions and external forces as the Python layer describes them
//! (plain dicts with global vertex indices), turned into the engine's types.

use std::sync::{Arc, Mutex};

use gelatina::constraint::{Baumgarte, Constraint, ConstraintKind, Interpolation, Keyframes, Motion};
use gelatina::force::{CallbackFailed, Drag, ForceCallback, Spring};
use gelatina::{ModelBuilder, Vec3};
use nalgebra::Unit;
use numpy::PyReadonlyArray2;
use pyo3::prelude::*;

use crate::errors::{to_py, GelatinaError};
use crate::mesh::vec3_array;

/// Keyframes as (time, [x, y, z]) pairs.
type Keys = Vec<(f64, [f64; 3])>;
/// A rotation: pivot [m], axis, and (time, angle [rad]) keyframes.
type RotationSpec = ([f64; 3], [f64; 3], Vec<(f64, f64)>);

fn keyframes(keys: &Keys, interpolation: &str, what: &str) -> PyResult<Keyframes> {
    let keys: Vec<(f64, Vec3)> = keys.iter().map(|(t, v)| (*t, Vec3::from(*v))).collect();
    Keyframes::new(&keys, Interpolation::from_name(interpolation).map_err(to_py)?, what).map_err(to_py)
}

/// A prescribed motion: the vertices follow `translation` (keyframed displacement), rotated
/// first by `angle` keyframes [rad] about `axis` through `pivot` when `rotation` is given.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct PrescriptionSpec {
    name: String,
    vertices: Vec<usize>,
    translation: Keys,
    interpolation: String,
    rotation: Option<RotationSpec>,
}

/// A constraint: kind "joint" (vertices a, b), "attach" (vertex, four host corners; params the
/// weights), "plane" / "line" (vertex; params point and normal or direction), "distance" (a, b).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct ConstraintSpec {
    name: String,
    kind: String,
    vertices: Vec<usize>,
    params: Vec<f64>,
    compliance: f64,
}

/// External forces besides gravity.
#[derive(FromPyObject, Default)]
#[pyo3(from_item_all)]
pub struct LoadSpec {
    drag: (f64, f64, f64, [f64; 3]),
    point_forces: Vec<(Vec<usize>, Keys, String)>,
    impulses: Vec<(Vec<usize>, [f64; 3], f64)>,
    springs: Vec<(usize, Keys, String, f64, f64)>,
    callbacks: Vec<Py<PyAny>>,
    baumgarte: (f64, f64),
}

/// A Python callable `f(t, x, v) -> (n, 3)` as an engine force field. A failure is kept here for
/// the simulator to raise once the step has stopped.
#[derive(Debug)]
pub struct PyForceCallback {
    func: Py<PyAny>,
    vertex_count: usize,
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
            for (o, row) in out.iter_mut().zip(a.rows()) {
                *o = Vec3::new(row[0], row[1], row[2]);
                if !(o.x.is_finite() && o.y.is_finite() && o.z.is_finite()) {
                    return Err(GelatinaError::new_err(format!("the force callback returned a non-finite force at t = {t}")));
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

fn vec3(params: &[f64], at: usize) -> Vec3 {
    Vec3::new(params[at], params[at + 1], params[at + 2])
}

/// Adds one constraint; the engine checks its vertices and name and builds its geometry.
fn add_constraint(builder: &mut ModelBuilder, spec: &ConstraintSpec) -> PyResult<()> {
    let (v, p) = (&spec.vertices, &spec.params);
    if let Some((vertices, params)) = match spec.kind.as_str() {
        "joint" | "distance" => Some((2, 0)),
        "attach" => Some((5, 4)),
        "plane" | "line" => Some((1, 6)),
        _ => None,
    }
    .filter(|&(vertices, params)| v.len() != vertices || p.len() != params)
    {
        return Err(GelatinaError::new_err(format!(
            "constraint '{}' ({}): expected {vertices} vertices and {params} parameters, got {} and {}",
            spec.name,
            spec.kind,
            v.len(),
            p.len()
        )));
    }
    let zero =
        |what: &str| GelatinaError::new_err(format!("constraint '{}': the {what} {:?} must be a non-zero vector", spec.name, &p[3..6]));
    let (name, compliance) = (spec.name.clone(), spec.compliance);
    let kind = match spec.kind.as_str() {
        "joint" => ConstraintKind::Joint { a: v[0], b: v[1] },
        "attach" => ConstraintKind::Attach { vertex: v[0], host: [v[1], v[2], v[3], v[4]], weights: [p[0], p[1], p[2], p[3]] },
        "plane" => ConstraintKind::plane(v[0], vec3(p, 0), vec3(p, 3)).ok_or_else(|| zero("normal"))?,
        "line" => {
            if ConstraintKind::line(v[0], vec3(p, 0), vec3(p, 3)).is_none() {
                return Err(zero("direction"));
            }
            builder.add_line(&name, v[0], vec3(p, 0), vec3(p, 3), compliance).map_err(to_py)?;
            return Ok(());
        }
        "distance" => {
            builder.add_distance(&name, v[0], v[1], compliance).map_err(to_py)?;
            return Ok(());
        }
        other => {
            return Err(GelatinaError::new_err(format!(
                "constraint '{}': unknown kind '{other}'; use joint, attach, plane, line or distance",
                spec.name
            )))
        }
    };
    builder.add_constraint(Constraint { name, kind, compliance }).map_err(to_py)?;
    Ok(())
}

/// Adds everything to `builder` (which checks every vertex index and value). Returns the
/// callbacks, so that their errors can be raised.
pub fn add_to_builder(
    builder: &mut ModelBuilder,
    prescriptions: &[PrescriptionSpec],
    constraints: &[ConstraintSpec],
    loads: &LoadSpec,
) -> PyResult<Vec<Arc<PyForceCallback>>> {
    let n = builder.vertex_count();
    for p in prescriptions {
        let translation = keyframes(&p.translation, &p.interpolation, &p.name)?;
        let motion = match &p.rotation {
            None => Motion::Displacement(translation),
            Some((pivot, axis, angles)) => {
                let axis = Vec3::from(*axis);
                if !(axis.norm().is_finite() && axis.norm() > 0.0) {
                    return Err(GelatinaError::new_err(format!("{}: the rotation axis must be a non-zero vector", p.name)));
                }
                let keys: Keys = angles.iter().map(|(t, a)| (*t, [*a, 0.0, 0.0])).collect();
                Motion::Rigid {
                    pivot: Vec3::from(*pivot),
                    axis: Unit::new_normalize(axis),
                    angle: keyframes(&keys, &p.interpolation, &p.name)?,
                    translation,
                }
            }
        };
        builder.prescribe(p.vertices.clone(), motion).map_err(to_py)?;
    }
    for c in constraints {
        add_constraint(builder, c)?;
    }
    let (linear, quadratic, medium_density, wind) = loads.drag;
    builder.drag(Drag { linear, quadratic, medium_density, wind: Vec3::from(wind) }).map_err(to_py)?;
    for (k, (vertices, keys, interpolation)) in loads.point_forces.iter().enumerate() {
        builder.add_point_force(vertices.clone(), keyframes(keys, interpolation, &format!("force {k}"))?).map_err(to_py)?;
    }
    for (vertices, impulse, time) in &loads.impulses {
        builder.add_impulse(vertices.clone(), Vec3::from(*impulse), *time).map_err(to_py)?;
    }
    for (k, (vertex, keys, interpolation, stiffness, damping)) in loads.springs.iter().enumerate() {
        let anchor = keyframes(keys, interpolation, &format!("spring {k}"))?;
        builder.add_spring(Spring { vertex: *vertex, anchor, stiffness: *stiffness, damping: *damping }).map_err(to_py)?;
    }
    let (frequency, damping_ratio) = loads.baumgarte;
    builder.baumgarte(Baumgarte { frequency, damping_ratio }).map_err(to_py)?;
    let mut callbacks = Vec::new();
    for func in &loads.callbacks {
        let cb = Arc::new(PyForceCallback { func: Python::attach(|py| func.clone_ref(py)), vertex_count: n, error: Mutex::new(None) });
        builder.add_callback(cb.clone());
        callbacks.push(cb);
    }
    Ok(callbacks)
}
