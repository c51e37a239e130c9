//! Static triangle-mesh obstacles, with a bounding-volume hierarchy over their faces.

use super::bvh::{Aabb, Bvh};
use super::distance::point_triangle_sq;
use crate::collision::contact_material::ContactMaterial;
use crate::Vec3;

/// A fixed triangle mesh that bodies collide with (outward normals point to the free side).
#[derive(Debug, Clone)]
pub struct Obstacle {
    /// Vertex positions [m].
    pub vertices: Vec<Vec3>,
    /// Triangles.
    pub faces: Vec<[usize; 3]>,
    /// Contact behaviour.
    pub material: ContactMaterial,
    boxes: Vec<Aabb>,
    bvh: Bvh,
}

impl Obstacle {
    /// An obstacle from a triangle mesh (its faces' hierarchy is built once).
    pub fn new(vertices: Vec<Vec3>, faces: Vec<[usize; 3]>, material: ContactMaterial) -> Obstacle {
        let boxes: Vec<Aabb> = faces.iter().map(|f| Aabb::around(&f.map(|i| vertices[i]), 0.0)).collect();
        let bvh = Bvh::new(&boxes);
        Obstacle { vertices, faces, material, boxes, bvh }
    }

    /// The corners of a face.
    pub fn corners(&self, face: usize) -> [Vec3; 3] {
        self.faces[face].map(|i| self.vertices[i])
    }

    /// Calls `f(face)` for every face whose box overlaps `query`.
    pub fn for_each_near(&self, query: &Aabb, f: impl FnMut(usize)) {
        self.bvh.for_each_overlapping(query, &self.boxes, f);
    }

    /// The nearest face within `max_distance` of `p`, with its squared distance.
    pub fn nearest_face(&self, p: Vec3, max_distance: f64) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        self.for_each_near(&Aabb::around(&[p], max_distance), |face| {
            let [a, b, c] = self.corners(face);
            let d2 = point_triangle_sq(p, a, b, c);
            if d2 <= max_distance * max_distance && best.is_none_or(|(_, e)| d2 < e) {
                best = Some((face, d2));
            }
        });
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hierarchy_finds_what_brute_force_finds() {
        // A 20 × 20 grid of triangles in z = 0 with a bump.
        let n = 20;
        let vertices: Vec<Vec3> = (0..=n)
            .flat_map(|i| (0..=n).map(move |j| Vec3::new(i as f64 / n as f64, j as f64 / n as f64, ((i * j) % 7) as f64 * 0.01)))
            .collect();
        let id = |i: usize, j: usize| i * (n + 1) + j;
        let faces: Vec<[usize; 3]> = (0..n)
            .flat_map(|i| {
                (0..n).flat_map(move |j| [[id(i, j), id(i + 1, j), id(i + 1, j + 1)], [id(i, j), id(i + 1, j + 1), id(i, j + 1)]])
            })
            .collect();
        let material = ContactMaterial { static_friction: 0.5, kinetic_friction: 0.5, restitution: 0.0 };
        let obstacle = Obstacle::new(vertices, faces, material);
        for p in [Vec3::new(0.31, 0.52, 0.04), Vec3::new(0.9, 0.1, -0.02), Vec3::new(0.5, 0.5, 0.3)] {
            let brute = (0..obstacle.faces.len())
                .map(|f| {
                    let [a, b, c] = obstacle.corners(f);
                    (f, point_triangle_sq(p, a, b, c))
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            let found = obstacle.nearest_face(p, 1.0).unwrap();
            assert!((found.1 - brute.1).abs() < 1e-15, "{p:?}: {found:?} vs {brute:?}");
        }
        assert!(obstacle.nearest_face(Vec3::new(0.5, 0.5, 5.0), 0.1).is_none());
    }
}
