//! Merging meshes and gluing coincident vertices ("gluing of tetrahedra").

use std::collections::HashMap;

use super::TetMesh;
use crate::error::MeshError;

/// Concatenates meshes; returns the merged mesh and the vertex offset of each input.
pub fn merge(meshes: &[TetMesh]) -> (TetMesh, Vec<usize>) {
    let mut vertex_x = Vec::new();
    let mut tet_vertices = Vec::new();
    let mut offsets = Vec::with_capacity(meshes.len());
    for m in meshes {
        let offset = vertex_x.len();
        offsets.push(offset);
        vertex_x.extend_from_slice(&m.vertex_x);
        tet_vertices.extend(m.tet_vertices.iter().map(|t| t.map(|i| i + offset)));
    }
    (TetMesh { vertex_x, tet_vertices }, offsets)
}

/// Welds vertices closer than `tolerance` [m] into one (the first in index order is kept) and
/// returns the glued mesh with the map from old to new vertex indices.
///
/// Uses a hash grid of cell size `tolerance`, so the cost is linear in the vertex count.
pub fn glue(mesh: &TetMesh, tolerance: f64) -> Result<(TetMesh, Vec<usize>), MeshError> {
    if !(tolerance.is_finite() && tolerance > 0.0) {
        return Err(MeshError::InvalidParameter {
            name: "tolerance",
            value: tolerance.to_string(),
            allowed: "a finite positive distance in metres",
        });
    }
    let cell = |x: &crate::Vec3| x.map(|c| (c / tolerance).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    let mut new_index = vec![0usize; mesh.vertex_count()];
    let mut kept: Vec<crate::Vec3> = Vec::new();
    for (i, x) in mesh.vertex_x.iter().enumerate() {
        let c = cell(x);
        let mut found = None;
        'search: for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(candidates) = grid.get(&[c.x + dx, c.y + dy, c.z + dz]) {
                        if let Some(&k) = candidates.iter().find(|&&k| (kept[k] - *x).norm() <= tolerance) {
                            found = Some(k);
                            break 'search;
                        }
                    }
                }
            }
        }
        new_index[i] = match found {
            Some(k) => k,
            None => {
                kept.push(*x);
                grid.entry([c.x, c.y, c.z]).or_default().push(kept.len() - 1);
                kept.len() - 1
            }
        };
    }
    let tets = mesh.tet_vertices.iter().map(|t| t.map(|i| new_index[i])).collect();
    Ok((TetMesh::new(kept, tets)?, new_index))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{box_grid, BoxParams};
    use crate::Vec3;

    #[test]
    fn two_boxes_glue_into_one() {
        let a = box_grid(&BoxParams { cells: [2, 2, 2], ..Default::default() }).unwrap();
        let mut b = a.clone();
        b.translate(Vec3::new(1.0, 0.0, 0.0));
        let (merged, offsets) = merge(&[a.clone(), b]);
        assert_eq!(offsets, vec![0, 27]);
        let (glued, map) = glue(&merged, 1e-9).unwrap();
        // The shared face has 9 vertices.
        assert_eq!(glued.vertex_count(), 54 - 9);
        assert_eq!(map.len(), 54);
        let one = box_grid(&BoxParams { size: [2.0, 1.0, 1.0], cells: [4, 2, 2], ..Default::default() }).unwrap();
        assert_eq!(crate::mesh::Surface::of(&glued).face_vertices.len(), crate::mesh::Surface::of(&one).face_vertices.len());
    }
}
