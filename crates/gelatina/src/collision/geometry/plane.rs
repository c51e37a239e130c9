//! Static plane colliders (the ground, walls, inclines).

use crate::collision::contact_material::ContactMaterial;
use crate::Vec3;

/// An infinite static plane; bodies stay on the side its normal points to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneCollider {
    /// A point of the plane [m].
    pub point: Vec3,
    /// Unit normal, pointing to the free side.
    pub normal: Vec3,
    /// Contact behaviour.
    pub material: ContactMaterial,
}

impl PlaneCollider {
    /// Signed distance of `x` from the plane [m] (positive on the free side).
    #[inline]
    pub fn gap(&self, x: Vec3) -> f64 {
        self.normal.dot(&(x - self.point))
    }
}
