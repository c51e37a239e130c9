//! Collisions (docs/physics.md §9): distances and continuous detection between surface primitives,
//! static plane colliders, and contact response through the mass matrix.

//!
//! Layout: `geometry/` (distances, hierarchies, CCD, intersection, surfaces, planes, obstacles);
//! `contact_material.rs` (the vocabulary: coefficients, impact response, combine rules, a leaf);
//! `collision_model.rs` (the view of a model collision code takes); `detector.rs` (which contacts
//! there are, and the earliest new one over a step); `contact.rs` (a contact and when it
//! touches); `contact_response.rs` (the response's tunables); `contact_solve.rs` and
//! `rigid_impact.rs` (the response).

mod collision_model;
mod contact;
mod contact_material;
mod contact_response;
mod contact_solve;
mod detector;
mod geometry;
mod rigid_impact;

pub use collision_model::{CollisionBody, CollisionModel};
pub use contact::{Contact, ContactSource, Touch, GEOMETRY_REFRESH};
pub use contact_material::{BodyContact, ContactMaterial, ImpactResponse, DEFAULT_BODY_FRICTION};
pub use contact_response::{
    ContactResponse, APPROACH_SPEED, CONTACT_DAMPING_RATIO, CONTACT_FREQUENCY, PGS_SWEEPS, PGS_TOLERANCE, RESTING_SPEED, SLIDE_RATE,
    SLIP_SPEED, STICK_RATE, STICK_SPEED,
};
pub use contact_solve::{ContactSet, ContactWorkspace};
pub use detector::{Detector, Flag};
pub use geometry::bvh::{Aabb, Bvh};
pub use geometry::ccd::{ccd, ccd_counted, CcdOptions, PairKind, MAX_ITERATIONS, ROUNDING_FLOOR};
pub use geometry::distance::{point_segment_sq, point_triangle, point_triangle_sq, segment_segment, segment_segment_sq};
pub use geometry::intersection::{intersecting_triangles, triangles_intersect};
pub use geometry::obstacle::Obstacle;
pub use geometry::pair_distance::{distance_type, edge_mollifier, project_psd12, DistanceType, Mat12, PairBarrier, Vec12, EDGE_PARALLEL};
pub use geometry::plane::PlaneCollider;
pub use geometry::surfaces::{Candidate, CollisionSurface, CollisionSurfaces, SurfaceWorkspace};
