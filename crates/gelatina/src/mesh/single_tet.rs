//! The simplest body: one tetrahedron.

use super::TetMesh;
use crate::Vec3;

/// The corner tet with vertices (0,0,0), (1,0,0), (0,1,0), (0,0,1) scaled by `edge` [m].
pub fn single_tet(edge: f64) -> TetMesh {
    let v = vec![Vec3::zeros(), Vec3::x() * edge, Vec3::y() * edge, Vec3::z() * edge];
    TetMesh { vertex_x: v, tet_vertices: vec![[0, 1, 2, 3]] }
}
