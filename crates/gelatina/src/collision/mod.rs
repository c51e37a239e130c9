//! Collisions (DESIGN §9): distances and continuous detection between surface primitives.

mod ccd;
mod distance;

pub use ccd::{ccd, ccd_counted, CcdOptions, PairKind, MAX_ITERATIONS, ROUNDING_FLOOR};
pub use distance::{point_segment_sq, point_triangle_sq, segment_segment_sq};
