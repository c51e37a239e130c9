//! The paper's torus: a ring of polygonal cross-sections joined by triangular prisms.

use super::TetMesh;
use crate::error::MeshError;
use crate::Vec3;

/// Parameters of [`torus`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorusParams {
    /// Cross-sections around the ring (at least 3).
    pub segments: usize,
    /// Sides of each cross-section polygon (at least 3).
    pub sides: usize,
    /// Distance from the ring's axis to each section's centre [m].
    pub major_radius: f64,
    /// Circumradius of each cross-section polygon [m].
    pub minor_radius: f64,
}

impl Default for TorusParams {
    /// The paper's torus (20 sections of octagons: 180 vertices, 480 tets) at the benchmark's
    /// size: major radius 1 m, tube radius 0.3 m.
    fn default() -> Self {
        TorusParams { segments: 20, sides: 8, major_radius: 1.0, minor_radius: 0.3 }
    }
}

/// Splits the prism with bottom `p[0..3]` and top `p[3..6]` (p[i+3] above p[i]) into three
/// tets that conform with any neighbour split by the same rule: every quad face is cut by the
/// diagonal through its smallest vertex index (Dompierre et al. 1999).
fn split_prism(p: [usize; 6]) -> [[usize; 4]; 3] {
    let min_at = (0..6).min_by_key(|&i| p[i]).unwrap_or(0);
    // Bring the smallest vertex to the bottom (swap caps), then to position 0 (rotate).
    let (bottom, top) = if min_at < 3 { ([p[0], p[1], p[2]], [p[3], p[4], p[5]]) } else { ([p[3], p[4], p[5]], [p[0], p[1], p[2]]) };
    let r = min_at % 3;
    let (a, b, c) = (bottom[r], bottom[(r + 1) % 3], bottom[(r + 2) % 3]);
    let (a2, b2, c2) = (top[r], top[(r + 1) % 3], top[(r + 2) % 3]);
    // The quad (b, c, c2, b2) is cut through its smallest vertex.
    let quad_min = b.min(c).min(b2).min(c2);
    if quad_min == b || quad_min == c2 {
        [[a, b, c, c2], [a, b, c2, b2], [a, b2, c2, a2]]
    } else {
        [[a, b, c, b2], [a, b2, c, c2], [a, a2, b2, c2]]
    }
}

/// The paper's torus, ring in the xy-plane centred at the origin.
///
/// Section `s` lies at angle `2πs/segments` around z; its polygon vertex `j` is at angle
/// `2πj/sides` in the section's (radial, z) plane, so vertex `j = 0` is the outermost point.
/// Vertices are numbered section by section: `sides` polygon vertices, then the centre; vertex 0
/// is therefore the outermost vertex of section 0, at `(major_radius + minor_radius, 0, 0)`.
/// Defaults give 180 vertices and 480 tets.
pub fn torus(params: &TorusParams) -> Result<TetMesh, MeshError> {
    let TorusParams { segments, sides, major_radius, minor_radius } = *params;
    if segments < 3 {
        return Err(MeshError::InvalidParameter { name: "segments", value: segments.to_string(), allowed: "at least 3" });
    }
    if sides < 3 {
        return Err(MeshError::InvalidParameter { name: "sides", value: sides.to_string(), allowed: "at least 3" });
    }
    if !(minor_radius.is_finite() && minor_radius > 0.0) {
        return Err(MeshError::InvalidParameter {
            name: "minor_radius",
            value: minor_radius.to_string(),
            allowed: "a finite positive length in metres",
        });
    }
    if !(major_radius.is_finite() && major_radius > minor_radius) {
        return Err(MeshError::InvalidParameter {
            name: "major_radius",
            value: major_radius.to_string(),
            allowed: "a finite length greater than minor_radius",
        });
    }
    if super::primitive_tets(&[segments, sides, 3]).is_none() {
        return Err(MeshError::InvalidParameter {
            name: "segments",
            value: format!("{segments} (with {sides} sides)"),
            allowed: "at most 10,000,000 tets in all (segments × sides × 3); larger meshes come from mesh files",
        });
    }
    let per_section = sides + 1;
    let polygon = |s: usize, j: usize| (s % segments) * per_section + (j % sides);
    let centre = |s: usize| (s % segments) * per_section + sides;
    let mut vertex_x = Vec::with_capacity(segments * per_section);
    for s in 0..segments {
        let phi = std::f64::consts::TAU * s as f64 / segments as f64;
        let radial = Vec3::new(phi.cos(), phi.sin(), 0.0);
        let section_centre = radial * major_radius;
        for j in 0..sides {
            let theta = std::f64::consts::TAU * j as f64 / sides as f64;
            vertex_x.push(section_centre + minor_radius * (theta.cos() * radial + theta.sin() * Vec3::z()));
        }
        vertex_x.push(section_centre);
    }
    let mut tet_vertices = Vec::with_capacity(segments * sides * 3);
    for s in 0..segments {
        for j in 0..sides {
            let prism = [centre(s), polygon(s, j), polygon(s, j + 1), centre(s + 1), polygon(s + 1, j), polygon(s + 1, j + 1)];
            tet_vertices.extend(split_prism(prism));
        }
    }
    TetMesh::new(vertex_x, tet_vertices)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Surface;

    #[test]
    fn paper_counts() {
        let m = torus(&TorusParams::default()).unwrap();
        assert_eq!(m.vertex_count(), 180);
        assert_eq!(m.tet_count(), 480);
        assert!((m.vertex_x[0] - Vec3::new(1.3, 0.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn conforming_closed_surface_of_genus_one() {
        let m = torus(&TorusParams::default()).unwrap();
        let s = Surface::of(&m);
        // Only the polygon vertices are on the boundary; a torus has Euler characteristic 0.
        assert_eq!(s.vertices.len(), 160);
        let chi = s.vertices.len() as i64 - s.edge_vertices.len() as i64 + s.face_vertices.len() as i64;
        assert_eq!(chi, 0);
        assert_eq!(3 * s.face_vertices.len(), 2 * s.edge_vertices.len());
    }

    #[test]
    fn volume_close_to_polygonal_torus() {
        let p = TorusParams::default();
        let m = torus(&p).unwrap();
        // Area of the octagon times the length of the polygonal centre line, within the error of
        // chording the ring (the prisms are not exactly the swept octagon).
        let area = 0.5 * p.sides as f64 * p.minor_radius.powi(2) * (std::f64::consts::TAU / p.sides as f64).sin();
        let expected = area * std::f64::consts::TAU * p.major_radius;
        assert!((m.volume() / expected - 1.0).abs() < 0.02, "{} vs {}", m.volume(), expected);
    }
}
