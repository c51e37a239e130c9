//! The distance of a primitive pair as a smooth function of its twelve coordinates, for the
//! barrier contact of implicit steps (docs/physics.md §9.4, after Li et al. 2020, "Incremental
//! Potential Contact", §4 and its supplement).
//!
//! A vertex–face or edge–edge pair's distance is, at any configuration, the distance between
//! two of its features: a point and a point, a point and a line, a point and a plane, or two
//! lines ([`DistanceType`], chosen from the closest points). Each of those is a smooth formula,
//! written once here over any number type, so the same code gives the value (`f64`) and, through
//! the dual numbers of `num-dual`, the exact gradient and Hessian that Newton needs — no
//! hand-expanded 12×12 expressions to get wrong. Nearly parallel edges would make the edge–edge
//! barrier's Hessian blow up where the closest points jump; IPC's mollifier `e(c)` on
//! `c = |e₀ × e₁|²` fades the pair out there (the pair's barrier is `e(c) b(d)`).

use nalgebra::{SMatrix, SVector, SymmetricEigen, Vector3};
use num_dual::DualNum;

use super::ccd::PairKind;
use super::distance::{point_triangle, segment_segment};
use crate::Vec3;

/// Twelve coordinates: the pair's four points, three each.
pub type Vec12 = SVector<f64, 12>;
/// A pair's 12×12 Hessian.
pub type Mat12 = SMatrix<f64, 12, 12>;

/// The mollifier's threshold relative to the edges' rest lengths: `ε_x = EDGE_PARALLEL ·
/// |e₀|²|e₁|²` (IPC's choice; edges closer to parallel than about 1.8° are mollified).
pub const EDGE_PARALLEL: f64 = 1e-3;

/// Which features of a pair are closest: indices among its four points (vertex–face: the
/// vertex, then the face's corners; edge–edge: the first edge's ends, then the second's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DistanceType {
    /// Points `.0` and `.1`.
    PointPoint(u8, u8),
    /// Point `.0` and the line through points `.1` and `.2`.
    PointLine(u8, u8, u8),
    /// Point 0 and the plane of points 1, 2, 3.
    PointPlane,
    /// The lines through points 0–1 and 2–3.
    LineLine,
}

/// Edges closer to parallel than this (|e₀ × e₁|² over |e₀|²|e₁|², about 1e-5° apart) are
/// parallel: their lines' distance divides by |e₀ × e₁| (rounding, or zero), so the distance is
/// taken between an end and the other edge instead (the mollifier has faded the pair to ~1e-7).
const PARALLEL_EDGES: f64 = 1e-14;

/// The closest end-to-edge distance of two parallel edges and its type (point–line, or
/// point–point where the end's projection falls outside the other edge).
fn parallel_edges(x: &[Vec3; 4]) -> (f64, DistanceType) {
    let mut best = (f64::INFINITY, DistanceType::PointPoint(0, 2));
    for (p, a, b) in [(0u8, 2u8, 3u8), (1, 2, 3), (2, 0, 1), (3, 0, 1)] {
        let (pp, pa, pb) = (x[p as usize], x[a as usize], x[b as usize]);
        let e = pb - pa;
        let t = (pp - pa).dot(&e) / e.norm_squared();
        let (d2, kind) = if t <= 0.0 {
            ((pp - pa).norm_squared(), DistanceType::PointPoint(p, a))
        } else if t >= 1.0 {
            ((pp - pb).norm_squared(), DistanceType::PointPoint(p, b))
        } else {
            ((pp - pa - e * t).norm_squared(), DistanceType::PointLine(p, a, b))
        };
        if d2 < best.0 {
            best = (d2, kind);
        }
    }
    best
}

/// The squared distance of the pair at `x` [m²] and the features that realise it.
pub fn distance_type(kind: PairKind, x: &[Vec3; 4]) -> (f64, DistanceType) {
    match kind {
        PairKind::VertexFace => {
            let (d2, w) = point_triangle(x[0], x[1], x[2], x[3]);
            let on: Vec<u8> = (0..3u8).filter(|&k| w[k as usize] > 0.0).map(|k| k + 1).collect();
            let t = match on.as_slice() {
                [a] => DistanceType::PointPoint(0, *a),
                [a, b] => DistanceType::PointLine(0, *a, *b),
                _ => DistanceType::PointPlane,
            };
            (d2, t)
        }
        PairKind::EdgeEdge => {
            let (e0, e1) = (x[1] - x[0], x[3] - x[2]);
            if e0.cross(&e1).norm_squared() <= PARALLEL_EDGES * e0.norm_squared() * e1.norm_squared() {
                return parallel_edges(x);
            }
            let (d2, s, t) = segment_segment(x[0], x[1], x[2], x[3]);
            let end = |u: f64, first: u8| {
                if u <= 0.0 {
                    Some(first)
                } else if u >= 1.0 {
                    Some(first + 1)
                } else {
                    None
                }
            };
            let t = match (end(s, 0), end(t, 2)) {
                (Some(a), Some(b)) => DistanceType::PointPoint(a, b),
                (Some(a), None) => DistanceType::PointLine(a, 2, 3),
                (None, Some(b)) => DistanceType::PointLine(b, 0, 1),
                (None, None) => DistanceType::LineLine,
            };
            (d2, t)
        }
    }
}

/// `|v|²` over any number type.
#[inline]
fn sq<D: DualNum<Primitive = f64> + Copy>(v: &Vector3<D>) -> D {
    v.dot(v)
}

/// The squared distance [m²] between the features `t` of the points `x`.
pub fn squared_distance<D: DualNum<Primitive = f64> + Copy>(t: DistanceType, x: &[Vector3<D>; 4]) -> D {
    match t {
        DistanceType::PointPoint(i, j) => sq(&(x[i as usize] - x[j as usize])),
        DistanceType::PointLine(p, a, b) => {
            let (p, a, b) = (x[p as usize], x[a as usize], x[b as usize]);
            let e = b - a;
            sq(&(p - a).cross(&e)) / sq(&e)
        }
        DistanceType::PointPlane => {
            let n = (x[2] - x[1]).cross(&(x[3] - x[1]));
            let h = (x[0] - x[1]).dot(&n);
            h * h / sq(&n)
        }
        DistanceType::LineLine => {
            let n = (x[1] - x[0]).cross(&(x[3] - x[2]));
            let h = (x[0] - x[2]).dot(&n);
            h * h / sq(&n)
        }
    }
}

/// IPC's edge–edge mollifier `e(c) = (2 − c/ε_x) c/ε_x` for `c = |e₀ × e₁|² < ε_x`, 1 beyond: C¹,
/// zero for parallel edges.
pub fn edge_mollifier<D: DualNum<Primitive = f64> + Copy>(x: &[Vector3<D>; 4], eps_x: f64) -> D {
    let c = sq(&(x[1] - x[0]).cross(&(x[3] - x[2])));
    if c.re() >= eps_x {
        D::from(1.0)
    } else {
        let r = c / eps_x;
        (-r + 2.0) * r
    }
}

/// The clamped log barrier `b(d) = −(d − d̂)² ln(d/d̂)` over any number type (zero at and beyond
/// d̂; the caller keeps to 0 < d < d̂).
fn barrier<D: DualNum<Primitive = f64> + Copy>(d: D, d_hat: f64) -> D {
    let g = d - d_hat;
    -(g * g) * (d / d_hat).ln()
}

/// One pair's barrier as the potential sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairBarrier {
    /// The features whose distance it is.
    pub distance: DistanceType,
    /// The edge–edge mollifier's ε_x [m⁴], None for vertex–face pairs.
    pub mollifier: Option<f64>,
    /// d̂ [m].
    pub d_hat: f64,
}

impl PairBarrier {
    /// `e(x) b(d(x))` [m²·(unit of b)] at the points `x`.
    pub fn energy<D: DualNum<Primitive = f64> + Copy>(&self, x: &[Vector3<D>; 4]) -> D {
        let d = squared_distance(self.distance, x).sqrt();
        let b = barrier(d, self.d_hat);
        match self.mollifier {
            Some(eps) => edge_mollifier(x, eps) * b,
            None => b,
        }
    }

    /// The energy at `x`.
    pub fn value(&self, x: &[Vec3; 4]) -> f64 {
        self.energy(x)
    }

    /// The energy and its gradient over the twelve coordinates.
    pub fn gradient(&self, x: &[Vec3; 4]) -> (f64, Vec12) {
        num_dual::gradient(|y: SVector<_, 12>| self.energy(&points(&y)), &flatten(x))
    }

    /// The energy, its gradient and its Hessian over the twelve coordinates.
    pub fn hessian(&self, x: &[Vec3; 4]) -> (f64, Vec12, Mat12) {
        num_dual::hessian(|y: SVector<_, 12>| self.energy(&points(&y)), &flatten(x))
    }
}

/// The four points as twelve coordinates.
pub fn flatten(x: &[Vec3; 4]) -> Vec12 {
    Vec12::from_fn(|k, _| x[k / 3][k % 3])
}

/// Twelve coordinates as four points.
fn points<D: DualNum<Primitive = f64> + Copy>(y: &SVector<D, 12>) -> [Vector3<D>; 4] {
    std::array::from_fn(|k| Vector3::new(y[3 * k], y[3 * k + 1], y[3 * k + 2]))
}

/// The nearest positive semi-definite matrix to the symmetric `h` (negative eigenvalues set
/// to zero), as IPC projects each pair's Hessian.
pub fn project_psd12(h: &Mat12) -> Mat12 {
    let eig = SymmetricEigen::new(*h);
    if eig.eigenvalues.iter().all(|&l| l >= 0.0) {
        return *h;
    }
    let clamped = eig.eigenvalues.map(|l| l.max(0.0));
    eig.eigenvectors * Mat12::from_diagonal(&clamped) * eig.eigenvectors.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::{point_triangle_sq, segment_segment_sq};

    /// A pair of points moved to give each distance type.
    fn configurations() -> Vec<(PairKind, [Vec3; 4], DistanceType)> {
        let tri = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.1, 0.05), Vec3::new(0.2, 0.9, -0.04)];
        let vf = |p: Vec3| [p, tri[0], tri[1], tri[2]];
        let e = |a: Vec3, b: Vec3| [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.05, 0.02), a, b];
        vec![
            (PairKind::VertexFace, vf(Vec3::new(0.3, 0.3, 0.2)), DistanceType::PointPlane),
            (PairKind::VertexFace, vf(Vec3::new(-0.2, -0.3, 0.1)), DistanceType::PointPoint(0, 1)),
            (PairKind::VertexFace, vf(Vec3::new(0.5, -0.3, 0.1)), DistanceType::PointLine(0, 1, 2)),
            (PairKind::EdgeEdge, e(Vec3::new(0.4, -0.5, 0.3), Vec3::new(0.6, 0.5, 0.25)), DistanceType::LineLine),
            (PairKind::EdgeEdge, e(Vec3::new(1.3, -0.5, 0.3), Vec3::new(1.5, 0.5, 0.25)), DistanceType::PointLine(1, 2, 3)),
            (PairKind::EdgeEdge, e(Vec3::new(-0.5, 0.2, 0.3), Vec3::new(-0.9, 0.7, 0.2)), DistanceType::PointPoint(0, 2)),
            (PairKind::EdgeEdge, e(Vec3::new(0.5, 0.3, 0.3), Vec3::new(0.5, 1.3, 0.25)), DistanceType::PointLine(2, 0, 1)),
            // Nearly parallel edges (0.06°), where the mollifier acts.
            (
                PairKind::EdgeEdge,
                [Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0), Vec3::new(-0.3, -0.0005, 0.1), Vec3::new(1.3, 0.0005, 0.1)],
                DistanceType::LineLine,
            ),
        ]
    }

    fn perturbed(x: &[Vec3; 4], k: usize, h: f64) -> [Vec3; 4] {
        let mut y = *x;
        y[k / 3][k % 3] += h;
        y
    }

    #[test]
    fn each_type_is_the_distance_where_it_is_chosen() {
        for (kind, x, expected) in configurations() {
            let (d2, t) = distance_type(kind, &x);
            assert_eq!(t, expected, "{kind:?} {x:?}");
            let exact = match kind {
                PairKind::VertexFace => point_triangle_sq(x[0], x[1], x[2], x[3]),
                PairKind::EdgeEdge => segment_segment_sq(x[0], x[1], x[2], x[3]),
            };
            assert!((squared_distance(t, &x) - exact).abs() <= 1e-14 * exact, "{t:?}: {} vs {exact}", squared_distance(t, &x));
            assert_eq!(d2, exact);
        }
    }

    /// Central differences of the gradient (for the Hessian) and of the value (for the gradient)
    /// agree with the dual numbers' derivatives to the differences' truncation error, O(h²).
    #[test]
    fn barrier_derivatives_match_central_differences_for_every_type_and_nearly_parallel_edges() {
        for (kind, x, _) in configurations() {
            let (d2, t) = distance_type(kind, &x);
            let d_hat = 2.0 * d2.sqrt();
            let rest_edges = (x[1] - x[0]).norm_squared() * (x[3] - x[2]).norm_squared();
            let mollifier = (kind == PairKind::EdgeEdge).then_some(EDGE_PARALLEL * rest_edges);
            let pair = PairBarrier { distance: t, mollifier, d_hat };
            let (v, g, h) = pair.hessian(&x);
            assert!((v - pair.value(&x)).abs() <= 1e-15 * v.abs());
            assert!((g - pair.gradient(&x).1).norm() <= 1e-12 * g.norm());
            // The step resolves the smallest length the derivatives vary over: the distance,
            // and for nearly parallel edges |e₀ × e₁| (the closest points move by the offset over it).
            let parallel = (x[1] - x[0]).cross(&(x[3] - x[2])).norm();
            let step = 1e-5 * d2.sqrt().min(parallel);
            for k in 0..12 {
                let fd = (pair.value(&perturbed(&x, k, step)) - pair.value(&perturbed(&x, k, -step))) / (2.0 * step);
                assert!((fd - g[k]).abs() <= 1e-6 * g.norm(), "{t:?} ∂{k}: {fd} vs {}", g[k]);
                let fd_col = (pair.gradient(&perturbed(&x, k, step)).1 - pair.gradient(&perturbed(&x, k, -step)).1) / (2.0 * step);
                let error = (fd_col - h.column(k)).norm() / h.norm();
                assert!(error <= 1e-6, "{t:?} column {k}: relative error {error:e}");
            }
            assert!((h - h.transpose()).norm() <= 1e-12 * h.norm());
            let psd = project_psd12(&h);
            assert!(SymmetricEigen::new(psd).eigenvalues.min() >= -1e-10 * h.norm());
        }
    }

    #[test]
    fn exactly_parallel_edges_take_an_end_to_edge_distance_and_stay_finite() {
        // Two edges of aligned cubes' faces: parallel, 1 mm apart, overlapping over half.
        let x = [Vec3::zeros(), Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.05, 0.001, 0.0), Vec3::new(0.15, 0.001, 0.0)];
        let (d2, t) = distance_type(PairKind::EdgeEdge, &x);
        assert!((d2.sqrt() - 0.001).abs() < 1e-15, "{}", d2.sqrt());
        assert!(matches!(t, DistanceType::PointLine(..)), "{t:?}");
        let pair = PairBarrier { distance: t, mollifier: Some(EDGE_PARALLEL * 0.1f64.powi(4)), d_hat: 0.002 };
        let (v, g, h) = pair.hessian(&x);
        assert!(v.is_finite() && g.iter().all(|c| c.is_finite()) && h.iter().all(|c| c.is_finite()));
        assert_eq!(v, 0.0, "the mollifier fades exactly parallel edges out");
    }

    #[test]
    fn the_mollifier_fades_parallel_edges_out_continuously() {
        let x = |angle: f64| [Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 0.1), Vec3::new(angle.cos(), angle.sin(), 0.1)];
        let eps = EDGE_PARALLEL;
        assert_eq!(edge_mollifier(&x(0.0), eps), 0.0);
        assert_eq!(edge_mollifier(&x(0.5), eps), 1.0);
        // c = sin²θ: continuous at the threshold, and the value rises monotonically below it.
        let threshold = eps.sqrt().asin();
        assert!((edge_mollifier(&x(threshold * (1.0 - 1e-9)), eps) - 1.0).abs() < 1e-8);
        let samples: Vec<f64> = (0..10).map(|k| edge_mollifier(&x(threshold * k as f64 / 10.0), eps)).collect();
        assert!(samples.windows(2).all(|w| w[1] > w[0]));
    }
}
