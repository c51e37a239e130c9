//! Geometry of collisions, apart from the response: distances between primitives, bounding-volume
//! hierarchies, continuous detection, exact intersection, the colliding surfaces, the candidate
//! pairs kept over steps and the static colliders (planes, triangle-mesh obstacles).

pub mod bvh;
pub mod ccd;
pub mod distance;
pub mod intersection;
pub mod kept_pairs;
pub mod obstacle;
pub mod pair_distance;
pub mod plane;
pub mod surfaces;
