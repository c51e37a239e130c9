//! The builder's API: bodies, holds, constraints, loads and colliders. Every method checks its
//! input on entry (vertex indices, names, finite values, ranges) and returns a `Result`, so a
//! bad call is an error that names what is wrong, never a panic in `finalize`.

use std::sync::Arc;

use super::collision_setup::CollisionParameters;
use super::ids::{indices, BodyId, VertexId};
use super::validation::{check_constraint, check_material};
use super::Body;
use crate::collision::{BodyContact, ContactMaterial, ContactResponse, Obstacle, PlaneCollider};
use crate::constraint::{Baumgarte, Constraint, ConstraintKind, Keyframes, Motion, Prescription};
use crate::error::{GelatinaError, Result};
use crate::force::{Drag, ForceCallback, Impulse, Loads, PointForce, Spring};
use crate::mass::{MassKind, MassSolveMethod};
use crate::material::Material;
use crate::mesh::TetMesh;
use crate::Vec3;

/// Collects bodies, materials, holds, constraints, loads and colliders; [`ModelBuilder::finalize`]
/// makes the [`super::Model`].
#[derive(Debug, Clone)]
pub struct ModelBuilder {
    pub(super) gravity: Vec3,
    pub(super) mass_kind: MassKind,
    pub(super) mass_solve: MassSolveMethod,
    pub(super) bodies: Vec<(Body, TetMesh, BodyMaterials)>,
    pub(super) pinned: Vec<usize>,
    pub(super) prescriptions: Vec<Prescription>,
    pub(super) constraints: Vec<Constraint>,
    pub(super) baumgarte: Baumgarte,
    pub(super) loads: Loads,
    pub(super) planes: Vec<PlaneCollider>,
    pub(super) obstacles: Vec<Obstacle>,
    /// Body pairs (a ≤ b) that do not collide with each other; (a, a): no self-collision.
    pub(super) no_collision: Vec<(usize, usize)>,
    /// How far apart surfaces are kept and when they touch.
    pub(super) collision_parameters: CollisionParameters,
    /// How contacts respond.
    pub(super) contact_response: ContactResponse,
}

/// A body's materials: the list its tets take materials from, and each tet's index into it
/// (empty: every tet takes the first).
#[derive(Debug, Clone)]
pub(super) struct BodyMaterials {
    pub(super) materials: Vec<Material>,
    pub(super) tet_material: Vec<u32>,
}

impl BodyMaterials {
    fn uniform(material: Material) -> Self {
        BodyMaterials { materials: vec![material], tet_material: Vec::new() }
    }
}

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
            collision_parameters: CollisionParameters::default(),
            contact_response: ContactResponse::default(),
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

    /// Number of vertices of the bodies added so far (global indices are below it).
    pub fn vertex_count(&self) -> usize {
        self.bodies.last().map_or(0, |(b, _, _)| b.vertex_start + b.vertex_count)
    }

    /// Adds a body with its mesh already in place (world coordinates); returns its id.
    pub fn add_body(&mut self, name: &str, mesh: TetMesh, material: Material) -> Result<BodyId> {
        if self.bodies.iter().any(|(b, _, _)| b.name == name) {
            return Err(GelatinaError::Model(format!("a body named '{name}' already exists; body names must be unique")));
        }
        if self.vertex_count() + mesh.vertex_count() > u32::MAX as usize {
            return Err(GelatinaError::Model("more than 2³² vertices are not supported".into()));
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
        self.bodies.push((body, mesh, BodyMaterials::uniform(material)));
        Ok(BodyId(self.bodies.len() - 1))
    }

    /// Gives a body's tets materials by region: tet `t` of the body (in its mesh's order) takes
    /// `materials[tet_material[t]]`. Replaces the material given to [`Self::add_body`].
    pub fn set_tet_materials(&mut self, body: BodyId, materials: Vec<Material>, tet_material: Vec<u32>) -> Result<()> {
        let count = self.bodies.len();
        let (b, mesh, slot) = self.bodies.get_mut(body.0).ok_or_else(|| no_body(body, count))?;
        if materials.is_empty() {
            return Err(GelatinaError::Model(format!("body '{}': give at least one material", b.name)));
        }
        if tet_material.len() != mesh.tet_count() {
            return Err(GelatinaError::Model(format!(
                "body '{}': {} per-tet materials given for {} tets; give one per tet",
                b.name,
                tet_material.len(),
                mesh.tet_count()
            )));
        }
        if let Some((tet, &m)) = tet_material.iter().enumerate().find(|&(_, &m)| m as usize >= materials.len()) {
            return Err(GelatinaError::Model(format!(
                "body '{}': tet {tet} takes material {m}, but only {} materials are given (0..{})",
                b.name,
                materials.len(),
                materials.len()
            )));
        }
        *slot = BodyMaterials { materials, tet_material };
        Ok(())
    }

    /// Sets a body's initial linear velocity [m/s] and angular velocity about its centre of mass
    /// [rad/s].
    pub fn set_initial_motion(&mut self, body: BodyId, velocity: [f64; 3], angular_velocity: [f64; 3]) -> Result<()> {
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

    fn body_mut(&mut self, body: BodyId) -> Result<&mut Body> {
        let count = self.bodies.len();
        self.bodies.get_mut(body.0).map(|(b, _, _)| b).ok_or_else(|| no_body(body, count))
    }

    /// Pins the given vertices of `body` (indices local to the body).
    pub fn pin(&mut self, body: BodyId, vertices: &[usize]) -> Result<()> {
        let globals = vertices.iter().map(|&v| self.global_vertex(body, v)).collect::<Result<Vec<_>>>()?;
        self.pinned.extend(indices(&globals));
        Ok(())
    }

    /// The global index of vertex `vertex` of `body`; the error names both.
    pub fn global_vertex(&self, body: BodyId, vertex: usize) -> Result<VertexId> {
        let (b, _, _) = self.bodies.get(body.0).ok_or_else(|| no_body(body, self.bodies.len()))?;
        if vertex >= b.vertex_count {
            return Err(GelatinaError::Model(format!(
                "body '{}' has {} vertices (valid indices 0..{}); there is no vertex {vertex}",
                b.name, b.vertex_count, b.vertex_count
            )));
        }
        Ok(VertexId(b.vertex_start + vertex))
    }

    /// The global vertex indices of tet `tet` of `body`.
    pub fn global_tet(&self, body: BodyId, tet: usize) -> Result<[VertexId; 4]> {
        let (b, mesh, _) = self.bodies.get(body.0).ok_or_else(|| no_body(body, self.bodies.len()))?;
        let t = mesh.tet_vertices.get(tet).ok_or_else(|| {
            GelatinaError::Model(format!(
                "body '{}' has {} tets (valid indices 0..{}); there is no tet {tet}",
                b.name, b.tet_count, b.tet_count
            ))
        })?;
        Ok(t.map(|i| VertexId(i + b.vertex_start)))
    }

    /// The name of the body owning global vertex `vertex`, and its local index.
    pub(super) fn locate(&self, vertex: usize) -> (String, usize) {
        let i = super::body_of_vertex(&self.bodies, vertex, |(b, _, _)| b.vertex_start);
        let (b, _, _) = &self.bodies[i];
        (b.name.clone(), vertex - b.vertex_start)
    }

    /// Checks that `vertices` (global indices) are not empty and name existing vertices.
    fn check_vertices(&self, vertices: &[usize], what: &str) -> Result<()> {
        if vertices.is_empty() {
            return Err(GelatinaError::Model(format!("{what} has no vertices")));
        }
        let n = self.vertex_count();
        match vertices.iter().find(|&&i| i >= n) {
            Some(bad) => Err(GelatinaError::Model(format!(
                "{what}: there is no vertex {bad}; the bodies added so far have {n} vertices (global indices 0..{n})"
            ))),
            None => Ok(()),
        }
    }

    /// Makes the given global vertices follow `motion`.
    pub fn prescribe(&mut self, vertices: &[VertexId], motion: Motion) -> Result<&mut Self> {
        let vertices = indices(vertices);
        self.check_vertices(&vertices, &format!("prescription {}", self.prescriptions.len()))?;
        self.prescriptions.push(Prescription { vertices, motion });
        Ok(self)
    }

    /// Adds a constraint (global vertex indices); its name, unique in the model, appears in
    /// errors and outputs.
    pub fn add_constraint(&mut self, constraint: Constraint) -> Result<&mut Self> {
        self.check_vertices(&constraint.kind.vertices(), &format!("constraint '{}'", constraint.name))?;
        if let Some(k) = self.constraints.iter().position(|c| c.name == constraint.name) {
            return Err(GelatinaError::Model(format!(
                "constraint {} ({}) is named '{}', as constraint {k} ({}) already is; constraint names must be unique",
                self.constraints.len(),
                constraint.kind.kind_name(),
                constraint.name,
                self.constraints[k].kind.kind_name()
            )));
        }
        check_constraint(&constraint)?;
        self.constraints.push(constraint);
        Ok(self)
    }

    /// Adds a ball joint: `a` and `b` coincide (compliance [m/N] > 0: a stiff spring).
    pub fn add_joint(&mut self, name: &str, a: VertexId, b: VertexId, compliance: f64) -> Result<&mut Self> {
        self.add_constraint(Constraint { name: name.to_owned(), kind: ConstraintKind::Joint { a: a.0, b: b.0 }, compliance })
    }

    /// Holds `vertex` at barycentric `weights` (summing to 1) of the tet with corners `host`.
    pub fn add_attachment(
        &mut self,
        name: &str,
        vertex: VertexId,
        host: [VertexId; 4],
        weights: [f64; 4],
        compliance: f64,
    ) -> Result<&mut Self> {
        let kind = ConstraintKind::Attach { vertex: vertex.0, host: host.map(|v| v.0), weights };
        self.add_constraint(Constraint { name: name.to_owned(), kind, compliance })
    }

    /// Keeps `vertex` on the plane through `point` [m] with normal `normal` (any non-zero length).
    pub fn add_plane_constraint(&mut self, name: &str, vertex: VertexId, point: Vec3, normal: Vec3, compliance: f64) -> Result<&mut Self> {
        let kind = ConstraintKind::plane(vertex.0, point, normal).ok_or_else(|| {
            GelatinaError::Model(format!(
                "constraint '{name}': the plane's normal {:?} must be a finite non-zero vector",
                normal.as_slice()
            ))
        })?;
        self.add_constraint(Constraint { name: name.to_owned(), kind, compliance })
    }

    /// Adds a constraint that keeps global vertex `vertex` on the line through `point` [m] along
    /// `direction` (any non-zero length).
    pub fn add_line(&mut self, name: &str, vertex: VertexId, point: Vec3, direction: Vec3, compliance: f64) -> Result<&mut Self> {
        let kind = ConstraintKind::line(vertex.0, point, direction).ok_or_else(|| {
            GelatinaError::Model(format!(
                "constraint '{name}': the line's direction {:?} must be a finite non-zero vector",
                direction.as_slice()
            ))
        })?;
        self.add_constraint(Constraint { name: name.to_owned(), kind, compliance })
    }

    /// Adds a constraint that keeps global vertices `a` and `b` at their rest distance.
    pub fn add_distance(&mut self, name: &str, a: VertexId, b: VertexId, compliance: f64) -> Result<&mut Self> {
        let (a, b) = (a.0, b.0);
        self.check_vertices(&[a, b], &format!("constraint '{name}'"))?;
        let (xa, xb) = (self.rest_position(a), self.rest_position(b));
        let kind = ConstraintKind::Distance { a, b, length: (xa - xb).norm() };
        self.add_constraint(Constraint { name: name.to_owned(), kind, compliance })
    }

    /// Rest position of global vertex `i` (which must exist).
    fn rest_position(&self, i: usize) -> Vec3 {
        let b = super::body_of_vertex(&self.bodies, i, |(b, _, _)| b.vertex_start);
        let (body, mesh, _) = &self.bodies[b];
        mesh.vertex_x[i - body.vertex_start]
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
    pub fn disable_collision(&mut self, a: BodyId, b: BodyId) -> Result<()> {
        self.body_mut(a)?;
        self.body_mut(b)?;
        self.no_collision.push((a.0.min(b.0), a.0.max(b.0)));
        Ok(())
    }

    /// Sets whether a body collides at all (with colliders, other bodies and itself) and its
    /// own contact coefficients.
    pub fn set_contact(&mut self, body: BodyId, collides: bool, contact: BodyContact) -> Result<()> {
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
    pub fn baumgarte(&mut self, baumgarte: Baumgarte) -> Result<&mut Self> {
        let Baumgarte { frequency, damping_ratio } = baumgarte;
        if !(frequency.is_finite() && frequency >= 0.0 && damping_ratio.is_finite() && damping_ratio >= 0.0) {
            return Err(GelatinaError::Model(format!(
                "constraint stabilization: frequency {frequency} and damping ratio {damping_ratio} must be finite numbers ≥ 0"
            )));
        }
        self.baumgarte = baumgarte;
        Ok(self)
    }

    /// Sets the resistance of the medium.
    pub fn drag(&mut self, drag: Drag) -> Result<&mut Self> {
        for (name, value) in [("linear drag", drag.linear), ("quadratic drag", drag.quadratic), ("medium density", drag.medium_density)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(GelatinaError::Model(format!("{name} = {value} is invalid: use a finite number ≥ 0")));
            }
        }
        if drag.wind.iter().any(|c| !c.is_finite()) {
            return Err(GelatinaError::Model(format!("wind {:?} must have finite components", drag.wind.as_slice())));
        }
        self.loads.drag = drag;
        Ok(self)
    }

    /// Adds a (constant or keyframed) force on each of the given global vertices.
    pub fn add_point_force(&mut self, vertices: &[VertexId], force: Keyframes) -> Result<&mut Self> {
        let vertices = indices(vertices);
        self.check_vertices(&vertices, &format!("force {}", self.loads.point_forces.len()))?;
        self.loads.point_forces.push(PointForce { vertices, force });
        Ok(self)
    }

    /// Adds an impulse [N·s] on each of the given global vertices at `time` [s].
    pub fn add_impulse(&mut self, vertices: &[VertexId], impulse: Vec3, time: f64) -> Result<&mut Self> {
        let vertices = indices(vertices);
        let k = self.loads.impulses.len();
        self.check_vertices(&vertices, &format!("impulse {k}"))?;
        if !time.is_finite() || time < 0.0 || impulse.iter().any(|c| !c.is_finite()) {
            return Err(GelatinaError::Model(format!(
                "impulse {k}: time {time} must be ≥ 0 and the impulse {:?} finite",
                impulse.as_slice()
            )));
        }
        self.loads.impulses.push(Impulse { vertices, impulse, time });
        Ok(self)
    }

    /// Adds a spring [N/m] with damper [N·s/m] from `vertex` to a (possibly moving) anchor [m].
    pub fn add_spring(&mut self, vertex: VertexId, anchor: Keyframes, stiffness: f64, damping: f64) -> Result<&mut Self> {
        let spring = Spring { vertex: vertex.0, anchor, stiffness, damping };
        let k = self.loads.springs.len();
        self.check_vertices(&[spring.vertex], &format!("spring {k}"))?;
        if !(spring.stiffness.is_finite() && spring.stiffness >= 0.0 && spring.damping.is_finite() && spring.damping >= 0.0) {
            return Err(GelatinaError::Model(format!(
                "spring {k}: stiffness {} and damping {} must be finite numbers ≥ 0",
                spring.stiffness, spring.damping
            )));
        }
        self.loads.springs.push(spring);
        Ok(self)
    }

    /// Adds a user force callback.
    pub fn add_callback(&mut self, callback: Arc<dyn ForceCallback>) -> &mut Self {
        self.loads.callbacks.push(callback);
        self
    }
}

fn no_body(body: BodyId, count: usize) -> GelatinaError {
    GelatinaError::Model(format!("there is no body {}; the model has {count} bodies", body.0))
}
