//! The read-only Model and the builder that finalizes it (DESIGN §1).

use std::sync::Arc;

use crate::collision::{
    intersecting_triangles, BodyContact, CollisionSurface, CollisionSurfaces, ContactMaterial, ImpactResponse, Obstacle, PlaneCollider,
};
use crate::constraint::{Baumgarte, Constraint, ConstraintKind, ConstraintSet, Keyframes, Kinematics, Motion, Prescription};
use crate::error::{GelatinaError, Result};
use crate::force::{Drag, ForceCallback, Impulse, Loads, PointForce, Spring, TetColoring, PARALLEL_MIN_TETS};
use crate::mass::{MassKind, MassMatrix, MassSolveMethod, MassSolver};
use crate::material::Material;
use crate::mesh::{Surface, TetMesh};
use crate::state::State;
use crate::{Mat3, Vec3};

/// Rest data of one tet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TetRest {
    /// `B = Dm⁻¹`, the inverse of the rest edge matrix [1/m]; `C = Ds B`.
    pub inverse_edges: Mat3,
    /// Rest volume V0 [m³].
    pub volume: f64,
}

/// One body of the model: a contiguous range of vertices and tets.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// User-given name (unique in the model).
    pub name: String,
    /// First global vertex index.
    pub vertex_start: usize,
    /// Number of vertices.
    pub vertex_count: usize,
    /// First global tet index.
    pub tet_start: usize,
    /// Number of tets.
    pub tet_count: usize,
    /// Initial velocity of the centre of mass [m/s].
    pub velocity: Vec3,
    /// Initial angular velocity about the centre of mass [rad/s].
    pub angular_velocity: Vec3,
    /// Whether the body collides (with colliders).
    pub collides: bool,
    /// The body's own contact coefficients, combined with each collider's.
    pub contact: BodyContact,
}

/// Everything constant during a run. Built by [`ModelBuilder::finalize`]; read-only after.
#[derive(Debug)]
pub struct Model {
    /// Rest (and initial) vertex positions [m], shape (vertex_count, 3).
    pub vertex_rest_x: Vec<Vec3>,
    /// Global vertex indices of each tet, positively oriented, shape (tet_count, 4).
    pub tet_vertices: Vec<[u32; 4]>,
    /// Rest data of each tet, length tet_count.
    pub tet_rest: Vec<TetRest>,
    /// Index into `materials` of each tet, length tet_count.
    pub tet_material: Vec<u32>,
    /// Distinct materials.
    pub materials: Vec<Material>,
    /// Bodies, in the order they were added.
    pub bodies: Vec<Body>,
    /// Mass matrix (scalar, n×n).
    pub mass: MassMatrix,
    /// Factorized mass of the free vertices.
    pub mass_solver: MassSolver,
    /// Gravitational acceleration [m/s²].
    pub gravity: Vec3,
    /// Gravity as a generalized force on each vertex, `g Σ_{T∋i} m_T/4` [N].
    pub vertex_gravity_force: Vec<Vec3>,
    /// Whether each vertex is pinned, length vertex_count.
    pub vertex_pinned: Vec<bool>,
    /// Pinned vertices, sorted.
    pub pinned_vertices: Vec<usize>,
    /// The tets packed and coloured for the force loop.
    pub coloring: TetColoring,
    /// Prescribed motions.
    pub prescriptions: Vec<Prescription>,
    /// Every prescribed vertex, in the order of `prescriptions`.
    pub prescribed_vertices: Vec<usize>,
    /// Whether each vertex is pinned or prescribed (eliminated from the free solve).
    pub vertex_eliminated: Vec<bool>,
    /// Vertices with a reaction force: the pinned ones, then the prescribed ones.
    pub reaction_vertices: Vec<usize>,
    /// Constraints held by multipliers (or as stiff springs when compliant).
    pub constraints: ConstraintSet,
    /// External forces besides gravity.
    pub loads: Loads,
    /// Boundary triangles of every body, outward, global vertex indices.
    pub surface_faces: Vec<[u32; 3]>,
    /// Sorted times at which velocities jump (impulses, keys of linear prescribed paths) [s].
    pub event_times: Vec<f64>,
    /// Static plane colliders.
    pub planes: Vec<PlaneCollider>,
    /// Static triangle-mesh obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Free surface vertices of colliding bodies, with their body's index.
    pub collision_vertices: Vec<(usize, usize)>,
    /// Contacts closer than this count as touching [m] (a fraction of the model's size).
    pub contact_gap: f64,
    /// A vertex this far behind an obstacle face (it went in between contact events) is still a
    /// contact of that face, and pushed back out [m].
    pub capture_depth: f64,
    /// Surfaces of colliding bodies and the pairs of them (or one with itself) that collide.
    pub collision_surfaces: CollisionSurfaces,
    /// Separation [m] that surfaces keep between them (between bodies and within one): contacts
    /// hold their gaps at this distance, and continuous detection stops motion at half of it.
    pub thickness: f64,
}

impl Model {
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.vertex_rest_x.len()
    }

    /// Number of tets.
    pub fn tet_count(&self) -> usize {
        self.tet_vertices.len()
    }

    /// The body that vertex `i` belongs to (bodies are contiguous ranges of vertices).
    pub fn body_of_vertex(&self, i: usize) -> usize {
        self.bodies.partition_point(|b| b.vertex_start <= i) - 1
    }

    /// Whether any material is viscous.
    pub fn is_viscous(&self) -> bool {
        self.materials.iter().any(Material::is_viscous)
    }

    /// Gravitational potential energy `−Σ m_i g·x_i` [J] (zero at the origin).
    pub fn gravitational_energy(&self, x: &[Vec3]) -> f64 {
        -x.iter().zip(&self.vertex_gravity_force).map(|(xi, fi)| fi.dot(xi)).sum::<f64>()
    }

    /// The initial state: rest positions, and each body's rigid initial motion
    /// `v_i = v_body + ω × (x_i − x_cm)` (pinned vertices at rest).
    pub fn initial_state(&self) -> State {
        let x = self.vertex_rest_x.clone();
        let mut v = vec![Vec3::zeros(); self.vertex_count()];
        for body in &self.bodies {
            let range = body.vertex_start..body.vertex_start + body.vertex_count;
            let m = &self.mass.lumped[range.clone()];
            let total: f64 = m.iter().sum();
            // Lumped masses give the exact centre of mass of linear tets.
            let cm: Vec3 = x[range.clone()].iter().zip(m).map(|(xi, mi)| xi * *mi).sum::<Vec3>() / total;
            for i in range {
                v[i] = body.velocity + body.angular_velocity.cross(&(x[i] - cm));
            }
        }
        for &p in &self.pinned_vertices {
            v[p] = Vec3::zeros();
        }
        let mut state = State { t: 0.0, x, v };
        self.for_each_prescribed(0.0, 0.0, |i, k| {
            state.x[i] = k.x;
            state.v[i] = k.v;
        });
        state
    }

    /// Linear momentum Σ (M v)_i [kg·m/s].
    pub fn linear_momentum(&self, v: &[Vec3]) -> Vec3 {
        let mut mv = vec![Vec3::zeros(); self.vertex_count()];
        self.mass.mul(v, &mut mv);
        mv.iter().sum()
    }

    /// Angular momentum about the origin Σ x_i × (M v)_i [kg·m²/s].
    pub fn angular_momentum(&self, x: &[Vec3], v: &[Vec3]) -> Vec3 {
        let mut mv = vec![Vec3::zeros(); self.vertex_count()];
        self.mass.mul(v, &mut mv);
        x.iter().zip(&mv).map(|(xi, p)| xi.cross(p)).sum()
    }

    /// Calls `f(vertex, kinematics)` for every prescribed vertex at time t (`t_ref` as in
    /// [`Keyframes::at`]).
    #[inline]
    pub fn for_each_prescribed(&self, t: f64, t_ref: f64, mut f: impl FnMut(usize, Kinematics)) {
        for p in &self.prescriptions {
            for &i in &p.vertices {
                f(i, p.motion.at(self.vertex_rest_x[i], t, t_ref));
            }
        }
    }

    /// Index of the body named `name`.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }
}

fn check_material(m: &ContactMaterial, what: &str) -> Result<()> {
    let ok = |x: f64| x.is_finite() && x >= 0.0;
    if !(ok(m.static_friction) && ok(m.kinetic_friction) && ok(m.restitution) && m.restitution <= 1.0) {
        return Err(GelatinaError::Model(format!(
            "{what}: friction {} (static {}) must be finite and ≥ 0, restitution {} between 0 and 1",
            m.kinetic_friction, m.static_friction, m.restitution
        )));
    }
    Ok(())
}

/// Collects bodies, materials and pins; [`ModelBuilder::finalize`] makes the [`Model`].
#[derive(Debug, Clone)]
pub struct ModelBuilder {
    gravity: Vec3,
    mass_kind: MassKind,
    mass_solve: MassSolveMethod,
    bodies: Vec<(Body, TetMesh, Material)>,
    pinned: Vec<usize>,
    prescriptions: Vec<Prescription>,
    constraints: Vec<Constraint>,
    baumgarte: Baumgarte,
    loads: Loads,
    planes: Vec<PlaneCollider>,
    obstacles: Vec<Obstacle>,
    /// Body pairs (a ≤ b) that do not collide with each other; (a, a): no self-collision.
    no_collision: Vec<(usize, usize)>,
}

/// Surfaces (between bodies or within one) keep this fraction of the model's size between
/// them: room for the error of the dense output between detections, still invisible.
pub const THICKNESS_RELATIVE: f64 = 1e-4;

/// Surface vertices within this fraction of the model's size of a collider count as touching
/// it: far above rounding, far below anything visible.
pub const CONTACT_GAP_RELATIVE: f64 = 1e-6;
/// Vertices behind an obstacle face by up to this fraction of the model's size are pushed back
/// out (deeper ones are taken to be on the far side of a thin obstacle).
pub const CAPTURE_DEPTH_RELATIVE: f64 = 1e-2;
/// At the start, a vertex is checked against the obstacle faces within this fraction of the
/// model's size (it is behind the nearest one: the body starts inside).
const INITIAL_SEARCH_RELATIVE: f64 = 0.1;
/// A vertex deeper than this fraction of the model's size inside a collider at the start is an
/// error (the scene is set up intersecting).
const INITIAL_PENETRATION_RELATIVE: f64 = 1e-6;

/// Constraints whose initial violation |h| exceeds this fraction of the scene's size are
/// rejected: bodies must be placed so that their joints and slides hold at the start.
const INITIAL_GAP_RELATIVE: f64 = 1e-6;

impl ModelBuilder {
    /// A builder with gravitational acceleration `gravity` [m/s²].
    pub fn new(gravity: [f64; 3]) -> Self {
        ModelBuilder {
            gravity: Vec3::from(gravity),
            mass_kind: MassKind::Consistent,
            mass_solve: MassSolveMethod::Auto,
            bodies: Vec::new(),
            pinned: Vec::new(),
            prescriptions: Vec::new(),
            constraints: Vec::new(),
            baumgarte: Baumgarte::default(),
            loads: Loads::default(),
            planes: Vec::new(),
            obstacles: Vec::new(),
            no_collision: Vec::new(),
        }
    }

    /// Chooses the consistent (default) or lumped mass matrix.
    pub fn mass_kind(&mut self, kind: MassKind) -> &mut Self {
        self.mass_kind = kind;
        self
    }

    /// Chooses how the consistent mass is solved (default: by size).
    pub fn mass_solve(&mut self, method: MassSolveMethod) -> &mut Self {
        self.mass_solve = method;
        self
    }

    /// Adds a body with its mesh already in place (world coordinates); returns its index.
    pub fn add_body(&mut self, name: &str, mesh: TetMesh, material: Material) -> Result<usize> {
        if self.bodies.iter().any(|(b, _, _)| b.name == name) {
            return Err(GelatinaError::Model(format!("a body named '{name}' already exists; body names must be unique")));
        }
        let (vertex_start, tet_start) =
            self.bodies.last().map(|(b, _, _)| (b.vertex_start + b.vertex_count, b.tet_start + b.tet_count)).unwrap_or((0, 0));
        let body = Body {
            name: name.to_owned(),
            vertex_start,
            vertex_count: mesh.vertex_count(),
            tet_start,
            tet_count: mesh.tet_count(),
            velocity: Vec3::zeros(),
            angular_velocity: Vec3::zeros(),
            collides: true,
            contact: BodyContact::default(),
        };
        self.bodies.push((body, mesh, material));
        Ok(self.bodies.len() - 1)
    }

    /// Sets a body's initial linear velocity [m/s] and angular velocity about its centre of mass
    /// [rad/s].
    pub fn set_initial_motion(&mut self, body: usize, velocity: [f64; 3], angular_velocity: [f64; 3]) -> Result<()> {
        let b = self.body_mut(body)?;
        for (name, value) in [("velocity", velocity), ("angular_velocity", angular_velocity)] {
            if value.iter().any(|c| !c.is_finite()) {
                return Err(GelatinaError::Model(format!("body '{}': {name} {value:?} must have finite components", b.name)));
            }
        }
        b.velocity = Vec3::from(velocity);
        b.angular_velocity = Vec3::from(angular_velocity);
        Ok(())
    }

    fn body_mut(&mut self, body: usize) -> Result<&mut Body> {
        let count = self.bodies.len();
        self.bodies
            .get_mut(body)
            .map(|(b, _, _)| b)
            .ok_or_else(|| GelatinaError::Model(format!("there is no body {body}; the model has {count} bodies")))
    }

    /// Pins the given vertices of `body` (indices local to the body).
    pub fn pin(&mut self, body: usize, vertices: &[usize]) -> Result<()> {
        let b = self.body_mut(body)?.clone();
        for &v in vertices {
            if v >= b.vertex_count {
                return Err(GelatinaError::Model(format!(
                    "body '{}' has {} vertices (valid indices 0..{}); cannot pin vertex {v}",
                    b.name, b.vertex_count, b.vertex_count
                )));
            }
            self.pinned.push(b.vertex_start + v);
        }
        Ok(())
    }

    /// The global index of vertex `vertex` of `body`; the error names both.
    pub fn global_vertex(&self, body: usize, vertex: usize) -> Result<usize> {
        let count = self.bodies.len();
        let (b, _, _) =
            self.bodies.get(body).ok_or_else(|| GelatinaError::Model(format!("there is no body {body}; the model has {count} bodies")))?;
        if vertex >= b.vertex_count {
            return Err(GelatinaError::Model(format!(
                "body '{}' has {} vertices (valid indices 0..{}); there is no vertex {vertex}",
                b.name, b.vertex_count, b.vertex_count
            )));
        }
        Ok(b.vertex_start + vertex)
    }

    /// The global vertex indices of tet `tet` of `body`.
    pub fn global_tet(&self, body: usize, tet: usize) -> Result<[usize; 4]> {
        let count = self.bodies.len();
        let (b, mesh, _) =
            self.bodies.get(body).ok_or_else(|| GelatinaError::Model(format!("there is no body {body}; the model has {count} bodies")))?;
        let t = mesh.tet_vertices.get(tet).ok_or_else(|| {
            GelatinaError::Model(format!(
                "body '{}' has {} tets (valid indices 0..{}); there is no tet {tet}",
                b.name, b.tet_count, b.tet_count
            ))
        })?;
        Ok(t.map(|i| i + b.vertex_start))
    }

    /// The name of the body owning global vertex `vertex`, and its local index.
    fn locate(&self, vertex: usize) -> (String, usize) {
        self.bodies
            .iter()
            .find(|(b, _, _)| (b.vertex_start..b.vertex_start + b.vertex_count).contains(&vertex))
            .map(|(b, _, _)| (b.name.clone(), vertex - b.vertex_start))
            .unwrap_or_else(|| ("?".into(), vertex))
    }

    /// Makes the given global vertices follow `motion`.
    pub fn prescribe(&mut self, vertices: Vec<usize>, motion: Motion) -> &mut Self {
        self.prescriptions.push(Prescription { vertices, motion });
        self
    }

    /// Adds a constraint (global vertex indices); its name appears in errors and outputs.
    pub fn add_constraint(&mut self, constraint: Constraint) -> &mut Self {
        self.constraints.push(constraint);
        self
    }

    /// Adds a static plane collider (the normal is normalized).
    pub fn add_plane(&mut self, point: [f64; 3], normal: [f64; 3], material: ContactMaterial) -> Result<&mut Self> {
        let (p, n) = (Vec3::from(point), Vec3::from(normal));
        let k = self.planes.len();
        if p.iter().chain(n.iter()).any(|c| !c.is_finite()) || n.norm() == 0.0 {
            return Err(GelatinaError::Model(format!("plane {k}: the point and a non-zero normal must be finite")));
        }
        check_material(&material, &format!("plane {k}"))?;
        self.planes.push(PlaneCollider { point: p, normal: n.normalize(), material });
        Ok(self)
    }

    /// Adds a static triangle-mesh obstacle (outward normals towards the free side).
    pub fn add_obstacle(&mut self, vertices: Vec<Vec3>, faces: Vec<[usize; 3]>, material: ContactMaterial) -> Result<&mut Self> {
        let k = self.obstacles.len();
        if let Some(i) = vertices.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(GelatinaError::Model(format!("obstacle {k}: vertex {i} has a non-finite coordinate")));
        }
        if let Some(f) = faces.iter().position(|f| f.iter().any(|&i| i >= vertices.len())) {
            return Err(GelatinaError::Model(format!("obstacle {k}: face {f} refers to a vertex beyond its {} vertices", vertices.len())));
        }
        if faces.is_empty() {
            return Err(GelatinaError::Model(format!("obstacle {k} has no triangles")));
        }
        check_material(&material, &format!("obstacle {k}"))?;
        self.obstacles.push(Obstacle::new(vertices, faces, material));
        Ok(self)
    }

    /// Switches collisions off between bodies a and b (a = b: the body's self-collision).
    pub fn disable_collision(&mut self, a: usize, b: usize) -> Result<()> {
        self.body_mut(a)?;
        self.body_mut(b)?;
        self.no_collision.push((a.min(b), a.max(b)));
        Ok(())
    }

    /// Sets whether a body collides and its own contact material.
    pub fn set_contact(&mut self, body: usize, collides: bool, contact: BodyContact) -> Result<()> {
        let b = self.body_mut(body)?;
        let probe = ContactMaterial {
            static_friction: contact.friction.unwrap_or(0.0),
            kinetic_friction: contact.friction.unwrap_or(0.0),
            restitution: contact.restitution.unwrap_or(0.0),
        };
        check_material(&probe, &format!("body '{}'", b.name))?;
        b.collides = collides;
        b.contact = contact;
        Ok(())
    }

    /// Sets the drift stabilization of the hard constraints.
    pub fn baumgarte(&mut self, baumgarte: Baumgarte) -> &mut Self {
        self.baumgarte = baumgarte;
        self
    }

    /// Sets the resistance of the medium.
    pub fn drag(&mut self, drag: Drag) -> &mut Self {
        self.loads.drag = drag;
        self
    }

    /// Adds a (constant or keyframed) force on each of the given global vertices.
    pub fn add_point_force(&mut self, vertices: Vec<usize>, force: Keyframes) -> &mut Self {
        self.loads.point_forces.push(PointForce { vertices, force });
        self
    }

    /// Adds an impulse [N·s] on each of the given global vertices at `time` [s].
    pub fn add_impulse(&mut self, vertices: Vec<usize>, impulse: Vec3, time: f64) -> &mut Self {
        self.loads.impulses.push(Impulse { vertices, impulse, time });
        self
    }

    /// Adds a spring from a global vertex to a (possibly moving) anchor.
    pub fn add_spring(&mut self, spring: Spring) -> &mut Self {
        self.loads.springs.push(spring);
        self
    }

    /// Adds a user force callback.
    pub fn add_callback(&mut self, callback: Arc<dyn ForceCallback>) -> &mut Self {
        self.loads.callbacks.push(callback);
        self
    }

    fn validate_loads(&self) -> Result<()> {
        let d = &self.loads.drag;
        for (name, value) in [("linear drag", d.linear), ("quadratic drag", d.quadratic), ("medium density", d.medium_density)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(GelatinaError::Model(format!("{name} = {value} is invalid: use a finite number ≥ 0")));
            }
        }
        if d.wind.iter().any(|c| !c.is_finite()) {
            return Err(GelatinaError::Model(format!("wind {:?} must have finite components", d.wind.as_slice())));
        }
        for (k, s) in self.loads.springs.iter().enumerate() {
            if !(s.stiffness.is_finite() && s.stiffness >= 0.0 && s.damping.is_finite() && s.damping >= 0.0) {
                return Err(GelatinaError::Model(format!(
                    "spring {k}: stiffness {} and damping {} must be finite numbers ≥ 0",
                    s.stiffness, s.damping
                )));
            }
        }
        for (k, i) in self.loads.impulses.iter().enumerate() {
            if !i.time.is_finite() || i.time < 0.0 || i.impulse.iter().any(|c| !c.is_finite()) {
                return Err(GelatinaError::Model(format!(
                    "impulse {k}: time {} must be ≥ 0 and the impulse {:?} finite",
                    i.time,
                    i.impulse.as_slice()
                )));
            }
        }
        Ok(())
    }

    fn validate_constraints(&self, x: &[Vec3], vertex_eliminated: &[bool], pinned: &[bool]) -> Result<()> {
        let mut prescribed_by = vec![usize::MAX; x.len()];
        for (k, p) in self.prescriptions.iter().enumerate() {
            for &i in &p.vertices {
                let (body, local) = self.locate(i);
                if pinned[i] {
                    return Err(GelatinaError::Model(format!(
                        "vertex {local} of body '{body}' is both pinned and prescribed (prescription {k}); a vertex can be held one way only"
                    )));
                }
                if prescribed_by[i] != usize::MAX {
                    return Err(GelatinaError::Model(format!(
                        "vertex {local} of body '{body}' is prescribed twice (prescriptions {} and {k})",
                        prescribed_by[i]
                    )));
                }
                prescribed_by[i] = k;
            }
        }
        let (lo, hi) = x.iter().fold((Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
        let tolerance = INITIAL_GAP_RELATIVE * (hi - lo).norm();
        let v0 = vec![Vec3::zeros(); x.len()];
        for c in &self.constraints {
            if !(c.compliance.is_finite() && c.compliance >= 0.0) {
                return Err(GelatinaError::Model(format!(
                    "constraint '{}': compliance {} must be a finite number ≥ 0 (0 for a hard constraint)",
                    c.name, c.compliance
                )));
            }
            let vertices = c.kind.vertices();
            let mut sorted = vertices.clone();
            sorted.sort_unstable();
            sorted.dedup();
            if sorted.len() != vertices.len() {
                return Err(GelatinaError::Model(format!("constraint '{}' names the same vertex twice", c.name)));
            }
            match &c.kind {
                ConstraintKind::Distance { length, .. } if !(length.is_finite() && *length > 0.0) => {
                    return Err(GelatinaError::Model(format!(
                        "constraint '{}': the two vertices must start apart (distance {length})",
                        c.name
                    )));
                }
                ConstraintKind::Attach { weights, .. }
                    if weights.iter().any(|w| !w.is_finite()) || (weights.iter().sum::<f64>() - 1.0).abs() > 1e-9 =>
                {
                    return Err(GelatinaError::Model(format!(
                        "constraint '{}': barycentric coordinates {weights:?} must be finite and sum to 1",
                        c.name
                    )));
                }
                ConstraintKind::Plane { point, normal, .. } if point.iter().chain(normal.iter()).any(|v| !v.is_finite()) => {
                    return Err(GelatinaError::Model(format!("constraint '{}': the plane must be finite", c.name)));
                }
                ConstraintKind::Line { point, normals, .. }
                    if point.iter().chain(normals[0].iter()).chain(normals[1].iter()).any(|v| !v.is_finite()) =>
                {
                    return Err(GelatinaError::Model(format!("constraint '{}': the line must be finite", c.name)));
                }
                _ => {}
            }
            if c.compliance == 0.0 && vertices.iter().all(|&i| vertex_eliminated[i]) {
                continue; // reported by ConstraintSet::new with the constraint's name
            }
            let mut rows = vec![crate::constraint::Row::default(); c.kind.row_count()];
            c.kind.rows(x, &v0, &mut rows);
            let gap = rows.iter().map(|r| r.h * r.h).sum::<f64>().sqrt();
            if gap > tolerance {
                return Err(GelatinaError::Model(format!(
                    "constraint '{}' does not hold at the start: it is off by {gap:.3e} m (tolerance {tolerance:.1e} m); \
                     place the bodies so that it holds",
                    c.name
                )));
            }
        }
        Ok(())
    }

    /// Builds the read-only model: rest data per tet, mass matrix and its factorization,
    /// gravity forces and the tet colouring used by the force loop.
    pub fn finalize(&self) -> Result<Model> {
        if self.bodies.is_empty() {
            return Err(GelatinaError::Model("the scene has no bodies; add at least one".into()));
        }
        if self.gravity.iter().any(|c| !c.is_finite()) {
            return Err(GelatinaError::Model(format!("gravity {:?} must have finite components", self.gravity)));
        }
        let mut vertex_rest_x = Vec::new();
        let mut tet_vertices = Vec::new();
        let mut tet_material = Vec::new();
        let mut materials: Vec<Material> = Vec::new();
        let mut bodies = Vec::new();
        let mut surface_faces = Vec::new();
        for (body, mesh, material) in &self.bodies {
            let offset = vertex_rest_x.len();
            surface_faces.extend(Surface::of(mesh).face_vertices.iter().map(|f| f.map(|i| (i + offset) as u32)));
            if offset + mesh.vertex_count() > u32::MAX as usize {
                return Err(GelatinaError::Model("more than 2³² vertices are not supported".into()));
            }
            vertex_rest_x.extend_from_slice(&mesh.vertex_x);
            tet_vertices.extend(mesh.tet_vertices.iter().map(|t| t.map(|i| (i + offset) as u32)));
            let material_index = match materials.iter().position(|m| m == material) {
                Some(i) => i,
                None => {
                    materials.push(*material);
                    materials.len() - 1
                }
            };
            tet_material.extend(std::iter::repeat_n(material_index as u32, mesh.tet_count()));
            bodies.push(body.clone());
        }
        let n = vertex_rest_x.len();
        let tet_rest: Vec<TetRest> = tet_vertices
            .iter()
            .enumerate()
            .map(|(tet, t)| {
                let [x0, x1, x2, x3] = t.map(|i| vertex_rest_x[i as usize]);
                let dm = Mat3::from_columns(&[x1 - x0, x2 - x0, x3 - x0]);
                let volume = dm.determinant() / 6.0;
                let inverse_edges = dm.try_inverse().ok_or_else(|| GelatinaError::Model(format!("tet {tet} has a singular rest shape")))?;
                Ok(TetRest { inverse_edges, volume })
            })
            .collect::<Result<_>>()?;
        let tet_mass: Vec<f64> = tet_rest.iter().zip(&tet_material).map(|(r, &m)| r.volume * materials[m as usize].density).collect();
        let mass = MassMatrix::assemble(n, &tet_vertices, &tet_mass, self.mass_kind);
        let mut vertex_pinned = vec![false; n];
        for &p in &self.pinned {
            vertex_pinned[p] = true;
        }
        let pinned_vertices: Vec<usize> = (0..n).filter(|&i| vertex_pinned[i]).collect();
        if pinned_vertices.len() == n {
            return Err(GelatinaError::Model("every vertex is pinned; nothing would move".into()));
        }
        self.validate_loads()?;
        let prescribed_vertices: Vec<usize> = self.prescriptions.iter().flat_map(|p| p.vertices.iter().copied()).collect();
        let mut vertex_eliminated = vertex_pinned.clone();
        for &p in &prescribed_vertices {
            vertex_eliminated[p] = true;
        }
        self.validate_constraints(&vertex_rest_x, &vertex_eliminated, &vertex_pinned)?;
        for b in bodies.iter().filter(|b: &&Body| b.contact.impact == ImpactResponse::Rigid) {
            if let Some(i) = (b.vertex_start..b.vertex_start + b.vertex_count).find(|&i| vertex_eliminated[i]) {
                return Err(GelatinaError::Model(format!(
                    "body '{}': rigid impacts need a free body, but its vertex {} is {}; use vertex impacts for it",
                    b.name,
                    i - b.vertex_start,
                    if vertex_pinned[i] { "pinned" } else { "prescribed" }
                )));
            }
        }
        if vertex_eliminated.iter().all(|&e| e) {
            return Err(GelatinaError::Model("every vertex is pinned or prescribed; nothing would move".into()));
        }
        let mass_solver = MassSolver::new(&mass, &vertex_eliminated, self.mass_solve)?;
        let constraints = ConstraintSet::new(self.constraints.clone(), self.baumgarte, &vertex_rest_x, &vertex_eliminated, &mass_solver)?;
        let mut event_times: Vec<f64> = self.loads.impulses.iter().map(|i| i.time).collect();
        event_times.extend(self.prescriptions.iter().flat_map(|p| p.motion.rate_jumps()));
        event_times.sort_by(f64::total_cmp);
        event_times.dedup();
        let reaction_vertices = pinned_vertices.iter().chain(&prescribed_vertices).copied().collect();
        let vertex_gravity_force = mass.lumped.iter().map(|&m| self.gravity * m).collect();
        let coloring = TetColoring::new(n, &tet_vertices, &tet_rest, &tet_material, tet_vertices.len() >= PARALLEL_MIN_TETS);
        let extent = {
            let (lo, hi) = vertex_rest_x
                .iter()
                .fold((Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
            (hi - lo).norm().max(f64::MIN_POSITIVE)
        };
        let mut collision_vertices = Vec::new();
        for (bi, (body, mesh, _)) in self.bodies.iter().enumerate() {
            if !body.collides {
                continue;
            }
            for v in Surface::of(mesh).vertices {
                let g = body.vertex_start + v;
                if !vertex_eliminated[g] {
                    collision_vertices.push((g, bi));
                }
            }
        }
        for (k, plane) in self.planes.iter().enumerate() {
            for &(g, _) in &collision_vertices {
                let depth = -plane.gap(vertex_rest_x[g]);
                if depth > INITIAL_PENETRATION_RELATIVE * extent {
                    let (body, local) = self.locate(g);
                    return Err(GelatinaError::Model(format!(
                        "body '{body}' starts intersecting plane {k}: its vertex {local} is {depth:.3e} m inside; \
                         move the body (or the plane) so that they start apart"
                    )));
                }
            }
        }
        for (k, obstacle) in self.obstacles.iter().enumerate() {
            for &(g, _) in &collision_vertices {
                let x = vertex_rest_x[g];
                let Some((face, _)) = obstacle.nearest_face(x, INITIAL_SEARCH_RELATIVE * extent) else { continue };
                let [a, b, c] = obstacle.corners(face);
                let depth = -(b - a).cross(&(c - a)).normalize().dot(&(x - a));
                if depth > INITIAL_PENETRATION_RELATIVE * extent {
                    let (body, local) = self.locate(g);
                    return Err(GelatinaError::Model(format!(
                        "body '{body}' starts intersecting obstacle {k}: its vertex {local} is {depth:.3e} m behind face {face}; \
                         move the body (or the obstacle) so that they start apart"
                    )));
                }
            }
        }
        let collision_surfaces = self.collision_surfaces(&surface_faces, &vertex_eliminated);
        self.check_surfaces_apart(&collision_surfaces, &vertex_rest_x)?;
        Ok(Model {
            vertex_rest_x,
            tet_vertices,
            tet_rest,
            tet_material,
            materials,
            bodies,
            mass,
            mass_solver,
            gravity: self.gravity,
            vertex_gravity_force,
            vertex_pinned,
            pinned_vertices,
            coloring,
            prescriptions: self.prescriptions.clone(),
            prescribed_vertices,
            vertex_eliminated,
            reaction_vertices,
            constraints,
            loads: self.loads.clone(),
            surface_faces,
            event_times,
            planes: self.planes.clone(),
            obstacles: self.obstacles.clone(),
            collision_vertices,
            contact_gap: CONTACT_GAP_RELATIVE * extent,
            capture_depth: CAPTURE_DEPTH_RELATIVE * extent,
            collision_surfaces,
            thickness: THICKNESS_RELATIVE * extent,
        })
    }

    /// The surfaces of colliding bodies and which of their pairs collide. A body whose surface
    /// is wholly pinned or prescribed is kept (others hit it) but never paired with itself.
    fn collision_surfaces(&self, surface_faces: &[[u32; 3]], eliminated: &[bool]) -> CollisionSurfaces {
        let mut surfaces = Vec::new();
        for (bi, (body, mesh, _)) in self.bodies.iter().enumerate() {
            if !body.collides {
                continue;
            }
            let range = body.vertex_start..body.vertex_start + body.vertex_count;
            let faces: Vec<[usize; 3]> = surface_faces.iter().map(|f| f.map(|i| i as usize)).filter(|f| range.contains(&f[0])).collect();
            let tets = mesh.tet_vertices.iter().map(|t| t.map(|i| i + body.vertex_start));
            surfaces.push(CollisionSurface::new(bi, faces).with_tets(tets));
        }
        // Bodies held together by a joint, attachment or distance touch there by design: they do
        // not collide with each other (as in most engines), so contacts do not fight the joint.
        let body_of = |v: usize| self.bodies.iter().position(|(b, _, _)| (b.vertex_start..b.vertex_start + b.vertex_count).contains(&v));
        let mut joined = Vec::new();
        for c in &self.constraints {
            let (a, b) = match c.kind {
                ConstraintKind::Joint { a, b } | ConstraintKind::Distance { a, b, .. } => (a, b),
                ConstraintKind::Attach { vertex, host, .. } => (vertex, host[0]),
                ConstraintKind::Plane { .. } | ConstraintKind::Line { .. } => continue,
            };
            if let (Some(a), Some(b)) = (body_of(a), body_of(b)) {
                if a != b {
                    joined.push((a.min(b), a.max(b)));
                }
            }
        }
        let mut pairs = Vec::new();
        let moves = |s: &CollisionSurface| s.faces.iter().flatten().any(|&i| !eliminated[i]);
        for (s, a) in surfaces.iter().enumerate() {
            for (t, b) in surfaces.iter().enumerate().skip(s) {
                let off = self.no_collision.contains(&(a.body, b.body)) || joined.contains(&(a.body, b.body));
                if !off && (moves(a) || moves(b)) && (s != t || moves(a)) {
                    pairs.push((s, t));
                }
            }
        }
        // Obstacles' surfaces, their vertices numbered after the model's: their vertices and
        // edges against the moving bodies' faces and edges.
        let bodies = surfaces.len();
        let (mut fixed_points, mut fixed_owner) = (Vec::new(), Vec::new());
        for (k, obstacle) in self.obstacles.iter().enumerate() {
            let base = eliminated.len() + fixed_points.len();
            fixed_points.extend_from_slice(&obstacle.vertices);
            fixed_owner.extend(std::iter::repeat_n(k, obstacle.vertices.len()));
            let t = surfaces.len();
            let faces = obstacle.faces.iter().map(|f| f.map(|i| i + base - eliminated.len())).collect();
            let mut surface = CollisionSurface::fixed(k, faces, &fixed_points);
            surface.renumber(eliminated.len());
            surfaces.push(surface);
            pairs.extend((0..bodies).filter(|&s| moves(&surfaces[s])).map(|s| (s, t)));
        }
        CollisionSurfaces { surfaces, pairs, fixed_points, fixed_owner }
    }

    /// Rejects surfaces that start intersecting each other (or themselves), naming the bodies
    /// and the triangles.
    fn check_surfaces_apart(&self, surfaces: &CollisionSurfaces, x: &[Vec3]) -> Result<()> {
        if surfaces.pairs.iter().all(|&(_, t)| surfaces.surfaces[t].fixed) {
            return Ok(());
        }
        let (mut faces, mut group) = (Vec::new(), Vec::new());
        // Bodies against bodies (obstacles are checked vertex by vertex, above).
        for (s, surface) in surfaces.surfaces.iter().enumerate().filter(|(_, s)| !s.fixed) {
            faces.extend_from_slice(&surface.faces);
            group.extend(std::iter::repeat_n(s, surface.faces.len()));
        }
        let hits = intersecting_triangles(x, &faces, &group, |g, h| surfaces.pairs.contains(&(g, h)));
        let Some(&(i, j)) = hits.first() else { return Ok(()) };
        let describe = |k: usize| {
            let (body, _) = self.locate(faces[k][0]);
            let start = self.bodies[surfaces.surfaces[group[k]].body].0.vertex_start;
            (body, faces[k].map(|v| v - start))
        };
        let ((body_i, tri_i), (body_j, tri_j)) = (describe(i), describe(j));
        let what = if group[i] == group[j] {
            format!("body '{body_i}' starts intersecting itself")
        } else {
            format!("bodies '{body_i}' and '{body_j}' start intersecting")
        };
        Err(GelatinaError::Model(format!(
            "{what}: its surface triangle {tri_i:?} crosses {}triangle {tri_j:?} ({} intersecting triangle pairs in all); \
             move the bodies apart, or switch their collisions off",
            if group[i] == group[j] { String::new() } else { format!("'{body_j}' surface ") },
            hits.len()
        )))
    }
}
