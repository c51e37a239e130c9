//! What collision code needs of a model, and nothing more (as ipc-toolkit's `CollisionMesh`):
//! the colliders, the colliding surfaces and vertices, the bodies' vertex ranges and contact
//! coefficients, and the distances that set when surfaces touch. Built by the model's
//! collision set-up; collision code never sees the whole model.

use std::ops::Range;

use super::contact_material::BodyContact;
use super::contact_response::ContactResponse;
use super::geometry::obstacle::Obstacle;
use super::geometry::plane::PlaneCollider;
use super::geometry::surfaces::CollisionSurfaces;

/// One body as collisions see it.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionBody {
    /// Its global vertex indices.
    pub vertices: Range<usize>,
    /// Its own contact coefficients and impact response.
    pub contact: BodyContact,
}

/// The collision view of a model.
#[derive(Debug, Clone)]
pub struct CollisionModel {
    /// Every body, in the model's order (whether it collides or not).
    pub bodies: Vec<CollisionBody>,
    /// Whether each of the model's vertices is pinned or prescribed (moved by no contact),
    /// length vertex_count.
    pub vertex_eliminated: Vec<bool>,
    /// Static plane colliders.
    pub planes: Vec<PlaneCollider>,
    /// Static triangle-mesh obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Free surface vertices of colliding bodies, with their body's index.
    pub vertices: Vec<(usize, usize)>,
    /// A vertex within this gap of a static collider touches it [m] (far above rounding, far
    /// below anything visible). Between surfaces the touching gap is half a `thickness`.
    pub contact_gap: f64,
    /// A vertex this far behind an obstacle face (it went in between contact events) is still a
    /// contact of that face, and pushed back out [m].
    pub capture_depth: f64,
    /// Surfaces of colliding bodies and the pairs of them (or one with itself) that collide.
    pub surfaces: CollisionSurfaces,
    /// How contacts respond.
    pub response: ContactResponse,
    /// Separation [m] that surfaces keep between them (between bodies and within one): contacts
    /// hold their gaps at this distance, and continuous detection stops motion at half of it.
    pub thickness: f64,
}

impl CollisionModel {
    /// Number of the model's vertices (obstacles' vertices are numbered after them).
    pub fn vertex_count(&self) -> usize {
        self.vertex_eliminated.len()
    }

    /// The body that vertex `i` belongs to (bodies are contiguous ranges of vertices).
    pub fn body_of_vertex(&self, i: usize) -> usize {
        self.bodies.partition_point(|b| b.vertices.start <= i) - 1
    }

    /// Whether bodies touch anything but themselves: a plane, an obstacle or another body
    /// (what makes the run's default integrator the implicit barrier method).
    pub fn has_contact(&self) -> bool {
        !(self.planes.is_empty() && self.obstacles.is_empty()) || self.surfaces.pairs.iter().any(|&(s, t)| s != t)
    }

    /// Whether the model has anything to collide with: then the simulator detects contacts and
    /// the run records them.
    pub fn is_active(&self) -> bool {
        !(self.planes.is_empty() && self.obstacles.is_empty() && self.surfaces.pairs.is_empty())
    }
}
