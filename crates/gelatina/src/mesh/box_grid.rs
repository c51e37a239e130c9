//! Box-shaped bodies: a grid of cubes, each split into 5 or 6 conforming tets.

use super::TetMesh;
use crate::error::MeshError;
use crate::Vec3;

/// How each grid cell is split.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TetsPerCube {
    /// One central tet and four corner tets; neighbouring cells alternate their split so that
    /// face diagonals match.
    Five,
    /// Freudenthal (Kuhn) split along the main diagonal; conforming without alternation.
    Six,
}

/// Parameters of [`box_grid`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxParams {
    /// Edge lengths along x, y, z [m]. The box is centred at the origin.
    pub size: [f64; 3],
    /// Cells along x, y, z (at least 1 each).
    pub cells: [usize; 3],
    /// Tets per cell.
    pub tets_per_cube: TetsPerCube,
}

impl Default for BoxParams {
    fn default() -> Self {
        BoxParams { size: [1.0, 1.0, 1.0], cells: [1, 1, 1], tets_per_cube: TetsPerCube::Six }
    }
}

/// Corner `b` of a cell (bit 0: +x, bit 1: +y, bit 2: +z).
const FIVE_EVEN: [[usize; 4]; 5] = [[0, 3, 5, 6], [1, 0, 3, 5], [2, 0, 6, 3], [4, 0, 5, 6], [7, 3, 6, 5]];
const FIVE_ODD: [[usize; 4]; 5] = [[1, 2, 4, 7], [0, 1, 4, 2], [3, 1, 2, 7], [5, 1, 7, 4], [6, 2, 4, 7]];
/// The six monotone paths from corner 0 to corner 7.
const SIX: [[usize; 4]; 6] = [[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 4, 6, 7]];

/// A box of `cells[0]×cells[1]×cells[2]` cubes, centred at the origin.
///
/// Vertices are numbered x fastest, then y, then z.
pub fn box_grid(params: &BoxParams) -> Result<TetMesh, MeshError> {
    let [nx, ny, nz] = params.cells;
    if params.cells.contains(&0) {
        return Err(MeshError::InvalidParameter {
            name: "cells",
            value: format!("{:?}", params.cells),
            allowed: "each axis needs at least one cell",
        });
    }
    if params.size.iter().any(|&s| !(s.is_finite() && s > 0.0)) {
        return Err(MeshError::InvalidParameter {
            name: "size",
            value: format!("{:?}", params.size),
            allowed: "each edge length must be a finite positive number of metres",
        });
    }
    let per_cell = match params.tets_per_cube {
        TetsPerCube::Five => 5,
        TetsPerCube::Six => 6,
    };
    if super::primitive_tets(&[nx, ny, nz, per_cell]).is_none() {
        return Err(MeshError::InvalidParameter {
            name: "cells",
            value: format!("{:?}", params.cells),
            allowed: "at most 10,000,000 tets in all (cells multiplied, times the tets per cube); larger meshes come from mesh files",
        });
    }
    let index = |i: usize, j: usize, k: usize| i + (nx + 1) * (j + (ny + 1) * k);
    let mut vertex_x = Vec::with_capacity((nx + 1) * (ny + 1) * (nz + 1));
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                let f = Vec3::new(i as f64 / nx as f64, j as f64 / ny as f64, k as f64 / nz as f64);
                vertex_x.push(Vec3::new((f.x - 0.5) * params.size[0], (f.y - 0.5) * params.size[1], (f.z - 0.5) * params.size[2]));
            }
        }
    }
    let mut tet_vertices = Vec::with_capacity(nx * ny * nz * per_cell);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let corner = |b: usize| index(i + (b & 1), j + ((b >> 1) & 1), k + ((b >> 2) & 1));
                let split: &[[usize; 4]] = match params.tets_per_cube {
                    TetsPerCube::Six => &SIX,
                    TetsPerCube::Five if (i + j + k) % 2 == 0 => &FIVE_EVEN,
                    TetsPerCube::Five => &FIVE_ODD,
                };
                tet_vertices.extend(split.iter().map(|t| t.map(corner)));
            }
        }
    }
    TetMesh::new(vertex_x, tet_vertices)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn volume_and_counts() {
        for (tpc, per) in [(TetsPerCube::Five, 5), (TetsPerCube::Six, 6)] {
            let p = BoxParams { size: [4.0, 1.0, 2.0], cells: [4, 2, 3], tets_per_cube: tpc };
            let m = box_grid(&p).unwrap();
            assert_eq!(m.tet_count(), 24 * per);
            assert_eq!(m.vertex_count(), 5 * 3 * 4);
            assert!((m.volume() - 8.0).abs() < 1e-12);
        }
    }
}
