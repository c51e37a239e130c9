//! The collision view of the model ([`CollisionModel`]): which vertices and surfaces collide,
//! which pairs of surfaces (or a surface with itself) are tested, the obstacles' surfaces, and
//! the distances, all scaled by the model's size, that decide when surfaces touch.

use super::builder::ModelBuilder;
use super::{Body, Holds};
use crate::collision::{CollisionBody, CollisionModel, CollisionSurface, CollisionSurfaces, ContactResponse};
use crate::constraint::ConstraintKind;
use crate::error::{GelatinaError, Result};
use crate::mesh::Surface;
use crate::Vec3;

/// Surfaces (between bodies or within one) keep this fraction of the model's size between
/// them: room for the error of the dense output between detections, still invisible.
pub const THICKNESS_RELATIVE: f64 = 1e-4;
/// Surface vertices within this fraction of the model's size of a static collider count as
/// touching it: far above rounding, far below anything visible. (Between surfaces, touching is
/// half a thickness.)
pub const CONTACT_GAP_RELATIVE: f64 = 1e-6;
/// Vertices behind an obstacle face by up to this fraction of the model's size are pushed back
/// out (deeper ones are taken to be on the far side of a thin obstacle).
pub const CAPTURE_DEPTH_RELATIVE: f64 = 1e-2;

/// How far apart surfaces are kept and when they touch, as fractions of the model's size (the
/// diagonal of its bounding box): a tunable value whose defaults are the constants above.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionParameters {
    /// Separation surfaces keep between them, relative to the model's size.
    pub thickness_relative: f64,
    /// A vertex within this of a static collider touches it, relative to the model's size.
    pub contact_gap_relative: f64,
    /// A vertex this far behind an obstacle face is still pushed out, relative to the model's size.
    pub capture_depth_relative: f64,
}

impl Default for CollisionParameters {
    fn default() -> Self {
        CollisionParameters {
            thickness_relative: THICKNESS_RELATIVE,
            contact_gap_relative: CONTACT_GAP_RELATIVE,
            capture_depth_relative: CAPTURE_DEPTH_RELATIVE,
        }
    }
}

impl CollisionParameters {
    /// Checks that each is a finite fraction in (0, 1); the message names the bad one.
    pub fn validate(&self) -> Result<()> {
        for (name, value) in [
            ("thickness_relative", self.thickness_relative),
            ("contact_gap_relative", self.contact_gap_relative),
            ("capture_depth_relative", self.capture_depth_relative),
        ] {
            if !(value.is_finite() && value > 0.0 && value < 1.0) {
                return Err(GelatinaError::Model(format!(
                    "collision {name} = {value} is invalid: use a fraction of the model's size between 0 and 1"
                )));
            }
        }
        Ok(())
    }
}

impl ModelBuilder {
    /// Sets how contacts respond (solver sweeps, bounce and stick speeds, friction rates,
    /// stabilization).
    pub fn contact_response(&mut self, response: ContactResponse) -> Result<&mut Self> {
        response.validate()?;
        self.contact_response = response;
        Ok(self)
    }

    /// Sets how far apart surfaces are kept and when they touch.
    pub fn collision_parameters(&mut self, parameters: CollisionParameters) -> Result<&mut Self> {
        parameters.validate()?;
        self.collision_parameters = parameters;
        Ok(self)
    }

    /// The collision view of the model with rest positions `x`, surface faces `surface_faces`
    /// and size `extent` [m]; errors when a body starts inside a collider or another body.
    pub(super) fn collision_model(
        &self,
        bodies: &[Body],
        holds: &Holds,
        x: &[Vec3],
        surface_faces: &[[u32; 3]],
        extent: f64,
    ) -> Result<CollisionModel> {
        let eliminated = &holds.vertex_eliminated;
        let mut vertices = Vec::new();
        for (bi, (body, mesh, _)) in self.bodies.iter().enumerate() {
            if !body.collides {
                continue;
            }
            for v in Surface::of(mesh).vertices {
                let g = body.vertex_start + v;
                if !eliminated[g] {
                    vertices.push((g, bi));
                }
            }
        }
        self.check_colliders_apart(x, &vertices, extent)?;
        let surfaces = self.collision_surfaces(surface_faces, eliminated);
        self.check_surfaces_apart(&surfaces, x)?;
        Ok(CollisionModel {
            bodies: bodies.iter().map(|b| CollisionBody { vertices: b.vertices(), contact: b.contact }).collect(),
            vertex_eliminated: eliminated.clone(),
            planes: self.planes.clone(),
            obstacles: self.obstacles.clone(),
            vertices,
            contact_gap: self.collision_parameters.contact_gap_relative * extent,
            capture_depth: self.collision_parameters.capture_depth_relative * extent,
            surfaces,
            response: self.contact_response,
            thickness: self.collision_parameters.thickness_relative * extent,
        })
    }

    /// The surfaces of colliding bodies and which of their pairs collide. A body whose surface
    /// is wholly pinned or prescribed is kept (others hit it) but never paired with itself.
    pub(super) fn collision_surfaces(&self, surface_faces: &[[u32; 3]], eliminated: &[bool]) -> CollisionSurfaces {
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
        let body_of = |v: usize| super::body_of_vertex(&self.bodies, v, |(b, _, _)| b.vertex_start);
        let mut joined = Vec::new();
        for c in &self.constraints {
            let (a, b) = match c.kind {
                ConstraintKind::Joint { a, b } | ConstraintKind::Distance { a, b, .. } => (a, b),
                ConstraintKind::Attach { vertex, host, .. } => (vertex, host[0]),
                ConstraintKind::Plane { .. } | ConstraintKind::Line { .. } => continue,
            };
            let (a, b) = (body_of(a), body_of(b));
            if a != b {
                joined.push((a.min(b), a.max(b)));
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
}
