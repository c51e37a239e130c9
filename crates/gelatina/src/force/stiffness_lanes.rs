//! A tet's matrix blocks for Newton's method in SIMD lanes (docs/physics.md §3.3, §5): what the
//! per-tet assembly computes — ∂P/∂C (projected onto the positive semi-definite matrices), the
//! viscous Rayleigh function's second derivative, the 4×4 corner blocks of `stiffness.rs` —
//! one tet per lane.
//!
//! ∂P/∂C is written out entry by entry from the model's [`StressDifferential`] instead of
//! applying the differential to nine unit directions (`material::from_differential`): with
//! `A[3j+i, 3n+m] = ∂P_ij/∂C_mn`,
//!
//! - `dC Q` gives `δ_im Q_nj`; `p (C : dC) C` gives `p C_ij C_mn`; `q (cof : dC) cof` gives
//!   `q cof_ij cof_mn`;
//! - `r d cof(dC)` gives `r ε_iml ε_jnq C_lq` (cof_ij = ½ ε_ikl ε_jpq C_kp C_lq);
//! - `m (C dCᵀ C + b dC)` gives `m (C_in C_mj + δ_jn b_im)`.
//!
//! Every term is symmetric under (i, j) ↔ (m, n), so 45 entries are computed and mirrored. The
//! positive definite test is nalgebra's (a Cholesky factorization whose pivots are all
//! positive), in lanes; the lanes that fail it are projected in lanes too
//! ([`project_isotropic_lanes`]), and by the per-tet code ([`project_psd_isotropic`]) only where
//! that gives no finite result. The results equal the per-tet assembly's to rounding (tested
//! below), not to the bit: the sums are taken in another order, the SVD found another way.

// Index loops over matrix entries read as the formulas they implement (an entry and its mirror
// are written together, rows and columns of different matrices meet).
#![allow(clippy::needless_range_loop)]

use pulp::Simd;

use super::coloring::ForceTet;
use crate::lanes::{LaneHyperelastic, LaneMat3, LaneMat9, LaneVec3, Lanes, StressDifferential, MAX_LANES};
use crate::material::{project_isotropic_lanes, project_psd_isotropic, ElasticModel, Mat9};
use crate::{Mat3, Vec3};

/// Entries of a tet's sixteen 3×3 corner blocks: `4·ka + kb` is the block of corners (ka, kb)
/// and `3j + i` its entry (i, j), as `Mat3`'s storage.
const BLOCK_ENTRIES: usize = 16 * 9;

/// The corner blocks `K_ab` [N/m] of up to [`MAX_LANES`] tets, lane by lane.
#[derive(Debug, Clone)]
pub struct LaneBlocks {
    values: [[f64; MAX_LANES]; BLOCK_ENTRIES],
}

impl Default for LaneBlocks {
    fn default() -> Self {
        LaneBlocks { values: [[0.0; MAX_LANES]; BLOCK_ENTRIES] }
    }
}

impl LaneBlocks {
    /// Block (ka, kb) of the tet in lane `lane`.
    #[inline]
    pub fn block(&self, lane: usize, ka: usize, kb: usize) -> Mat3 {
        let base = 9 * (4 * ka + kb);
        Mat3::from_fn(|i, j| self.values[base + 3 * j + i][lane])
    }
}

/// The viscous term of an implicit stage: the geometry it is lagged at and its weight.
#[derive(Debug, Clone, Copy)]
pub struct LaggedViscosity<'a> {
    /// Positions the viscosity's geometry is taken at (a stage's start) [m], shape (vertex_count, 3).
    pub x_lag: &'a [Vec3],
    /// Shear viscosity η [Pa·s].
    pub eta: f64,
    /// Bulk viscosity ζ [Pa·s].
    pub zeta: f64,
    /// 1/τ [1/s]: the Rayleigh function's second derivative over Ċ divided by the stage's τ is
    /// its second derivative over x.
    pub inv_tau: f64,
}

/// Lane l from `value(tet of lane l)`; lanes past `tets.len()` repeat the last tet.
#[inline(always)]
fn gather<S: Simd>(simd: S, tets: &[ForceTet], value: impl Fn(&ForceTet) -> f64) -> Lanes<S> {
    let mut a = [0.0; MAX_LANES];
    for (l, e) in a.iter_mut().enumerate().take(Lanes::<S>::COUNT) {
        *e = value(&tets[l.min(tets.len() - 1)]);
    }
    Lanes::load(simd, &a)
}

/// `C = Ds B` of each lane's tet at positions `x`.
#[inline(always)]
fn deformation<S: Simd>(simd: S, tets: &[ForceTet], x: &[Vec3]) -> LaneMat3<S> {
    // Loops, not closures, around lane operations (see `crate::lanes`).
    let zero = Lanes::splat(simd, 0.0);
    let mut corners = [[zero; 3]; 4];
    for (a, corner) in corners.iter_mut().enumerate() {
        for (i, e) in corner.iter_mut().enumerate() {
            *e = gather(simd, tets, |t| x[t.vertices[a] as usize][i]);
        }
    }
    LaneMat3::edges(&corners).mul(&inverse_edges(simd, tets))
}

/// Each lane's `B = Dm⁻¹`.
#[inline(always)]
fn inverse_edges<S: Simd>(simd: S, tets: &[ForceTet]) -> LaneMat3<S> {
    let mut b = LaneMat3::zeros(simd);
    for j in 0..3 {
        for i in 0..3 {
            b.0[j][i] = gather(simd, tets, |t| t.rest.inverse_edges[(i, j)]);
        }
    }
    b
}

/// `ε_iml` for i ≠ m (l the third index): +1 when (i, m, l) is cyclic.
#[inline(always)]
fn levi_civita_positive(i: usize, m: usize) -> bool {
    (m + 3 - i) % 3 == 1
}

/// ∂P/∂C at C from the model's differential (see the module).
#[inline(always)]
fn stress_derivative_lanes<S: Simd>(c: &LaneMat3<S>, cof: &LaneMat3<S>, d: &StressDifferential<S>) -> LaneMat9<S> {
    let zero = Lanes::splat(c.at(0, 0).simd(), 0.0);
    // Not `mul_tr_symmetric`: inlined here, rustc 1.95's release build computed wrong entries
    // of b with it (the unit test below caught it; the same code in a debug build, or this
    // function not inlined, was right).
    let b = c.mul_tr(c);
    let mut a = [[zero; 9]; 9];
    for col in 0..9 {
        let (m, n) = (col % 3, col / 3);
        for row in 0..=col {
            let (i, j) = (row % 3, row / 3);
            let mut v = if i == m { d.right.at(n, j) } else { zero };
            if let Some(p) = d.along_c {
                v = v + p * (c.at(i, j) * c.at(m, n));
            }
            if let Some(q) = d.along_cofactor {
                v = v + q * (cof.at(i, j) * cof.at(m, n));
            }
            if let Some(r) = d.cofactor_rate {
                if i != m && j != n {
                    let term = r * c.at(3 - i - m, 3 - j - n);
                    v = if levi_civita_positive(i, m) == levi_civita_positive(j, n) { v + term } else { v - term };
                }
            }
            if let Some(mixed) = d.mixed {
                let mut t = c.at(i, n) * c.at(m, j);
                if j == n {
                    t = t + b.at(i, m);
                }
                v = v + mixed * t;
            }
            a[row][col] = v;
        }
    }
    for col in 0..9 {
        for row in col + 1..9 {
            a[row][col] = a[col][row];
        }
    }
    a
}

/// Whether each lane's `a` is positive definite: nalgebra's test (every pivot of its Cholesky
/// factorization positive; a failed lane's later pivots are NaN and fail too).
#[inline(always)]
fn positive_definite_lanes<S: Simd>(a: &LaneMat9<S>) -> [bool; MAX_LANES] {
    let mut l = *a;
    let mut ok = [true; MAX_LANES];
    for j in 0..9 {
        let mut pivot = l[j][j];
        for k in 0..j {
            pivot = pivot - l[j][k] * l[j][k];
        }
        for (o, p) in ok.iter_mut().zip(pivot.to_array()) {
            *o &= p > 0.0;
        }
        let root = pivot.sqrt();
        for i in j + 1..9 {
            let mut v = l[i][j];
            for k in 0..j {
                v = v - l[i][k] * l[j][k];
            }
            l[i][j] = v / root;
        }
        l[j][j] = root;
    }
    ok
}

/// The lanes of `a` that are not positive definite replaced by their projection: in lanes
/// ([`project_isotropic_lanes`]), per tet where that fails (on that lane's matrix and
/// deformation `c`).
#[inline(always)]
fn project_lanes<S: Simd>(a: &mut LaneMat9<S>, c: &LaneMat3<S>, count: usize) {
    let ok = positive_definite_lanes(a);
    if ok[..count].iter().all(|&o| o) {
        return;
    }
    let original = *a;
    let mut project = [false; MAX_LANES];
    for (p, o) in project.iter_mut().zip(&ok).take(count) {
        *p = !o;
    }
    let failed = project_isotropic_lanes(a, c, &project);
    if !failed.iter().any(|&f| f) {
        return;
    }
    let simd = c.at(0, 0).simd();
    let mut values = [[0.0; MAX_LANES]; 81];
    for (k, v) in values.iter_mut().enumerate() {
        *v = a[k % 9][k / 9].to_array();
        let before = original[k % 9][k / 9].to_array();
        for l in (0..count).filter(|&l| failed[l]) {
            v[l] = before[l];
        }
    }
    let c_values: [[f64; MAX_LANES]; 9] = std::array::from_fn(|k| c.at(k % 3, k / 3).to_array());
    for lane in (0..count).filter(|&l| failed[l]) {
        let mut h = Mat9::from_fn(|r, col| values[9 * col + r][lane]);
        let c_lane = Mat3::from_fn(|i, j| c_values[3 * j + i][lane]);
        project_psd_isotropic(&mut h, &c_lane);
        for (k, v) in values.iter_mut().enumerate() {
            v[lane] = h[(k % 9, k / 9)];
        }
    }
    for (k, v) in values.iter().enumerate() {
        a[k % 9][k / 9] = Lanes::load(simd, v);
    }
}

/// The viscous Rayleigh function's second derivative over Ċ at the lagged geometry `c_lag`,
/// divided by the lagged volume `V0 det C_lag` (`stiffness::viscous_derivative` with
/// `L = Ċ C⁻¹`): `η δ_im (C⁻¹C⁻ᵀ)_nj + η C⁻¹_ni C⁻¹_jm + (ζ − 2η/3) C⁻¹_nm C⁻¹_ji`, and
/// `det C_lag`.
#[inline(always)]
fn viscous_derivative_lanes<S: Simd>(c_lag: &LaneMat3<S>, eta: f64, zeta: f64) -> (LaneMat9<S>, Lanes<S>) {
    let simd = c_lag.at(0, 0).simd();
    let cof = c_lag.cofactor();
    let det = c_lag.det_with_cofactor(&cof);
    let ci = cof.transpose().scale(Lanes::splat(simd, 1.0) / det);
    let cc = ci.mul_tr(&ci);
    let volumetric = zeta - 2.0 * eta / 3.0;
    let zero = Lanes::splat(simd, 0.0);
    let mut w = [[zero; 9]; 9];
    for col in 0..9 {
        let (m, n) = (col % 3, col / 3);
        for row in 0..=col {
            let (i, j) = (row % 3, row / 3);
            let mut v = ci.at(n, i) * ci.at(j, m) * eta + ci.at(n, m) * ci.at(j, i) * volumetric;
            if i == m {
                v = v + cc.at(n, j) * eta;
            }
            w[row][col] = v;
            w[col][row] = v;
        }
    }
    (w, det)
}

/// The rows `b_a` of `∂C/∂x` (`stiffness::corner_rows`) in lanes.
#[inline(always)]
fn corner_rows<S: Simd>(b: &LaneMat3<S>) -> [LaneVec3<S>; 4] {
    let mut rows = [[b.at(0, 0); 3]; 4];
    for n in 0..3 {
        for r in 0..3 {
            rows[r + 1][n] = b.at(r, n);
        }
        rows[0][n] = -(rows[1][n] + rows[2][n] + rows[3][n]);
    }
    rows
}

/// The model's differential in lanes; `None` for fixed corotated, which has no lane form.
#[inline(always)]
fn differential<S: Simd>(model: &ElasticModel, c: &LaneMat3<S>, cof: &LaneMat3<S>, det: Lanes<S>) -> Option<StressDifferential<S>> {
    match model {
        ElasticModel::LiesenfeldStolfi(m) => Some(m.stress_differential_lanes(c, cof, det)),
        ElasticModel::StableNeoHookean(m) => Some(m.stress_differential_lanes(c, cof, det)),
        ElasticModel::NeoHookean(m) => Some(m.stress_differential_lanes(c, cof, det)),
        ElasticModel::StVenantKirchhoff(m) => Some(m.stress_differential_lanes(c, cof, det)),
        ElasticModel::FixedCorotated(_) => None,
    }
}

/// Whether `model` has a lane form ([`tet_blocks_lanes`] takes it).
pub fn has_lane_blocks(model: &ElasticModel) -> bool {
    !matches!(model, ElasticModel::FixedCorotated(_))
}

/// The corner blocks of `count ≤ S::F64_LANES` tets (`tets`, one material of elastic model
/// `model`, which [`has_lane_blocks`]) into `out`: `V0 ∂P/∂C` projected, plus the lagged
/// viscosity's term when there is one, contracted with `∂C/∂x` on both sides
/// (`stiffness::corner_blocks`). `tets` are already known not to invert where the model forbids
/// it, and their lagged geometry to be invertible.
///
/// The model is a value, not a type parameter: only its differential differs between models,
/// and one copy of the rest per instruction set keeps the build's time down.
#[inline(always)]
pub fn tet_blocks_lanes<S: Simd>(
    simd: S,
    model: &ElasticModel,
    tets: &[ForceTet],
    x: &[Vec3],
    viscosity: Option<LaggedViscosity<'_>>,
    out: &mut LaneBlocks,
) {
    let count = tets.len();
    debug_assert!(count >= 1 && count <= Lanes::<S>::COUNT);
    let c = deformation(simd, tets, x);
    let cof = c.cofactor();
    let det = c.det_with_cofactor(&cof);
    let Some(d) = differential(model, &c, &cof, det) else {
        unreachable!("{} has no lane form: the caller checks has_lane_blocks", model.name())
    };
    let mut a = stress_derivative_lanes(&c, &cof, &d);
    project_lanes(&mut a, &c, count);
    let volume = gather(simd, tets, |t| t.rest.volume);
    for row in a.iter_mut() {
        for e in row.iter_mut() {
            *e = *e * volume;
        }
    }
    if let Some(visc) = viscosity {
        let (w, det_lag) = viscous_derivative_lanes(&deformation(simd, tets, visc.x_lag), visc.eta, visc.zeta);
        let weight = volume * det_lag * visc.inv_tau;
        for (row, w_row) in a.iter_mut().zip(&w) {
            for (e, &wv) in row.iter_mut().zip(w_row) {
                *e = *e + wv * weight;
            }
        }
    }
    let rows = corner_rows(&inverse_edges(simd, tets));
    // y[b][r][j] = Σ_n A[r, 3n + j] b_b[n]: A contracted on its column side.
    let zero = Lanes::splat(simd, 0.0);
    let mut y = [[[zero; 3]; 9]; 4];
    for (yb, row_b) in y.iter_mut().zip(&rows) {
        for (r, yr) in yb.iter_mut().enumerate() {
            for (j, e) in yr.iter_mut().enumerate() {
                *e = a[r][j] * row_b[0] + a[r][3 + j] * row_b[1] + a[r][6 + j] * row_b[2];
            }
        }
    }
    // K_ab[i][j] = Σ_m b_a[m] y_b[3m + i][j]; K_ba = K_abᵀ (A is symmetric).
    for ka in 0..4 {
        for kb in ka..4 {
            let row_a = rows[ka];
            for i in 0..3 {
                for j in 0..3 {
                    let k = row_a[0] * y[kb][i][j] + row_a[1] * y[kb][3 + i][j] + row_a[2] * y[kb][6 + i][j];
                    let lanes = k.to_array();
                    out.values[9 * (4 * ka + kb) + 3 * j + i] = lanes;
                    out.values[9 * (4 * kb + ka) + 3 * i + j] = lanes;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::force::{corner_blocks, viscous_derivative};
    use crate::material::test_support::{lane_models, random_deformation, rng};
    use crate::material::Hyperelastic;
    use crate::mesh::TetRest;
    use pulp::WithSimd;
    use rand::RngExt;

    /// The blocks of `tets` by the lanes of `S`, against the per-tet assembly.
    struct Compare<'a> {
        elastic: &'a ElasticModel,
        tets: &'a [ForceTet],
        x: &'a [Vec3],
        viscosity: Option<LaggedViscosity<'a>>,
    }

    impl WithSimd for Compare<'_> {
        type Output = (f64, usize);
        fn with_simd<S: Simd>(self, simd: S) -> (f64, usize) {
            let (mut worst, mut projected) = (0.0f64, 0);
            for chunk in self.tets.chunks(Lanes::<S>::COUNT) {
                let mut out = LaneBlocks::default();
                tet_blocks_lanes(simd, self.elastic, chunk, self.x, self.viscosity, &mut out);
                for (lane, t) in chunk.iter().enumerate() {
                    let c = Mat3::from_columns(&[1, 2, 3].map(|a| self.x[t.vertices[a] as usize] - self.x[t.vertices[0] as usize]))
                        * t.rest.inverse_edges;
                    let mut raw = self.elastic.stress_derivative(&c);
                    projected += usize::from(crate::material::project_psd_isotropic(&mut raw, &c));
                    let mut a9 = self.elastic.projected_stress_derivative(&c) * t.rest.volume;
                    if let Some(v) = self.viscosity {
                        let c_lag =
                            Mat3::from_columns(&[1, 2, 3].map(|a| v.x_lag[t.vertices[a] as usize] - v.x_lag[t.vertices[0] as usize]))
                                * t.rest.inverse_edges;
                        a9 += viscous_derivative(&c_lag, t.rest.volume, v.eta, v.zeta).unwrap() * v.inv_tau;
                    }
                    let reference = corner_blocks(&t.rest, &a9);
                    let scale = (0..16).map(|k| reference[k / 4][k % 4].norm_squared()).sum::<f64>().sqrt();
                    for ka in 0..4 {
                        for kb in 0..4 {
                            worst = worst.max((out.block(lane, ka, kb) - reference[ka][kb]).norm() / scale);
                        }
                    }
                }
            }
            (worst, projected)
        }
    }

    /// Tets of random shapes over shared vertices, deformed by random gradients (some
    /// inverted where the model allows it).
    fn scene(seed: u64, allows_inversion: bool) -> (Vec<ForceTet>, Vec<Vec3>, Vec<Vec3>) {
        let mut r = rng(seed);
        let (mut tets, mut x, mut x_lag) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..23 {
            let rest: [Vec3; 4] = std::array::from_fn(|a| {
                Vec3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0)) * 0.1
                    + [Vec3::zeros(), Vec3::x(), Vec3::y(), Vec3::z()][a] * 0.5
            });
            let mut f = random_deformation(&mut r, 0.4, 1.7);
            if allows_inversion && k % 5 == 0 {
                f.column_mut(0).neg_mut();
            }
            let f_lag = random_deformation(&mut r, 0.7, 1.3);
            let base = x.len() as u32;
            x.extend(rest.iter().map(|p| f * p));
            x_lag.extend(rest.iter().map(|p| f_lag * p));
            let rest_data = TetRest::new(rest).unwrap();
            tets.push(ForceTet { vertices: [base, base + 1, base + 2, base + 3], material: 0, tet: k, rest: rest_data });
        }
        (tets, x, x_lag)
    }

    fn check(elastic: ElasticModel, seed: u64) {
        let (tets, x, x_lag) = scene(seed, elastic.allows_inversion());
        let visc = LaggedViscosity { x_lag: &x_lag, eta: 3e3, zeta: 1e4, inv_tau: 200.0 };
        for viscosity in [None, Some(visc)] {
            for arch in [pulp::Arch::Scalar, pulp::Arch::new()] {
                let (worst, projected) = arch.dispatch(Compare { elastic: &elastic, tets: &tets, x: &x, viscosity });
                // Each entry is a sum of O(10²) products of O(1) factors: a few hundred ulps of
                // the blocks' size at most.
                assert!(worst < 1e-13, "{}: relative difference {worst:e}", elastic.name());
                // The random deformations make some tets indefinite: the projection is exercised.
                assert!(projected > 0, "{}: no tet projected", elastic.name());
            }
        }
    }

    #[test]
    fn lane_blocks_equal_the_per_tet_blocks_to_rounding() {
        for (seed, model) in (71..).zip(lane_models()) {
            assert!(has_lane_blocks(&model));
            check(model, seed);
        }
    }
}
