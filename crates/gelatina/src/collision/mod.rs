//! Collisions (DESIGN §9): distances and continuous detection between surface primitives,
//! static plane colliders, and contact response through the mass matrix.

mod ccd;
mod contact;
mod distance;
mod obstacle;
mod plane;

pub use ccd::{ccd, ccd_counted, CcdOptions, PairKind, MAX_ITERATIONS, ROUNDING_FLOOR};
pub use contact::{Contact, ContactSource, ContactWorkspace, APPROACH_SPEED, PGS_SWEEPS, RESTING_SPEED, STICK_SPEED};
pub use distance::{point_segment_sq, point_triangle_sq, segment_segment_sq};
pub use obstacle::{Aabb, Obstacle};
pub use plane::{BodyContact, ContactMaterial, PlaneCollider};
