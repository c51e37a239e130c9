//! Boundary of a tet mesh: faces used by exactly one tet, their edges and vertices — the
//! collision primitives of docs/physics.md §9.

use std::collections::HashMap;

use super::TetMesh;

/// Faces of a tet opposite each of its corners, ordered so that the face normal (right-hand
/// rule) points out of a positively oriented tet.
const TET_FACES: [[usize; 3]; 4] = [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]];

/// The boundary surface of a tet mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// Boundary triangles, outward oriented, shape (face_count, 3).
    pub face_vertices: Vec<[usize; 3]>,
    /// Tet each boundary face belongs to, length face_count.
    pub face_tet: Vec<usize>,
    /// Unique boundary edges (smaller index first), sorted, shape (edge_count, 2).
    pub edge_vertices: Vec<[usize; 2]>,
    /// Sorted indices of the vertices on the boundary.
    pub vertices: Vec<usize>,
}

impl Surface {
    /// Extracts the boundary of `mesh`.
    pub fn of(mesh: &TetMesh) -> Surface {
        // Count each face by its sorted vertex triple; boundary faces occur once.
        let mut seen: HashMap<[usize; 3], (usize, [usize; 3], usize)> = HashMap::with_capacity(mesh.tet_count() * 2);
        for (tet, t) in mesh.tet_vertices.iter().enumerate() {
            for f in TET_FACES {
                let face = [t[f[0]], t[f[1]], t[f[2]]];
                let mut key = face;
                key.sort_unstable();
                seen.entry(key).and_modify(|e| e.0 += 1).or_insert((1, face, tet));
            }
        }
        let mut faces: Vec<([usize; 3], [usize; 3], usize)> =
            seen.into_iter().filter(|(_, (count, _, _))| *count == 1).map(|(key, (_, face, tet))| (key, face, tet)).collect();
        faces.sort_unstable();
        let face_vertices: Vec<[usize; 3]> = faces.iter().map(|f| f.1).collect();
        let face_tet = faces.iter().map(|f| f.2).collect();
        let mut edge_vertices: Vec<[usize; 2]> =
            face_vertices.iter().flat_map(|f| [[f[0], f[1]], [f[1], f[2]], [f[2], f[0]]]).map(|[a, b]| [a.min(b), a.max(b)]).collect();
        edge_vertices.sort_unstable();
        edge_vertices.dedup();
        let mut vertices: Vec<usize> = face_vertices.iter().flatten().copied().collect();
        vertices.sort_unstable();
        vertices.dedup();
        Surface { face_vertices, face_tet, edge_vertices, vertices }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{box_grid, single_tet, BoxParams, TetsPerCube};

    #[test]
    fn single_tet_surface_is_outward() {
        let mesh = single_tet(1.0);
        let s = Surface::of(&mesh);
        assert_eq!(s.face_vertices.len(), 4);
        assert_eq!(s.edge_vertices.len(), 6);
        assert_eq!(s.vertices, vec![0, 1, 2, 3]);
        let centroid = mesh.vertex_x.iter().sum::<crate::Vec3>() / 4.0;
        for f in &s.face_vertices {
            let [a, b, c] = f.map(|i| mesh.vertex_x[i]);
            let normal = (b - a).cross(&(c - a));
            assert!(normal.dot(&(a - centroid)) > 0.0, "face {f:?} points inwards");
        }
    }

    #[test]
    fn box_surface_is_closed_and_euler() {
        for tets_per_cube in [TetsPerCube::Five, TetsPerCube::Six] {
            let p = BoxParams { size: [2.0, 1.0, 1.0], cells: [3, 2, 2], tets_per_cube };
            let s = Surface::of(&box_grid(&p).unwrap());
            // A closed triangulated sphere: V − E + F = 2 and 3F = 2E.
            let (v, e, f) = (s.vertices.len(), s.edge_vertices.len(), s.face_vertices.len());
            assert_eq!(3 * f, 2 * e);
            assert_eq!(v as i64 - e as i64 + f as i64, 2);
        }
    }
}
