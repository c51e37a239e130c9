//! The Python layer's specs (`python/gelatina/specs.py`), read by attribute, and turned into
//! the engine's builder calls. Every check of indices, names and values is the engine's.

use std::sync::{Arc, Mutex};

use gelatina::collision::{BodyContact, ContactMaterial, ContactResponse};
use gelatina::constraint::{Baumgarte, Keyframes, Motion};
use gelatina::force::Drag;
use gelatina::model::CollisionParameters;
use gelatina::{vocabulary, BodyId, ModelBuilder, Vec3, VertexId};
use nalgebra::Unit;
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::callback::PyForceCallback;
use crate::errors::{to_py, GelatinaError};
use crate::material::Material;
use crate::mesh::mesh_from_arrays;

/// Keyframes as (time, [x, y, z]) pairs.
type Keys = Vec<(f64, [f64; 3])>;

fn keyframes(keys: &Keys, interpolation: &str, what: &str) -> PyResult<Keyframes> {
    let keys: Vec<(f64, Vec3)> = keys.iter().map(|(t, v)| (*t, Vec3::from(*v))).collect();
    let interpolation = vocabulary::parse("interpolation", interpolation, &vocabulary::INTERPOLATIONS).map_err(to_py)?;
    Keyframes::new(&keys, interpolation, what).map_err(to_py)
}

#[derive(FromPyObject)]
struct JointSpec {
    name: String,
    a: usize,
    b: usize,
    compliance: f64,
}

#[derive(FromPyObject)]
struct AttachSpec {
    name: String,
    vertex: usize,
    host: [usize; 4],
    weights: [f64; 4],
    compliance: f64,
}

#[derive(FromPyObject)]
struct PlaneSpec {
    name: String,
    vertex: usize,
    point: [f64; 3],
    normal: [f64; 3],
    compliance: f64,
}

#[derive(FromPyObject)]
struct LineSpec {
    name: String,
    vertex: usize,
    point: [f64; 3],
    direction: [f64; 3],
    compliance: f64,
}

#[derive(FromPyObject)]
struct RotationSpec {
    pivot: [f64; 3],
    axis: [f64; 3],
    angles: Vec<(f64, f64)>,
}

#[derive(FromPyObject)]
struct PrescriptionSpec {
    name: String,
    vertices: Vec<usize>,
    translation: Keys,
    interpolation: String,
    rotation: Option<RotationSpec>,
}

#[derive(FromPyObject)]
struct DragSpec {
    linear: f64,
    quadratic: f64,
    medium_density: f64,
    wind: [f64; 3],
}

#[derive(FromPyObject)]
struct PointForceSpec {
    vertices: Vec<usize>,
    force: Keys,
    interpolation: String,
}

#[derive(FromPyObject)]
struct ImpulseSpec {
    vertices: Vec<usize>,
    impulse: [f64; 3],
    time: f64,
}

#[derive(FromPyObject)]
struct SpringSpec {
    vertex: usize,
    anchor: Keys,
    stiffness: f64,
    damping: f64,
    interpolation: String,
}

#[derive(FromPyObject)]
struct StabilizationSpec {
    frequency: f64,
    damping_ratio: f64,
}

#[derive(FromPyObject, Clone, Copy)]
struct ColliderMaterial {
    static_friction: f64,
    kinetic_friction: f64,
    restitution: f64,
}

impl From<ColliderMaterial> for ContactMaterial {
    fn from(m: ColliderMaterial) -> Self {
        ContactMaterial { static_friction: m.static_friction, kinetic_friction: m.kinetic_friction, restitution: m.restitution }
    }
}

#[derive(FromPyObject)]
struct PlaneColliderSpec {
    point: [f64; 3],
    normal: [f64; 3],
    material: ColliderMaterial,
}

#[derive(FromPyObject)]
struct ObstacleSpec<'py> {
    vertices: PyReadonlyArray2<'py, f64>,
    faces: PyReadonlyArray2<'py, i64>,
    material: ColliderMaterial,
}

#[derive(FromPyObject)]
struct BodySpec<'py> {
    name: String,
    vertices: PyReadonlyArray2<'py, f64>,
    tets: PyReadonlyArray2<'py, i64>,
    material: PyRef<'py, Material>,
    /// Materials by region (empty: `material` for every tet), with each tet's index into them.
    region_materials: Vec<PyRef<'py, Material>>,
    tet_material: Option<PyReadonlyArray1<'py, i64>>,
    velocity: [f64; 3],
    angular_velocity: [f64; 3],
    pinned: Vec<usize>,
    collide: bool,
    friction: Option<f64>,
    restitution: Option<f64>,
    impact: String,
}

/// How contacts respond (`gelatina.ContactResponse`).
#[derive(FromPyObject, Clone, Copy)]
pub struct ContactResponseSpec {
    sweeps: usize,
    tolerance: f64,
    resting_speed: f64,
    approach_speed: f64,
    stick_speed: f64,
    slip_speed: f64,
    stick_rate: f64,
    slide_rate: f64,
    frequency: f64,
    damping_ratio: f64,
}

impl From<ContactResponseSpec> for ContactResponse {
    fn from(c: ContactResponseSpec) -> Self {
        ContactResponse {
            sweeps: c.sweeps,
            tolerance: c.tolerance,
            resting_speed: c.resting_speed,
            approach_speed: c.approach_speed,
            stick_speed: c.stick_speed,
            slip_speed: c.slip_speed,
            stick_rate: c.stick_rate,
            slide_rate: c.slide_rate,
            frequency: c.frequency,
            damping_ratio: c.damping_ratio,
        }
    }
}

/// Checks a `gelatina.ContactResponse` with the engine's rules.
pub fn check_contact_response(spec: ContactResponseSpec) -> PyResult<()> {
    ContactResponse::from(spec).validate().map_err(to_py)
}

/// Everything a model is built from (`gelatina.specs.ModelSpec`).
#[derive(FromPyObject)]
pub struct ModelSpec<'py> {
    bodies: Vec<BodySpec<'py>>,
    gravity: [f64; 3],
    mass: String,
    mass_solver: String,
    collision: (f64, f64, f64),
    contact: ContactResponseSpec,
    prescriptions: Vec<PrescriptionSpec>,
    constraints: Vec<Bound<'py, PyAny>>,
    stabilization: StabilizationSpec,
    drag: DragSpec,
    point_forces: Vec<PointForceSpec>,
    impulses: Vec<ImpulseSpec>,
    springs: Vec<SpringSpec>,
    callbacks: Vec<Py<PyAny>>,
    planes: Vec<PlaneColliderSpec>,
    obstacles: Vec<ObstacleSpec<'py>>,
    no_collisions: Vec<(usize, usize)>,
}

/// Adds one constraint spec (a JointSpec, AttachSpec, PlaneSpec, LineSpec or DistanceSpec, told
/// apart by its `KIND`).
fn add_constraint(builder: &mut ModelBuilder, spec: &Bound<'_, PyAny>) -> PyResult<()> {
    let kind: String = spec.getattr("KIND").and_then(|k| k.extract()).map_err(|_| {
        GelatinaError::new_err(format!(
            "a constraint must be a gelatina.specs constraint spec; got {}",
            spec.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    })?;
    let added = match kind.as_str() {
        "joint" => {
            let s: JointSpec = spec.extract()?;
            builder.add_joint(&s.name, VertexId(s.a), VertexId(s.b), s.compliance)
        }
        "attach" => {
            let s: AttachSpec = spec.extract()?;
            builder.add_attachment(&s.name, VertexId(s.vertex), s.host.map(VertexId), s.weights, s.compliance)
        }
        "plane" => {
            let s: PlaneSpec = spec.extract()?;
            builder.add_plane_constraint(&s.name, VertexId(s.vertex), Vec3::from(s.point), Vec3::from(s.normal), s.compliance)
        }
        "line" => {
            let s: LineSpec = spec.extract()?;
            builder.add_line(&s.name, VertexId(s.vertex), Vec3::from(s.point), Vec3::from(s.direction), s.compliance)
        }
        "distance" => {
            let s: JointSpec = spec.extract()?;
            builder.add_distance(&s.name, VertexId(s.a), VertexId(s.b), s.compliance)
        }
        other => {
            return Err(GelatinaError::new_err(format!("unknown constraint kind '{other}'; use joint, attach, plane, line or distance")))
        }
    };
    added.map(|_| ()).map_err(to_py)
}

/// Global vertex indices from Python as typed ids (the builder checks that they exist).
fn ids(vertices: &[usize]) -> Vec<VertexId> {
    vertices.iter().copied().map(VertexId).collect()
}

fn motion(p: &PrescriptionSpec) -> PyResult<Motion> {
    let translation = keyframes(&p.translation, &p.interpolation, &p.name)?;
    let Some(r) = &p.rotation else { return Ok(Motion::Displacement(translation)) };
    let axis = Vec3::from(r.axis);
    if !(axis.norm().is_finite() && axis.norm() > 0.0) {
        return Err(GelatinaError::new_err(format!("{}: the rotation axis must be a non-zero vector", p.name)));
    }
    let keys: Keys = r.angles.iter().map(|(t, a)| (*t, [*a, 0.0, 0.0])).collect();
    Ok(Motion::Rigid {
        pivot: Vec3::from(r.pivot),
        axis: Unit::new_normalize(axis),
        angle: keyframes(&keys, &p.interpolation, &p.name)?,
        translation,
    })
}

impl ModelSpec<'_> {
    /// The builder of this spec, and the model's Python force callbacks (so that their errors can
    /// be raised).
    pub fn builder(&self, py: Python<'_>) -> PyResult<(ModelBuilder, Vec<Arc<PyForceCallback>>)> {
        let mut b = ModelBuilder::new(self.gravity);
        let (thickness_relative, contact_gap_relative, capture_depth_relative) = self.collision;
        b.collision_parameters(CollisionParameters { thickness_relative, contact_gap_relative, capture_depth_relative }).map_err(to_py)?;
        b.contact_response(ContactResponse::from(self.contact)).map_err(to_py)?;
        b.mass_kind(vocabulary::parse("mass", &self.mass, &vocabulary::MASS_KINDS).map_err(to_py)?);
        b.mass_solve(vocabulary::parse("mass_solver", &self.mass_solver, &vocabulary::MASS_SOLVERS).map_err(to_py)?);
        for spec in &self.bodies {
            let raw = mesh_from_arrays(&spec.vertices, &spec.tets)?;
            let mesh = gelatina::TetMesh::new(raw.vertex_x, raw.tet_vertices)
                .map_err(|source| to_py(gelatina::GelatinaError::Mesh { body: Some(spec.name.clone()), source }))?;
            let body = b.add_body(&spec.name, mesh, spec.material.inner).map_err(to_py)?;
            if let Some(tet_material) = &spec.tet_material {
                let indices = tet_material
                    .as_array()
                    .iter()
                    .map(|&m| u32::try_from(m))
                    .collect::<std::result::Result<Vec<u32>, _>>()
                    .map_err(|_| GelatinaError::new_err(format!("body '{}': per-tet material indices must be ≥ 0", spec.name)))?;
                let materials = spec.region_materials.iter().map(|m| m.inner).collect();
                b.set_tet_materials(body, materials, indices).map_err(to_py)?;
            }
            b.set_initial_motion(body, spec.velocity, spec.angular_velocity).map_err(to_py)?;
            if !spec.pinned.is_empty() {
                b.pin(body, &spec.pinned).map_err(to_py)?;
            }
        }
        for p in &self.planes {
            b.add_plane(p.point, p.normal, ContactMaterial::from(p.material)).map_err(to_py)?;
        }
        for o in &self.obstacles {
            let (v, f) = (o.vertices.as_array(), o.faces.as_array());
            if v.ncols() != 3 || f.ncols() != 3 {
                return Err(GelatinaError::new_err("an obstacle needs vertices of shape (n, 3) and triangles of shape (m, 3)"));
            }
            let vertices: Vec<Vec3> = v.rows().into_iter().map(|r| Vec3::new(r[0], r[1], r[2])).collect();
            let mut faces = Vec::with_capacity(f.nrows());
            for (k, r) in f.rows().into_iter().enumerate() {
                if r.iter().any(|&i| i < 0) {
                    return Err(GelatinaError::new_err(format!("obstacle triangle {k} has a negative vertex index")));
                }
                faces.push([r[0] as usize, r[1] as usize, r[2] as usize]);
            }
            b.add_obstacle(vertices, faces, ContactMaterial::from(o.material)).map_err(to_py)?;
        }
        for (body, spec) in self.bodies.iter().enumerate() {
            let impact = vocabulary::parse("impact", &spec.impact, &vocabulary::IMPACTS).map_err(to_py)?;
            b.set_contact(BodyId(body), spec.collide, BodyContact { friction: spec.friction, restitution: spec.restitution, impact })
                .map_err(to_py)?;
        }
        for &(x, y) in &self.no_collisions {
            b.disable_collision(BodyId(x), BodyId(y)).map_err(to_py)?;
        }
        for p in &self.prescriptions {
            b.prescribe(&ids(&p.vertices), motion(p)?).map_err(to_py)?;
        }
        for c in &self.constraints {
            add_constraint(&mut b, c)?;
        }
        let d = &self.drag;
        b.drag(Drag { linear: d.linear, quadratic: d.quadratic, medium_density: d.medium_density, wind: Vec3::from(d.wind) })
            .map_err(to_py)?;
        for (k, f) in self.point_forces.iter().enumerate() {
            b.add_point_force(&ids(&f.vertices), keyframes(&f.force, &f.interpolation, &format!("force {k}"))?).map_err(to_py)?;
        }
        for i in &self.impulses {
            b.add_impulse(&ids(&i.vertices), Vec3::from(i.impulse), i.time).map_err(to_py)?;
        }
        for (k, s) in self.springs.iter().enumerate() {
            let anchor = keyframes(&s.anchor, &s.interpolation, &format!("spring {k}"))?;
            b.add_spring(VertexId(s.vertex), anchor, s.stiffness, s.damping).map_err(to_py)?;
        }
        let s = &self.stabilization;
        b.baumgarte(Baumgarte { frequency: s.frequency, damping_ratio: s.damping_ratio }).map_err(to_py)?;
        let n = b.vertex_count();
        let mut callbacks = Vec::new();
        for func in &self.callbacks {
            let cb = Arc::new(PyForceCallback { func: func.clone_ref(py), vertex_count: n, error: Mutex::new(None) });
            b.add_callback(cb.clone());
            callbacks.push(cb);
        }
        Ok((b, callbacks))
    }
}
