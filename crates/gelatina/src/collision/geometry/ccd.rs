//! Continuous collision detection of vertex–face and edge–edge pairs whose vertices move linearly
//! over a step (docs/physics.md §9), by conservative advancement (the additive CCD of Li et al., "Codimensional
//! Incremental Potential Contact", 2021):
//!
//! with the common translation removed, the distance between the primitives can shrink no faster
//! than `l_p`, the sum of the largest vertex displacement of each primitive. So from a gap `d`
//! the motion may advance by `(d − δ)/l_p` (times a safety factor) without the distance falling
//! below the minimum separation δ. The advance repeats until the gap is within δ (a hit, and the
//! time reached is a conservative time of impact) or the step's end is reached (no hit).
//!
//! Conservative in floating point: a hit is reported once the computed distance is within 2δ,
//! and δ is never below `ROUNDING_FLOOR` times the size of the coordinates, far above the
//! rounding error of the distance. Bounded cost: after `MAX_ITERATIONS` advances (grazing
//! motion that keeps a tiny gap) the pair counts as hitting.

use super::distance::{point_triangle_sq, segment_segment_sq};
use crate::Vec3;

/// Fraction of the safe advance taken: below 1 so that the gap shrinks geometrically towards δ
/// instead of arriving at it exactly.
const SAFETY: f64 = 0.9;
/// Advances after which a pair still closing in counts as a hit (bounds the cost per query).
pub const MAX_ITERATIONS: usize = 100;
/// The minimum separation is at least this fraction of the largest coordinate magnitude, well
/// above the rounding error of a computed distance (a few ulps of the coordinates).
pub const ROUNDING_FLOOR: f64 = 1e-12;

/// Options of a query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CcdOptions {
    /// Primitives closer than this count as colliding [m].
    pub min_distance: f64,
}

impl Default for CcdOptions {
    fn default() -> Self {
        CcdOptions { min_distance: 0.0 }
    }
}

/// Which pair of primitives a query is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub enum PairKind {
    /// Points: vertex, then the face's three corners.
    #[default]
    VertexFace,
    /// Points: the first edge's two ends, then the second's.
    EdgeEdge,
}

fn distance_sq(kind: PairKind, x: &[Vec3; 4]) -> f64 {
    match kind {
        PairKind::VertexFace => point_triangle_sq(x[0], x[1], x[2], x[3]),
        PairKind::EdgeEdge => segment_segment_sq(x[0], x[1], x[2], x[3]),
    }
}

/// Time of impact in [0, 1] of primitives at `start` moving linearly to `end`, or None when
/// they stay further apart than the minimum separation.
pub fn ccd(kind: PairKind, start: &[Vec3; 4], end: &[Vec3; 4], options: &CcdOptions) -> Option<f64> {
    ccd_counted(kind, start, end, options).0
}

/// [`ccd`], with the number of distance evaluations it took.
pub fn ccd_counted(kind: PairKind, start: &[Vec3; 4], end: &[Vec3; 4], options: &CcdOptions) -> (Option<f64>, usize) {
    let scale = start.iter().chain(end.iter()).map(|p| p.amax()).fold(0.0, f64::max);
    let delta = options.min_distance.max(ROUNDING_FLOOR * scale.max(f64::MIN_POSITIVE));
    let mut p = [0usize, 1, 2, 3].map(|i| end[i] - start[i]);
    let mean = (p[0] + p[1] + p[2] + p[3]) / 4.0;
    p.iter_mut().for_each(|pi| *pi -= mean);
    let norm = |i: usize| p[i].norm();
    let l_p = match kind {
        PairKind::VertexFace => norm(0) + norm(1).max(norm(2)).max(norm(3)),
        PairKind::EdgeEdge => norm(0).max(norm(1)) + norm(2).max(norm(3)),
    };
    let at = |t: f64| [0usize, 1, 2, 3].map(|i| start[i] + (end[i] - start[i]) * t);
    let mut t = 0.0;
    let mut d = distance_sq(kind, start).sqrt();
    for evaluations in 1..=MAX_ITERATIONS {
        // A distance that overflowed (coordinates near 1e154 and beyond square to infinity) is
        // no answer: conservatively a hit where it happened (found by the property tests).
        if d <= 2.0 * delta || !d.is_finite() {
            return (Some(t), evaluations);
        }
        // The gap cannot close to δ within (d − δ)/l_p: past the step's end, no hit.
        if l_p == 0.0 || t + (d - delta) / l_p >= 1.0 {
            return (None, evaluations);
        }
        t += SAFETY * (d - delta) / l_p;
        d = distance_sq(kind, &at(t)).sqrt();
    }
    (Some(t), MAX_ITERATIONS + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3::new(x, y, z)
    }

    /// Found by the property tests (tests/engine/fuzz.rs): coordinates of 1e300 square to
    /// infinity and the distance to NaN, which used to come back as a time of impact of NaN.
    #[test]
    fn an_overflowing_distance_is_a_conservative_hit_not_nan() {
        let far = v(1e300, 0.0, 0.0);
        let x = [v(0.0, 0.0, 0.0), v(0.0, 0.0, 0.0), far, far];
        for kind in [PairKind::VertexFace, PairKind::EdgeEdge] {
            assert_eq!(ccd(kind, &x, &x, &CcdOptions::default()), Some(0.0));
        }
    }

    #[test]
    fn a_vertex_through_a_face_hits_at_the_crossing() {
        let tri = [v(-1.0, -1.0, 0.0), v(1.0, -1.0, 0.0), v(0.0, 1.0, 0.0)];
        let start = [v(0.0, 0.0, 1.0), tri[0], tri[1], tri[2]];
        let end = [v(0.0, 0.0, -1.0), tri[0], tri[1], tri[2]];
        let toi = ccd(PairKind::VertexFace, &start, &end, &CcdOptions::default()).unwrap();
        assert!(toi <= 0.5 && toi > 0.5 - 1e-9, "{toi}");
        // A minimum separation makes the impact earlier by δ / speed.
        let toi = ccd(PairKind::VertexFace, &start, &end, &CcdOptions { min_distance: 0.1 }).unwrap();
        assert!(toi <= 0.45 && toi > 0.4, "{toi}");
        // Missing the face (passing beside it) is no hit.
        let start = [v(3.0, 0.0, 1.0), tri[0], tri[1], tri[2]];
        let end = [v(3.0, 0.0, -1.0), tri[0], tri[1], tri[2]];
        assert_eq!(ccd(PairKind::VertexFace, &start, &end, &CcdOptions::default()), None);
    }

    #[test]
    fn hand_made_edge_cases() {
        let opts = CcdOptions::default();
        // Parallel edges that meet exactly at t = 1.
        let start = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0), v(1.0, 1.0, 0.0)];
        let end = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0)];
        assert!(ccd(PairKind::EdgeEdge, &start, &end, &opts).is_some());
        // A vertex arriving exactly on a face at t = 1.
        let tri = [v(-1.0, -1.0, 0.0), v(1.0, -1.0, 0.0), v(0.0, 1.0, 0.0)];
        let s = [v(0.2, 0.1, 1.0), tri[0], tri[1], tri[2]];
        let e = [v(0.2, 0.1, 0.0), tri[0], tri[1], tri[2]];
        assert!(ccd(PairKind::VertexFace, &s, &e, &opts).is_some());
        // Degenerate motion: nothing moves, apart → no hit; touching → hit at 0.
        assert_eq!(ccd(PairKind::VertexFace, &s, &s, &opts), None);
        assert_eq!(ccd(PairKind::VertexFace, &e, &e, &opts), Some(0.0));
        // A near miss by 1e-3 with no minimum separation: no hit; with δ = 1e-2: a hit.
        let e = [v(0.2, 0.1, 1e-3), tri[0], tri[1], tri[2]];
        assert_eq!(ccd(PairKind::VertexFace, &s, &e, &opts), None);
        assert!(ccd(PairKind::VertexFace, &s, &e, &CcdOptions { min_distance: 1e-2 }).is_some());
        // Crossing edges in a plane perpendicular to their motion.
        let start = [v(-1.0, 0.0, 1.0), v(1.0, 0.0, 1.0), v(0.0, -1.0, 0.0), v(0.0, 1.0, 0.0)];
        let end = [v(-1.0, 0.0, -1.0), v(1.0, 0.0, -1.0), v(0.0, -1.0, 0.0), v(0.0, 1.0, 0.0)];
        let toi = ccd(PairKind::EdgeEdge, &start, &end, &opts).unwrap();
        assert!((toi - 0.5).abs() < 1e-9);
    }
}
