//! The tetrahedral mesh type and its validation.

use crate::error::MeshError;
use crate::Vec3;

/// A tet counts as degenerate when `|volume| < DEGENERATE_RELATIVE_VOLUME * longest_edge³`.
/// A regular tet has volume ≈ 0.118 · edge³, so this only rejects slivers flat to ~1e-10.
pub const DEGENERATE_RELATIVE_VOLUME: f64 = 1e-12;

/// A mesh of linear tetrahedra.
///
/// Invariants after [`TetMesh::new`]: every index is in range, every tet has four distinct
/// vertices and positive volume (negatively oriented tets were reordered), every coordinate is
/// finite and every vertex belongs to some tet.
///
/// ```
/// use gelatina::{TetMesh, Vec3};
/// let v = vec![Vec3::zeros(), Vec3::x(), Vec3::y(), Vec3::z()];
/// // Negatively oriented on input: the constructor swaps two vertices.
/// let mesh = TetMesh::new(v, vec![[0, 2, 1, 3]]).unwrap();
/// assert!(gelatina::mesh::signed_volume(&mesh, 0) > 0.0);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct TetMesh {
    /// Vertex positions [m], length `vertex_count`.
    pub vertex_x: Vec<Vec3>,
    /// Vertex indices of each tet, positively oriented, length `tet_count`.
    pub tet_vertices: Vec<[usize; 4]>,
}

/// Signed volume [m³] of tet `tet` of `mesh`: `det([x1−x0 | x2−x0 | x3−x0]) / 6`.
pub fn signed_volume(mesh: &TetMesh, tet: usize) -> f64 {
    let [a, b, c, d] = mesh.tet_vertices[tet];
    tet_signed_volume(&mesh.vertex_x, [a, b, c, d])
}

pub(crate) fn tet_signed_volume(x: &[Vec3], t: [usize; 4]) -> f64 {
    let (x0, x1, x2, x3) = (x[t[0]], x[t[1]], x[t[2]], x[t[3]]);
    (x1 - x0).dot(&(x2 - x0).cross(&(x3 - x0))) / 6.0
}

fn longest_edge(x: &[Vec3], t: [usize; 4]) -> f64 {
    let mut longest: f64 = 0.0;
    for i in 0..4 {
        for j in (i + 1)..4 {
            longest = longest.max((x[t[i]] - x[t[j]]).norm());
        }
    }
    longest
}

impl TetMesh {
    /// Validates and builds a mesh; reorders negatively oriented tets.
    ///
    /// Errors name the first offending tet or vertex: index out of range, repeated vertex,
    /// non-finite coordinate, degenerate tet, unreferenced vertex.
    pub fn new(vertex_x: Vec<Vec3>, tet_vertices: Vec<[usize; 4]>) -> Result<Self, MeshError> {
        let mut mesh = TetMesh { vertex_x, tet_vertices };
        mesh.validate_and_orient()?;
        Ok(mesh)
    }

    /// Builds a mesh after dropping vertices no tet uses (indices are renumbered in order).
    pub fn new_dropping_unreferenced(vertex_x: Vec<Vec3>, tet_vertices: Vec<[usize; 4]>) -> Result<Self, MeshError> {
        let vertex_count = vertex_x.len();
        let mut used = vec![false; vertex_count];
        for (tet, t) in tet_vertices.iter().enumerate() {
            for &index in t {
                if index >= vertex_count {
                    return Err(MeshError::VertexIndexOutOfRange { tet, index, vertex_count });
                }
                used[index] = true;
            }
        }
        let mut new_index = vec![usize::MAX; vertex_count];
        let mut kept = Vec::with_capacity(vertex_count);
        for (i, &u) in used.iter().enumerate() {
            if u {
                new_index[i] = kept.len();
                kept.push(vertex_x[i]);
            }
        }
        let tets = tet_vertices.iter().map(|t| t.map(|i| new_index[i])).collect();
        Self::new(kept, tets)
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.vertex_x.len()
    }

    /// Number of tetrahedra.
    pub fn tet_count(&self) -> usize {
        self.tet_vertices.len()
    }

    /// Total rest volume [m³].
    pub fn volume(&self) -> f64 {
        (0..self.tet_count()).map(|t| signed_volume(self, t)).sum()
    }

    fn validate_and_orient(&mut self) -> Result<(), MeshError> {
        let vertex_count = self.vertex_x.len();
        if self.tet_vertices.is_empty() {
            return Err(MeshError::Empty);
        }
        for (vertex, x) in self.vertex_x.iter().enumerate() {
            if let Some(&value) = x.iter().find(|c| !c.is_finite()) {
                return Err(MeshError::NonFiniteCoordinate { vertex, value });
            }
        }
        let mut referenced = vec![false; vertex_count];
        for (tet, t) in self.tet_vertices.iter_mut().enumerate() {
            for (k, &index) in t.iter().enumerate() {
                if index >= vertex_count {
                    return Err(MeshError::VertexIndexOutOfRange { tet, index, vertex_count });
                }
                if t[..k].contains(&index) {
                    return Err(MeshError::RepeatedVertex { tet, vertex: index });
                }
                referenced[index] = true;
            }
            let volume = tet_signed_volume(&self.vertex_x, *t);
            let tolerance = DEGENERATE_RELATIVE_VOLUME * longest_edge(&self.vertex_x, *t).powi(3);
            if volume.abs() <= tolerance {
                return Err(MeshError::DegenerateTet { tet, volume, tolerance, relative: DEGENERATE_RELATIVE_VOLUME });
            }
            // Swapping two vertices flips the orientation.
            if volume < 0.0 {
                t.swap(1, 2);
            }
        }
        if let Some(vertex) = referenced.iter().position(|r| !r) {
            return Err(MeshError::UnreferencedVertex { vertex });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_vertices() -> Vec<Vec3> {
        vec![Vec3::zeros(), Vec3::x(), Vec3::y(), Vec3::z()]
    }

    #[test]
    fn reorders_negative_tets() {
        let mesh = TetMesh::new(unit_vertices(), vec![[0, 2, 1, 3]]).unwrap();
        assert!((signed_volume(&mesh, 0) - 1.0 / 6.0).abs() < 1e-15);
    }

    #[test]
    fn names_offending_items() {
        let err = TetMesh::new(unit_vertices(), vec![[0, 1, 2, 7]]).unwrap_err();
        assert_eq!(err, MeshError::VertexIndexOutOfRange { tet: 0, index: 7, vertex_count: 4 });
        let mut v = unit_vertices();
        v[2].y = f64::NAN;
        assert!(matches!(TetMesh::new(v, vec![[0, 1, 2, 3]]), Err(MeshError::NonFiniteCoordinate { vertex: 2, .. })));
        let mut v = unit_vertices();
        v[3] = Vec3::new(0.5, 0.5, 0.0);
        assert!(matches!(TetMesh::new(v, vec![[0, 1, 2, 3]]), Err(MeshError::DegenerateTet { tet: 0, .. })));
        let mut v = unit_vertices();
        v.push(Vec3::new(5.0, 5.0, 5.0));
        assert_eq!(TetMesh::new(v, vec![[0, 1, 2, 3]]).unwrap_err(), MeshError::UnreferencedVertex { vertex: 4 });
        assert!(matches!(TetMesh::new(unit_vertices(), vec![[0, 1, 1, 3]]), Err(MeshError::RepeatedVertex { tet: 0, vertex: 1 })));
    }

    #[test]
    fn drops_unreferenced() {
        let mut v = vec![Vec3::new(9.0, 9.0, 9.0)];
        v.extend(unit_vertices());
        let mesh = TetMesh::new_dropping_unreferenced(v, vec![[1, 2, 3, 4]]).unwrap();
        assert_eq!(mesh.vertex_count(), 4);
        assert_eq!(mesh.tet_vertices[0], [0, 1, 2, 3]);
    }
}
