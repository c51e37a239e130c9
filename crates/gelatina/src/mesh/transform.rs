//! Rigid and scaling transforms of a mesh ("positioning of tetrahedra").

use super::TetMesh;
use crate::{Mat3, Vec3};

impl TetMesh {
    /// Adds `offset` [m] to every vertex.
    pub fn translate(&mut self, offset: Vec3) {
        self.vertex_x.iter_mut().for_each(|x| *x += offset);
    }

    /// Applies the rotation `rotation` (orthonormal, det +1) about the mesh's origin.
    pub fn rotate(&mut self, rotation: &Mat3) {
        self.vertex_x.iter_mut().for_each(|x| *x = rotation * *x);
    }

    /// Scales the coordinates axis by axis about the origin. A negative factor mirrors the mesh;
    /// the orientation of its tets is restored so they stay positive.
    pub fn scale(&mut self, factors: Vec3) {
        self.vertex_x.iter_mut().for_each(|x| *x = x.component_mul(&factors));
        if factors.x * factors.y * factors.z < 0.0 {
            self.tet_vertices.iter_mut().for_each(|t| t.swap(1, 2));
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::mesh::{signed_volume, single_tet};
    use crate::Vec3;

    #[test]
    fn mirror_keeps_positive_volume() {
        let mut m = single_tet(1.0);
        m.scale(Vec3::new(-2.0, 1.0, 1.0));
        assert!((signed_volume(&m, 0) - 2.0 / 6.0).abs() < 1e-15);
    }
}
