//! [`project_psd_isotropic`](super::project_psd_isotropic) in SIMD lanes, one tet per lane: the
//! same nearest positive semi-definite matrix by the same structure (Smith, de Goes & Kim 2019):
//! with C = U Σ Vᵀ and `T = V ⊗ U`, `Tᵀ A T` is a 3×3 block over the stretches and three 2×2
//! blocks over the pairs; each block is clamped on its own and `T (blocks) Tᵀ` is the result.
//!
//! What differs is how the decompositions are found, since lanes cannot branch: the 3×3
//! symmetric eigenproblems (CᵀC for the SVD, the stretch block) by a fixed number of cyclic
//! Jacobi sweeps, and U by Gram–Schmidt on `C v₁, C v₂` with `u₃ = u₁ × u₂` (so σ₃ carries C's
//! sign; any orthogonal U and V with `Uᵀ C V` diagonal give the block structure). The
//! projection onto the semi-definite cone moves a matrix by no more than the matrix moved
//! (it is non-expansive), so the lanes' result is the per-tet one to the rounding of the
//! decompositions. A lane whose result is not finite (C of rank ≤ 1, where Gram–Schmidt has
//! nothing to normalize) is left to the per-tet code by the caller.

// Index loops over matrix entries read as the formulas they implement (an entry and its mirror
// are written together, rows and columns of different matrices meet).
#![allow(clippy::needless_range_loop)]

use pulp::Simd;

use crate::lanes::{LaneMat3, LaneMat9, LaneVec3, Lanes, MAX_LANES};

/// Cyclic Jacobi sweeps for a 3×3 symmetric matrix: the method converges quadratically once the
/// off-diagonal part is small, and 3×3 matrices reach full precision within four sweeps; the
/// fifth is margin.
const JACOBI_SWEEPS: usize = 5;

/// Positions in vec order of the stretch block's entries, (0,0), (1,1), (2,2) of C.
const STRETCH: [usize; 3] = [0, 4, 8];

/// The pair blocks: entries (i, j) and (j, i) of C, by their positions in vec order.
const PAIRS: [(usize, usize); 3] = [(3, 1), (6, 2), (7, 5)];

/// The eigenvalues of the symmetric `a` in each lane and its eigenvectors (the returned
/// matrix's columns), by cyclic Jacobi rotations (Golub & Van Loan §8.5; the rotation's tangent
/// is the smaller root, so each rotation is by at most 45°).
#[inline(always)]
fn symmetric_eigen<S: Simd>(a: &LaneMat3<S>) -> (LaneVec3<S>, LaneMat3<S>) {
    let simd = a.at(0, 0).simd();
    let (zero, one) = (Lanes::splat(simd, 0.0), Lanes::splat(simd, 1.0));
    let mut m = [[zero; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, e) in row.iter_mut().enumerate() {
            *e = a.at(i, j);
        }
    }
    let mut v = LaneMat3::identity_times(one);
    for _ in 0..JACOBI_SWEEPS {
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let r = 3 - p - q;
            let apq = m[p][q];
            let d = m[q][q] - m[p][p];
            // t = tan θ = 2 a_pq sgn(d) / (|d| + √(d² + 4 a_pq²)), and 0 where a_pq = d = 0.
            let denominator = d.abs() + (d * d + apq * apq * 4.0).sqrt();
            let numerator = d.if_less(zero, apq * -2.0, apq * 2.0);
            let t = zero.if_less(denominator, numerator / denominator, zero);
            let c = one / (t * t + 1.0).sqrt();
            let s = t * c;
            m[p][p] = m[p][p] - t * apq;
            m[q][q] = m[q][q] + t * apq;
            m[p][q] = zero;
            m[q][p] = zero;
            let (arp, arq) = (m[r][p], m[r][q]);
            m[r][p] = c * arp - s * arq;
            m[p][r] = m[r][p];
            m[r][q] = s * arp + c * arq;
            m[q][r] = m[r][q];
            for k in 0..3 {
                let (vkp, vkq) = (v.0[p][k], v.0[q][k]);
                v.0[p][k] = c * vkp - s * vkq;
                v.0[q][k] = s * vkp + c * vkq;
            }
        }
    }
    ([m[0][0], m[1][1], m[2][2]], v)
}

/// `C v`.
#[inline(always)]
fn times<S: Simd>(c: &LaneMat3<S>, v: LaneVec3<S>) -> LaneVec3<S> {
    let mut out = v;
    for (i, o) in out.iter_mut().enumerate() {
        *o = c.at(i, 0) * v[0] + c.at(i, 1) * v[1] + c.at(i, 2) * v[2];
    }
    out
}

#[inline(always)]
fn dot<S: Simd>(a: LaneVec3<S>, b: LaneVec3<S>) -> Lanes<S> {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn scaled<S: Simd>(a: LaneVec3<S>, s: Lanes<S>) -> LaneVec3<S> {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Orthogonal U and V with `Uᵀ C V` diagonal (see the module).
#[inline(always)]
fn svd<S: Simd>(c: &LaneMat3<S>) -> (LaneMat3<S>, LaneMat3<S>) {
    let one = Lanes::splat(c.at(0, 0).simd(), 1.0);
    let (mut l, mut v) = symmetric_eigen(&c.transpose().mul(c));
    // The eigenvalues of CᵀC (σ²) in decreasing order, the columns of V with them.
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        let (li, lj) = (l[i], l[j]);
        l[i] = li.if_less(lj, lj, li);
        l[j] = li.if_less(lj, li, lj);
        for k in 0..3 {
            let (a, b) = (v.0[i][k], v.0[j][k]);
            v.0[i][k] = li.if_less(lj, b, a);
            v.0[j][k] = li.if_less(lj, a, b);
        }
    }
    let w0 = times(c, v.0[0]);
    let u0 = scaled(w0, one / dot(w0, w0).sqrt());
    let w1 = times(c, v.0[1]);
    let along = dot(u0, w1);
    let w1 = [w1[0] - u0[0] * along, w1[1] - u0[1] * along, w1[2] - u0[2] * along];
    let u1 = scaled(w1, one / dot(w1, w1).sqrt());
    let u2 = [u0[1] * u1[2] - u0[2] * u1[1], u0[2] * u1[0] - u0[0] * u1[2], u0[0] * u1[1] - u0[1] * u1[0]];
    (LaneMat3([u0, u1, u2]), v)
}

/// Entry (p, q) of `Tᵀ A T` from T and `A T`.
#[inline(always)]
fn rotated<S: Simd>(t: &LaneMat9<S>, at: &LaneMat9<S>, p: usize, q: usize) -> Lanes<S> {
    let mut sum = t[0][p] * at[0][q];
    for r in 1..9 {
        sum = sum + t[r][p] * at[r][q];
    }
    sum
}

/// `a` (symmetric, at deformation `c`) replaced by its nearest positive semi-definite matrix in
/// the lanes where `project[l]`; returns the lanes where that result is not finite (their `a`
/// is then unspecified: the caller projects them per tet).
#[inline(always)]
pub fn project_isotropic_lanes<S: Simd>(a: &mut LaneMat9<S>, c: &LaneMat3<S>, project: &[bool; MAX_LANES]) -> [bool; MAX_LANES] {
    let simd = c.at(0, 0).simd();
    let (zero, half) = (Lanes::splat(simd, 0.0), Lanes::splat(simd, 0.5));
    let (u, v) = svd(c);
    // T[3q + p][3n + m] = V[q, n] U[p, m]: column (m, n) of T is vec(u_m v_nᵀ).
    let mut t = [[zero; 9]; 9];
    for (r, row) in t.iter_mut().enumerate() {
        for (col, e) in row.iter_mut().enumerate() {
            *e = v.at(r / 3, col / 3) * u.at(r % 3, col % 3);
        }
    }
    // A T, then the blocks' entries of Tᵀ A T.
    let mut at = [[zero; 9]; 9];
    for (r, row) in at.iter_mut().enumerate() {
        for (q, e) in row.iter_mut().enumerate() {
            let mut sum = a[r][0] * t[0][q];
            for s in 1..9 {
                sum = sum + a[r][s] * t[s][q];
            }
            *e = sum;
        }
    }
    let mut b = [[zero; 9]; 9];
    // The stretch block: its eigenvalues clamped at zero where one is negative.
    let mut block = LaneMat3::zeros(simd);
    for i in 0..3 {
        for j in i..3 {
            block.0[j][i] = rotated(&t, &at, STRETCH[i], STRETCH[j]);
            block.0[i][j] = block.0[j][i];
        }
    }
    let (lambda, w) = symmetric_eigen(&block);
    let least = lambda[0].if_less(lambda[1], lambda[0], lambda[1]);
    let least = least.if_less(lambda[2], least, lambda[2]);
    let clamped = [lambda[0].max(zero), lambda[1].max(zero), lambda[2].max(zero)];
    for i in 0..3 {
        for j in 0..3 {
            let fixed = w.at(i, 0) * w.at(j, 0) * clamped[0] + w.at(i, 1) * w.at(j, 1) * clamped[1] + w.at(i, 2) * w.at(j, 2) * clamped[2];
            b[STRETCH[i]][STRETCH[j]] = least.if_less(zero, fixed, block.at(i, j));
        }
    }
    let mut changed = least.if_less(zero, Lanes::splat(simd, 1.0), zero);
    // The pairs: [[x, y], [y, z]] has eigenvalues (x + z)/2 ± √(((x − z)/2)² + y²); where the
    // smaller is negative it becomes zero and the larger stays, along its eigenvector.
    for (p, q) in PAIRS {
        let (x, y_pq, y_qp, z) = (rotated(&t, &at, p, p), rotated(&t, &at, p, q), rotated(&t, &at, q, p), rotated(&t, &at, q, q));
        let y = (y_pq + y_qp) * 0.5;
        let mean = (x + z) * 0.5;
        let radius = ((x - z) * (x - z) * 0.25 + y * y).sqrt();
        let larger = (mean + radius).max(zero);
        let (dx, dy) = (y, mean + radius - x);
        let n = (dx * dx + dy * dy).sqrt();
        let ex = zero.if_less(n, dx / n, Lanes::splat(simd, 1.0));
        let ey = zero.if_less(n, dy / n, zero);
        let negative = mean - radius;
        b[p][p] = negative.if_less(zero, larger * ex * ex, x);
        b[p][q] = negative.if_less(zero, larger * ex * ey, y_pq);
        b[q][p] = negative.if_less(zero, larger * ex * ey, y_qp);
        b[q][q] = negative.if_less(zero, larger * ey * ey, z);
        changed = negative.if_less(zero, Lanes::splat(simd, 1.0), changed);
    }
    // T B Tᵀ from B's non-zeros: (T B)[r][q] = Σ_p T[r][p] B[p][q] over the block of q.
    let mut tb = [[zero; 9]; 9];
    for (r, row) in tb.iter_mut().enumerate() {
        for s in STRETCH {
            row[s] = t[r][STRETCH[0]] * b[STRETCH[0]][s] + t[r][STRETCH[1]] * b[STRETCH[1]][s] + t[r][STRETCH[2]] * b[STRETCH[2]][s];
        }
        for (p, q) in PAIRS {
            row[p] = t[r][p] * b[p][p] + t[r][q] * b[q][p];
            row[q] = t[r][p] * b[p][q] + t[r][q] * b[q][q];
        }
    }
    // The lanes that take the projection: asked for, and changed by it (a semi-definite matrix
    // whose factorization failed on a zero pivot stays as it was, as per tet).
    let mut take = [0.0; MAX_LANES];
    let changed = changed.to_array();
    for l in 0..Lanes::<S>::COUNT {
        take[l] = if project[l] && changed[l] > 0.5 { 1.0 } else { 0.0 };
    }
    let take = Lanes::load(simd, &take);
    let mut total = zero;
    for r in 0..9 {
        for col in r..9 {
            let mut h = tb[r][0] * t[col][0];
            for q in 1..9 {
                h = h + tb[r][q] * t[col][q];
            }
            total = total + h;
            let e = half.if_less(take, h, a[r][col]);
            a[r][col] = e;
            a[col][r] = e;
        }
    }
    let mut failed = [false; MAX_LANES];
    for (l, (f, s)) in failed.iter_mut().zip(total.to_array()).enumerate().take(Lanes::<S>::COUNT) {
        *f = project[l] && !s.is_finite();
    }
    failed
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::test_support::{lane_models, random_deformation, random_rotation, rng};
    use crate::material::{project_psd_isotropic, Hyperelastic, Mat9};
    use crate::Mat3;
    use pulp::WithSimd;
    use rand::RngExt;

    /// The lane projection of each `(∂P/∂C, C)` against the per-tet one: the largest difference
    /// relative to the matrix, and how many the per-tet code changed.
    struct Compare<'a>(&'a [(Mat9, Mat3)]);

    impl WithSimd for Compare<'_> {
        type Output = (f64, usize);
        fn with_simd<S: Simd>(self, simd: S) -> (f64, usize) {
            let (mut worst, mut changed) = (0.0f64, 0);
            for chunk in self.0.chunks(Lanes::<S>::COUNT) {
                let zero = Lanes::splat(simd, 0.0);
                let (mut a, mut c) = ([[zero; 9]; 9], LaneMat3::zeros(simd));
                let lane = |f: &dyn Fn(&(Mat9, Mat3)) -> f64| {
                    let mut v = [0.0; MAX_LANES];
                    for (l, e) in v.iter_mut().enumerate().take(Lanes::<S>::COUNT) {
                        *e = f(&chunk[l.min(chunk.len() - 1)]);
                    }
                    Lanes::load(simd, &v)
                };
                for r in 0..9 {
                    for col in 0..9 {
                        a[r][col] = lane(&|(m, _)| 0.5 * (m[(r, col)] + m[(col, r)]));
                    }
                }
                for i in 0..3 {
                    for j in 0..3 {
                        c.0[j][i] = lane(&|(_, cm)| cm[(i, j)]);
                    }
                }
                let mut project = [false; MAX_LANES];
                project[..chunk.len()].iter_mut().for_each(|p| *p = true);
                let failed = project_isotropic_lanes(&mut a, &c, &project);
                for (l, (m, cm)) in chunk.iter().enumerate() {
                    assert!(!failed[l], "C of full rank: the lanes' decomposition should not fail");
                    let mut reference = *m;
                    changed += usize::from(project_psd_isotropic(&mut reference, cm));
                    let got = Mat9::from_fn(|r, col| a[r][col].to_array()[l]);
                    worst = worst.max((got - reference).norm() / m.norm());
                }
            }
            (worst, changed)
        }
    }

    #[test]
    fn lane_projection_equals_the_per_tet_one_to_rounding() {
        let models = lane_models();
        let mut r = rng(81);
        let mut cases = Vec::new();
        for m in &models {
            for k in 0..120 {
                let mut c = random_deformation(&mut r, 0.3, 1.8);
                if k % 6 == 1 {
                    // Two singular values equal (the decomposition is not unique there).
                    let s = r.random_range(0.5..1.5);
                    c = random_rotation(&mut r)
                        * Mat3::from_diagonal(&crate::Vec3::new(s, s, r.random_range(0.5..1.5)))
                        * random_rotation(&mut r);
                }
                if k % 6 == 2 {
                    c = random_rotation(&mut r) * r.random_range(0.8..1.2);
                }
                if k % 4 == 0 && m.allows_inversion() {
                    c.column_mut(0).neg_mut();
                }
                cases.push((m.stress_derivative(&c), c));
            }
        }
        for arch in [pulp::Arch::Scalar, pulp::Arch::new()] {
            let (worst, changed) = arch.dispatch(Compare(&cases));
            // Both projections are exact but for rounding, and the projection onto the
            // semi-definite cone is non-expansive: what separates them is the decompositions'
            // rounding, a few hundred ε of the matrix at most.
            assert!(worst < 1e-13, "relative difference {worst:e}");
            assert!(changed > cases.len() / 4, "only {changed} of {} projected", cases.len());
        }
    }
}
