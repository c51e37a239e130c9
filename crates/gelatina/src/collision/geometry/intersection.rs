//! Exact triangle–triangle intersection (Shewchuk's adaptive orientation predicates, from the
//! `robust` crate): the check that surfaces do not interpenetrate, used before a run starts and
//! by the tests at every frame. Triangles are closed sets: touching counts as intersecting.
//!
//! Two triangles in different planes meet in a segment whose ends lie on edges, so they
//! intersect exactly when an edge of one meets the other triangle. A segment meets a triangle
//! when its ends are not strictly on one side of the triangle's plane and the line through it
//! passes inside or on the triangle's edges (three orientations of one sign). Coplanar
//! triangles are tested in 2D after dropping the axis their normal is largest along.

use robust::{orient2d, orient3d, Coord, Coord3D};

use super::bvh::{Aabb, Bvh};
use crate::Vec3;

fn c3(p: Vec3) -> Coord3D<f64> {
    Coord3D { x: p.x, y: p.y, z: p.z }
}

/// The sign of the orientation of d against the plane of (a, b, c): −1, 0 or +1, exactly.
fn orient(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> i8 {
    let o = orient3d(c3(a), c3(b), c3(c), c3(d));
    (o > 0.0) as i8 - (o < 0.0) as i8
}

fn orient_2d(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> i8 {
    let c2 = |p: [f64; 2]| Coord { x: p[0], y: p[1] };
    let o = orient2d(c2(a), c2(b), c2(c));
    (o > 0.0) as i8 - (o < 0.0) as i8
}

/// Whether the closed segments a–b and c–d of the plane meet.
fn segments_meet_2d(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let (o1, o2, o3, o4) = (orient_2d(a, b, c), orient_2d(a, b, d), orient_2d(c, d, a), orient_2d(c, d, b));
    if o1 == 0 && o2 == 0 {
        // Collinear: the projections on the line overlap.
        let axis = if (a[0] - b[0]).abs() + (c[0] - d[0]).abs() > 0.0 { 0 } else { 1 };
        let (lo1, hi1) = (a[axis].min(b[axis]), a[axis].max(b[axis]));
        let (lo2, hi2) = (c[axis].min(d[axis]), c[axis].max(d[axis]));
        return lo1 <= hi2 && lo2 <= hi1;
    }
    o1 * o2 <= 0 && o3 * o4 <= 0
}

/// Whether the point p of the plane is inside or on the triangle t.
fn point_in_triangle_2d(p: [f64; 2], t: [[f64; 2]; 3]) -> bool {
    let o = [orient_2d(t[0], t[1], p), orient_2d(t[1], t[2], p), orient_2d(t[2], t[0], p)];
    o.iter().all(|&s| s >= 0) || o.iter().all(|&s| s <= 0)
}

/// Coplanar triangles (or a segment and a triangle, `a` holding two or three points) in 2D.
fn coplanar_meet(a: &[Vec3], b: [Vec3; 3]) -> bool {
    let n = (b[1] - b[0]).cross(&(b[2] - b[0]));
    let drop = n.iamax();
    let keep = [(drop + 1) % 3, (drop + 2) % 3];
    let flat = |p: Vec3| [p[keep[0]], p[keep[1]]];
    let tb = b.map(flat);
    let pa: Vec<[f64; 2]> = a.iter().map(|&p| flat(p)).collect();
    let edges_a = if pa.len() == 2 { 1 } else { 3 };
    for i in 0..edges_a {
        for j in 0..3 {
            if segments_meet_2d(pa[i], pa[(i + 1) % pa.len()], tb[j], tb[(j + 1) % 3]) {
                return true;
            }
        }
    }
    point_in_triangle_2d(pa[0], tb) || (pa.len() == 3 && point_in_triangle_2d(tb[0], [pa[0], pa[1], pa[2]]))
}

/// Whether the closed segment p–q meets the closed triangle t.
fn segment_meets_triangle(p: Vec3, q: Vec3, t: [Vec3; 3]) -> bool {
    let (sp, sq) = (orient(t[0], t[1], t[2], p), orient(t[0], t[1], t[2], q));
    if sp * sq > 0 {
        return false;
    }
    if sp == 0 && sq == 0 {
        return coplanar_meet(&[p, q], t);
    }
    let o = [orient(p, q, t[0], t[1]), orient(p, q, t[1], t[2]), orient(p, q, t[2], t[0])];
    o.iter().all(|&s| s >= 0) || o.iter().all(|&s| s <= 0)
}

/// Whether the closed triangles a and b intersect (exactly, in floating-point input).
pub fn triangles_intersect(a: [Vec3; 3], b: [Vec3; 3]) -> bool {
    let sa = a.map(|p| orient(b[0], b[1], b[2], p));
    if sa.iter().all(|&s| s > 0) || sa.iter().all(|&s| s < 0) {
        return false;
    }
    let sb = b.map(|p| orient(a[0], a[1], a[2], p));
    if sb.iter().all(|&s| s > 0) || sb.iter().all(|&s| s < 0) {
        return false;
    }
    if sa.iter().all(|&s| s == 0) {
        return coplanar_meet(&a, b);
    }
    (0..3).any(|k| segment_meets_triangle(a[k], a[(k + 1) % 3], b) || segment_meets_triangle(b[k], b[(k + 1) % 3], a))
}

/// Pairs (i, j), i < j, of the triangles `faces` (vertex indices into `x`) that intersect,
/// skipping pairs that share a vertex (neighbours touch by construction). `group[i]` names the
/// surface of triangle i; `tested(g, h)` says whether surfaces g ≤ h are checked against each
/// other (g = h: within one surface).
pub fn intersecting_triangles(
    x: &[Vec3],
    faces: &[[usize; 3]],
    group: &[usize],
    tested: impl Fn(usize, usize) -> bool,
) -> Vec<(usize, usize)> {
    let boxes: Vec<Aabb> = faces.iter().map(|f| Aabb::around(&f.map(|i| x[i]), 0.0)).collect();
    let bvh = Bvh::new(&boxes);
    let mut found = Vec::new();
    bvh.for_each_overlapping_pair(&boxes, &bvh, &boxes, true, &mut Vec::new(), |i, j| {
        let (fi, fj) = (faces[i], faces[j]);
        if fi.iter().any(|v| fj.contains(v)) || !tested(group[i].min(group[j]), group[i].max(group[j])) {
            return;
        }
        if triangles_intersect(fi.map(|k| x[k]), fj.map(|k| x[k])) {
            found.push((i, j));
        }
    });
    found.sort_unstable();
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3::new(x, y, z)
    }

    #[test]
    fn crossing_touching_apart_and_coplanar() {
        let t = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0)];
        // Piercing: a vertical triangle through the middle.
        assert!(triangles_intersect(t, [v(0.2, 0.2, -1.0), v(0.2, 0.2, 1.0), v(0.3, 0.25, 1.0)]));
        // Above by the smallest step there is: apart.
        let z = f64::MIN_POSITIVE;
        assert!(!triangles_intersect(t, [v(0.0, 0.0, z), v(1.0, 0.0, z), v(0.0, 1.0, z)]));
        // A vertex touching the face: intersecting (closed sets).
        assert!(triangles_intersect(t, [v(0.2, 0.2, 0.0), v(0.2, 0.2, 1.0), v(0.3, 0.25, 1.0)]));
        // Beside, in the same plane: apart; overlapping in the plane: intersecting.
        assert!(!triangles_intersect(t, [v(1.0, 1.0, 0.0), v(2.0, 1.0, 0.0), v(1.0, 2.0, 0.0)]));
        assert!(triangles_intersect(t, [v(0.4, 0.4, 0.0), v(2.0, 0.4, 0.0), v(0.4, 2.0, 0.0)]));
        // One inside the other in the plane.
        assert!(triangles_intersect(t, [v(0.1, 0.1, 0.0), v(0.2, 0.1, 0.0), v(0.1, 0.2, 0.0)]));
        // Edge through edge (the planes cross along a line inside both).
        assert!(triangles_intersect(t, [v(0.5, -0.5, 0.5), v(0.5, 1.0, 0.5), v(0.5, 0.25, -0.5)]));
        // Near miss of an edge past a corner.
        assert!(!triangles_intersect(t, [v(0.6, 0.6, -1.0), v(0.6, 0.6, 1.0), v(2.0, 2.0, 0.0)]));
    }

    #[test]
    fn the_hierarchy_search_skips_neighbours_and_untested_surfaces() {
        let x = vec![v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0), v(0.2, 0.2, -1.0), v(0.2, 0.2, 1.0), v(0.3, 0.25, 1.0)];
        let faces = [[0, 1, 2], [3, 4, 5], [0, 3, 4]];
        let hits = intersecting_triangles(&x, &faces, &[0, 1, 1], |_, _| true);
        assert_eq!(hits, vec![(0, 1)]);
        assert!(intersecting_triangles(&x, &faces, &[0, 1, 1], |g, h| g == h).is_empty());
    }
}
