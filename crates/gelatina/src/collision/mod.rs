//! Collisions (DESIGN §9): distances and continuous detection between surface primitives,
//! static plane colliders, and contact response through the mass matrix.

mod bvh;
mod ccd;
mod collision_model;
mod contact;
mod contact_solve;
mod detector;
mod distance;
mod intersection;
mod obstacle;
mod plane;
mod rigid_impact;
mod surfaces;

pub use bvh::{Aabb, Bvh};
pub use ccd::{ccd, ccd_counted, CcdOptions, PairKind, MAX_ITERATIONS, ROUNDING_FLOOR};
pub use collision_model::{CollisionBody, CollisionModel};
pub use contact::{pair_approach_speed, Contact, ContactSource, Touch, APPROACH_SPEED, GEOMETRY_REFRESH};
pub use contact_solve::{ContactWorkspace, CONTACT_DAMPING_RATIO, CONTACT_FREQUENCY, PGS_SWEEPS, RESTING_SPEED, STICK_SPEED};
pub use detector::{Detector, Flag};
pub use distance::{point_segment_sq, point_triangle, point_triangle_sq, segment_segment, segment_segment_sq};
pub use intersection::{intersecting_triangles, triangles_intersect};
pub use obstacle::Obstacle;
pub use plane::{BodyContact, ContactMaterial, PlaneCollider, DEFAULT_BODY_FRICTION};
pub use rigid_impact::ImpactResponse;
pub use surfaces::{Candidate, CollisionSurface, CollisionSurfaces, SurfaceWorkspace};
