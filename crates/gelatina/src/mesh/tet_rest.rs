//! Rest data of one tet (docs/physics.md §2): the inverse rest edge matrix and the rest volume.

use crate::{Mat3, Vec3};

/// Rest data of one tet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TetRest {
    /// `B = Dm⁻¹`, the inverse of the rest edge matrix [1/m]; `C = Ds B`.
    pub inverse_edges: Mat3,
    /// Rest volume V0 [m³].
    pub volume: f64,
}

impl TetRest {
    /// The rest data of the tet with corners `x` [m]; None when its rest shape is singular.
    pub fn new([x0, x1, x2, x3]: [Vec3; 4]) -> Option<TetRest> {
        let dm = Mat3::from_columns(&[x1 - x0, x2 - x0, x3 - x0]);
        let volume = dm.determinant() / 6.0;
        dm.try_inverse().map(|inverse_edges| TetRest { inverse_edges, volume })
    }
}
