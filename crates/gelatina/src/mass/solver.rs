//! Solving `M_ff a_f = F_f` for the free (unpinned) vertices.
//!
//! Small and medium meshes: the free block of the scalar matrix is factorized once with faer's
//! sparse Cholesky (AMD ordering, simplicial); each solve substitutes the three coordinates
//! together ([`CholeskyFactor`]).
//!
//! Large meshes: Chebyshev iteration preconditioned by the lumped mass D. Per tet,
//! `D_T⁻¹ M_T = (I + 11ᵀ)/5` has eigenvalues 1/5 and 1, so `D/5 ≤ M ≤ D` for the assembled
//! matrix and for any principal block of it: the eigenvalues of `D⁻¹M_ff` lie in [1/5, 1] on every
//! mesh. Chebyshev on that known interval needs no inner products to run, and at most a fixed
//! iteration count for a given accuracy; it starts from the previous solution (a stage's
//! accelerations are close to the last stage's), and stops as soon as the residual shows the
//! solution accurate: `‖r‖_{D⁻¹} ≤ tol/√5 ‖F‖_{D⁻¹}` bounds the relative error in the energy norm
//! by `tol` (`‖e‖²_M = ‖r‖²_{M⁻¹} ≤ 5‖r‖²_{D⁻¹}`, `‖x‖²_M = ‖F‖²_{M⁻¹} ≥ ‖F‖²_{D⁻¹}`). The residual's
//! norm is taken every few iterations (summed per fixed block of rows, then in order, so that it
//! does not depend on the thread count; fusing it, or the product, into the update pass was
//! slower, measured in docs/benchmarks.md). Direct fill grows like n^(4/3) in 3D, the iteration's cost like n.
//!
//! Scratch lives in [`MassSolveWorkspace`], so a solve allocates nothing.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholeskyRaw, SymmetricOrdering};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Par, Side};
use rayon::prelude::*;

use super::cholesky_factor::CholeskyFactor;
use super::{MassKind, MassMatrix};
use crate::error::{GelatinaError, Result};
use crate::Vec3;

/// The factorized mass of the free vertices.
#[derive(Debug)]
pub struct MassSolver {
    /// Global index of each free vertex, in the order of the factorized block.
    pub free_vertices: Vec<usize>,
    method: Method,
}

/// Above this many free vertices the consistent mass is solved by Chebyshev iteration instead of
/// a Cholesky factorization (measured crossover on the reference machine, about 7,000 free vertices
/// on two threads and 8,500 on one: docs/benchmarks.md, "The mass solve of small meshes").
pub const CHOLESKY_MAX_FREE_VERTICES: usize = 8_000;
/// Relative accuracy of the Chebyshev solve: the error bound 2ρᵏ of k iterations falls below it.
pub const CHEBYSHEV_TOLERANCE: f64 = 1e-12;
/// Spectrum of the lumped-preconditioned consistent mass of linear tets.
const CHEBYSHEV_SPECTRUM: (f64, f64) = (0.2, 1.0);
/// Rows per parallel task of the Chebyshev products (and per partial sum of the residual's norm).
const ROWS_PER_TASK: usize = 1024;
/// Iterations between two tests of the Chebyshev residual (a test is one pass over the residual,
/// a quarter of an iteration's traffic).
const CHEBYSHEV_TEST_EVERY: usize = 4;

/// How the free mass block is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MassSolveMethod {
    /// Cholesky up to [`CHOLESKY_MAX_FREE_VERTICES`] free vertices, Chebyshev above.
    #[default]
    Auto,
    /// Sparse Cholesky, factorized once.
    Cholesky,
    /// Lumped-preconditioned Chebyshev iteration.
    Chebyshev,
}

#[derive(Debug)]
enum Method {
    Cholesky(CholeskyFactor),
    Chebyshev { block: FreeBlock, iterations: usize },
    Lumped { inverse_mass: Vec<f64> },
}

/// The free block of the scalar mass matrix in CSR, with the inverse of its lumped diagonal.
#[derive(Debug)]
struct FreeBlock {
    row_start: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
    inverse_lumped: Vec<f64>,
}

impl FreeBlock {
    /// `out = M_ff x`, rows in parallel.
    fn mul(&self, x: &[Vec3], out: &mut [Vec3]) {
        out.par_chunks_mut(ROWS_PER_TASK).enumerate().for_each(|(task, rows)| {
            for (k, o) in rows.iter_mut().enumerate() {
                let i = task * ROWS_PER_TASK + k;
                let range = self.row_start[i]..self.row_start[i + 1];
                *o = self.col[range.clone()].iter().zip(&self.val[range]).map(|(&j, &m)| x[j as usize] * m).sum();
            }
        });
    }
}

/// Scratch for [`MassSolver::solve`]: one per integrator.
pub struct MassSolveWorkspace {
    /// Cholesky: the right-hand side in the factor's order, (free_count, 3).
    rhs: Vec<Vec3>,
    /// Chebyshev: solution (kept between solves as the next starting guess), residual, update
    /// and product, each (free_count, 3).
    chebyshev: [Vec<Vec3>; 4],
    /// Chebyshev: each task's part of the residual's squared norm.
    partial: Vec<f64>,
    /// Chebyshev: iterations of the last solve.
    pub last_iterations: usize,
    /// Chebyshev: iterations of all solves.
    pub total_iterations: u64,
}

impl MassSolver {
    /// Prepares the solve of the block of `mass` over the vertices with `pinned[i] == false`.
    pub fn new(mass: &MassMatrix, pinned: &[bool], method: MassSolveMethod) -> Result<MassSolver> {
        let n = mass.vertex_count();
        let free_vertices: Vec<usize> = (0..n).filter(|&i| !pinned[i]).collect();
        let method = match (mass.kind, method) {
            (MassKind::Lumped, _) => Method::Lumped { inverse_mass: free_vertices.iter().map(|&i| 1.0 / mass.lumped[i]).collect() },
            (MassKind::Consistent, MassSolveMethod::Cholesky) => Self::factorize(mass, &free_vertices)?,
            (MassKind::Consistent, MassSolveMethod::Auto) if free_vertices.len() <= CHOLESKY_MAX_FREE_VERTICES => {
                Self::factorize(mass, &free_vertices)?
            }
            (MassKind::Consistent, _) => Self::chebyshev(mass, &free_vertices),
        };
        Ok(MassSolver { free_vertices, method })
    }

    fn chebyshev(mass: &MassMatrix, free_vertices: &[usize]) -> Method {
        let mut local = vec![u32::MAX; mass.vertex_count()];
        for (k, &i) in free_vertices.iter().enumerate() {
            local[i] = k as u32;
        }
        let mut row_start = Vec::with_capacity(free_vertices.len() + 1);
        let (mut col, mut val) = (Vec::new(), Vec::new());
        row_start.push(0);
        for &i in free_vertices {
            let range = mass.row_start[i]..mass.row_start[i + 1];
            for (&j, &v) in mass.col[range.clone()].iter().zip(&mass.val[range]) {
                if local[j] != u32::MAX {
                    col.push(local[j]);
                    val.push(v);
                }
            }
            row_start.push(col.len());
        }
        let inverse_lumped = free_vertices.iter().map(|&i| 1.0 / mass.lumped[i]).collect();
        // Error after k steps ≤ 2ρᵏ with ρ = (√κ − 1)/(√κ + 1), κ = λmax/λmin.
        let kappa = CHEBYSHEV_SPECTRUM.1 / CHEBYSHEV_SPECTRUM.0;
        let rho = (kappa.sqrt() - 1.0) / (kappa.sqrt() + 1.0);
        let iterations = ((2.0 / CHEBYSHEV_TOLERANCE).ln() / (1.0 / rho).ln()).ceil() as usize;
        Method::Chebyshev { block: FreeBlock { row_start, col, val, inverse_lumped }, iterations }
    }

    /// Whether the solve runs on rayon's thread pool.
    pub fn is_parallel(&self) -> bool {
        matches!(self.method, Method::Chebyshev { .. })
    }

    /// Which method solves the mass: "cholesky", "chebyshev" or "lumped".
    pub fn method_name(&self) -> &'static str {
        match self.method {
            Method::Cholesky(_) => "cholesky",
            Method::Chebyshev { .. } => "chebyshev",
            Method::Lumped { .. } => "lumped",
        }
    }

    fn factorize(mass: &MassMatrix, free_vertices: &[usize]) -> Result<Method> {
        let n = mass.vertex_count();
        let mut local = vec![usize::MAX; n];
        for (k, &i) in free_vertices.iter().enumerate() {
            local[i] = k;
        }
        // Lower triangle of the free block, column by column (the matrix is symmetric, so the CSR
        // rows of the upper part are the CSC columns of the lower part).
        let nf = free_vertices.len();
        let mut col_ptr = Vec::with_capacity(nf + 1);
        let mut row_idx = Vec::new();
        let mut values = Vec::new();
        col_ptr.push(0usize);
        for &i in free_vertices {
            let range = mass.row_start[i]..mass.row_start[i + 1];
            for (&j, &v) in mass.col[range.clone()].iter().zip(&mass.val[range]) {
                if j >= i && local[j] != usize::MAX {
                    row_idx.push(local[j]);
                    values.push(v);
                }
            }
            col_ptr.push(row_idx.len());
        }
        let symbolic_a = SymbolicSparseColMatRef::new_checked(nf, nf, &col_ptr, None, &row_idx);
        // Simplicial: the solve walks the factor's columns itself (`CholeskyFactor`).
        let params =
            CholeskySymbolicParams { supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL, ..Default::default() };
        let symbolic = factorize_symbolic_cholesky(symbolic_a, Side::Lower, SymmetricOrdering::Amd, params)
            .map_err(|e| GelatinaError::Factorization(format!("{e:?}")))?;
        let mut l_values = vec![0.0; symbolic.len_val()];
        let par = Par::Seq;
        let mut mem = MemBuffer::new(symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()));
        let a = SparseColMatRef::new(symbolic_a, &values);
        symbolic
            .factorize_numeric_llt(
                &mut l_values,
                a,
                Side::Lower,
                LltRegularization::default(),
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| GelatinaError::Factorization(format!("{e:?} (is every tet's mass positive?)")))?;
        let SymbolicCholeskyRaw::Simplicial(simplicial) = symbolic.raw() else {
            unreachable!("the factorization was asked to be simplicial");
        };
        let perm_fwd = symbolic.perm().map(|p| p.arrays().0);
        Ok(Method::Cholesky(CholeskyFactor::new(simplicial, &l_values, perm_fwd, free_vertices)))
    }

    /// Number of stored entries of the Cholesky factor (0 for lumped mass).
    pub fn factor_nnz(&self) -> usize {
        match &self.method {
            Method::Cholesky(factor) => factor.nnz(),
            Method::Lumped { .. } | Method::Chebyshev { .. } => 0,
        }
    }

    /// Scratch sized for this solver.
    pub fn workspace(&self) -> MassSolveWorkspace {
        let nf = self.free_vertices.len();
        let vectors = if matches!(self.method, Method::Chebyshev { .. }) { nf } else { 0 };
        let rhs = if matches!(self.method, Method::Cholesky(_)) { nf } else { 0 };
        MassSolveWorkspace {
            rhs: vec![Vec3::zeros(); rhs],
            chebyshev: std::array::from_fn(|_| vec![Vec3::zeros(); vectors]),
            partial: vec![0.0; vectors.div_ceil(ROWS_PER_TASK)],
            last_iterations: 0,
            total_iterations: 0,
        }
    }

    /// Solves `M_ff a_f = F_f`; writes `a` for free vertices and zero for pinned ones.
    /// `force`, `accel`: shape (vertex_count, 3).
    pub fn solve(&self, force: &[Vec3], accel: &mut [Vec3], ws: &mut MassSolveWorkspace) {
        accel.iter_mut().for_each(|a| *a = Vec3::zeros());
        match &self.method {
            Method::Lumped { inverse_mass } => {
                for (&i, &w) in self.free_vertices.iter().zip(inverse_mass) {
                    accel[i] = force[i] * w;
                }
            }
            Method::Chebyshev { block, iterations } => {
                let [x, r, d, next] = &mut ws.chebyshev;
                ws.last_iterations = chebyshev_solve(block, *iterations, &self.free_vertices, force, [x, r, d, next], &mut ws.partial);
                ws.total_iterations += ws.last_iterations as u64;
                for (k, &i) in self.free_vertices.iter().enumerate() {
                    accel[i] = x[k];
                }
            }
            Method::Cholesky(factor) => factor.solve(force, accel, &mut ws.rhs),
        }
    }
}

/// Chebyshev iteration for `M_ff x = F_f` preconditioned by the lumped diagonal (Saad,
/// "Iterative Methods for Sparse Linear Systems", Alg. 12.1), starting from the `x` given, for at
/// most `iterations` and until the residual test of the module's docs passes; returns the
/// iterations run. `scratch` is (x, r, d, M d); `partial` one sum per task.
fn chebyshev_solve(
    m: &FreeBlock,
    iterations: usize,
    free: &[usize],
    force: &[Vec3],
    scratch: [&mut Vec<Vec3>; 4],
    partial: &mut [f64],
) -> usize {
    let [x, r, d, next] = scratch;
    let (lo, hi) = CHEBYSHEV_SPECTRUM;
    let (theta, delta) = ((hi + lo) / 2.0, (hi - lo) / 2.0);
    let sigma = theta / delta;
    // r = F − M x, d = D⁻¹ r / θ.
    m.mul(x, next);
    let mut rhs_norm = 0.0;
    for k in 0..free.len() {
        let f = force[free[k]];
        r[k] = f - next[k];
        d[k] = r[k] * (m.inverse_lumped[k] / theta);
        rhs_norm += f.norm_squared() * m.inverse_lumped[k];
    }
    let target = CHEBYSHEV_TOLERANCE * CHEBYSHEV_TOLERANCE / 5.0 * rhs_norm;
    if residual_norm(r, &m.inverse_lumped, partial) <= target {
        return 0;
    }
    let mut rho = 1.0 / sigma;
    let ad = next;
    for done in 1..=iterations {
        m.mul(d, ad);
        let rho_next = 1.0 / (2.0 * sigma - rho);
        let (keep, step) = (rho_next * rho, 2.0 * rho_next / delta);
        x.par_iter_mut()
            .zip(r.par_iter_mut())
            .zip(d.par_iter_mut())
            .zip(ad.par_iter())
            .zip(m.inverse_lumped.par_iter())
            .with_min_len(ROWS_PER_TASK)
            .for_each(|((((xk, rk), dk), adk), w)| {
                *xk += *dk;
                *rk -= adk;
                *dk = *dk * keep + *rk * (w * step);
            });
        rho = rho_next;
        if done % CHEBYSHEV_TEST_EVERY == 0 && residual_norm(r, &m.inverse_lumped, partial) <= target {
            return done;
        }
    }
    iterations
}

/// `Σ w_i |r_i|²`, summed per task of `ROWS_PER_TASK` rows into `partial`, then in order (the
/// same bits on any number of threads).
fn residual_norm(r: &[Vec3], w: &[f64], partial: &mut [f64]) -> f64 {
    r.par_chunks(ROWS_PER_TASK).zip(w.par_chunks(ROWS_PER_TASK)).zip(partial.par_iter_mut()).for_each(|((rs, ws), sum)| {
        *sum = rs.iter().zip(ws).map(|(rk, w)| rk.norm_squared() * w).sum();
    });
    partial.iter().sum()
}

/// The Chebyshev solution, each solve's starting guess (the rest is scratch).
impl crate::checkpoint::Persist for MassSolveWorkspace {
    fn persist(&mut self, ar: &mut crate::checkpoint::Archive<'_>) -> Result<()> {
        ar.fixed(&mut self.chebyshev[0])
    }
}
