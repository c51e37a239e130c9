//! Static triangle-mesh obstacles, with a bounding-volume hierarchy over their faces.

use super::distance::point_triangle_sq;
use super::plane::ContactMaterial;
use crate::Vec3;

/// Faces per leaf of the hierarchy.
const LEAF_FACES: usize = 4;

/// An axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner [m].
    pub lo: Vec3,
    /// Upper corner [m].
    pub hi: Vec3,
}

impl Aabb {
    /// The box around `points`, grown by `margin` on every side.
    pub fn around(points: &[Vec3], margin: f64) -> Aabb {
        let mut b = Aabb { lo: Vec3::repeat(f64::INFINITY), hi: Vec3::repeat(f64::NEG_INFINITY) };
        for p in points {
            b.lo = b.lo.inf(p);
            b.hi = b.hi.sup(p);
        }
        Aabb { lo: b.lo - Vec3::repeat(margin), hi: b.hi + Vec3::repeat(margin) }
    }

    fn union(&self, o: &Aabb) -> Aabb {
        Aabb { lo: self.lo.inf(&o.lo), hi: self.hi.sup(&o.hi) }
    }

    /// Whether the boxes overlap (touching counts).
    pub fn overlaps(&self, o: &Aabb) -> bool {
        (0..3).all(|k| self.lo[k] <= o.hi[k] && o.lo[k] <= self.hi[k])
    }
}

#[derive(Debug, Clone)]
enum Node {
    Leaf { bounds: Aabb, faces: Vec<usize> },
    Inner { bounds: Aabb, children: Box<[Node; 2]> },
}

impl Node {
    fn bounds(&self) -> &Aabb {
        match self {
            Node::Leaf { bounds, .. } | Node::Inner { bounds, .. } => bounds,
        }
    }
}

/// A fixed triangle mesh that bodies collide with (outward normals point to the free side).
#[derive(Debug, Clone)]
pub struct Obstacle {
    /// Vertex positions [m].
    pub vertices: Vec<Vec3>,
    /// Triangles.
    pub faces: Vec<[usize; 3]>,
    /// Contact behaviour.
    pub material: ContactMaterial,
    root: Node,
}

impl Obstacle {
    /// An obstacle from a triangle mesh (built once: the hierarchy splits faces at the median of
    /// their centroids along the longest axis).
    pub fn new(vertices: Vec<Vec3>, faces: Vec<[usize; 3]>, material: ContactMaterial) -> Obstacle {
        let boxes: Vec<Aabb> = faces.iter().map(|f| Aabb::around(&f.map(|i| vertices[i]), 0.0)).collect();
        let root = build(&boxes, (0..faces.len()).collect());
        Obstacle { vertices, faces, material, root }
    }

    /// The corners of a face.
    pub fn corners(&self, face: usize) -> [Vec3; 3] {
        self.faces[face].map(|i| self.vertices[i])
    }

    /// Calls `f(face)` for every face whose box overlaps `query`.
    pub fn for_each_near(&self, query: &Aabb, mut f: impl FnMut(usize)) {
        let mut stack = vec![&self.root];
        while let Some(node) = stack.pop() {
            if !node.bounds().overlaps(query) {
                continue;
            }
            match node {
                Node::Leaf { faces, .. } => faces.iter().for_each(|&face| f(face)),
                Node::Inner { children, .. } => stack.extend(children.iter()),
            }
        }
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

fn build(boxes: &[Aabb], mut faces: Vec<usize>) -> Node {
    let bounds = faces.iter().map(|&f| boxes[f]).reduce(|a, b| a.union(&b)).unwrap_or(Aabb { lo: Vec3::zeros(), hi: Vec3::zeros() });
    if faces.len() <= LEAF_FACES {
        return Node::Leaf { bounds, faces };
    }
    let extent = bounds.hi - bounds.lo;
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let centre = |f: usize| boxes[f].lo[axis] + boxes[f].hi[axis];
    let mid = faces.len() / 2;
    faces.select_nth_unstable_by(mid, |&a, &b| centre(a).total_cmp(&centre(b)));
    let right = faces.split_off(mid);
    Node::Inner { bounds, children: Box::new([build(boxes, faces), build(boxes, right)]) }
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
