//! The Cholesky factor of the free mass block, walked by the solve of every integrator stage.
//!
//! faer computes the factor once (AMD ordering, forced simplicial: a column of L is a list of
//! rows, the diagonal first); the solve is ours because the right-hand side is always the three
//! coordinates of one force field: each entry of L is read once per substitution and applied to
//! a vertex's three components together, and the fill-reducing order and the free vertices'
//! places are one index list, so forces are read and accelerations written in place. faer's
//! general solve took each column of a 3-column right-hand side in turn, with the permutation
//! and the copies as separate passes: on the benchmark torus it cost as much as the force loop
//! (docs/benchmarks.md, "The mass solve").

use faer::sparse::linalg::cholesky::simplicial::SymbolicSimplicialCholesky;

use crate::Vec3;

/// Partial sums of a column's products in the backward substitution (four: an addition's
/// latency over the throughput of the loads and products of one entry).
const SUM_LANES: usize = 4;

/// The lower-triangular factor L of `P M_ff Pᵀ = L Lᵀ`, in compressed columns.
#[derive(Debug, Clone)]
pub struct CholeskyFactor {
    /// The model vertex of each row of the factor (a free vertex, in the fill-reducing order).
    vertex: Vec<u32>,
    /// One over each diagonal entry of L [1/√kg]: a substitution's chain of dependent columns
    /// then waits on a product, not a division.
    inverse_diagonal: Vec<f64>,
    /// Column `j` of L below its diagonal is `row[col_start[j]..col_start[j + 1]]`, `val[…]`.
    col_start: Vec<u32>,
    row: Vec<u32>,
    /// Entries of L below the diagonal [√kg].
    val: Vec<f64>,
}

impl CholeskyFactor {
    /// The factor faer computed, `symbolic` with `values`, of the free block whose row `k` is
    /// vertex `free[k]`, permuted by `perm_fwd` (row `i` of the factor is row `perm_fwd[i]` of the
    /// block; none: the identity). Indices fit in `u32` (the block has at most
    /// `CHOLESKY_MAX_FREE_VERTICES` rows and its factor far fewer than 2³² entries).
    pub fn new(symbolic: &SymbolicSimplicialCholesky<usize>, values: &[f64], perm_fwd: Option<&[usize]>, free: &[usize]) -> CholeskyFactor {
        let index = |i: usize| u32::try_from(i).expect("a mass factor's indices fit in 32 bits");
        let vertex = (0..free.len()).map(|i| index(free[perm_fwd.map_or(i, |p| p[i])])).collect();
        let (col_ptr, row_idx) = (symbolic.col_ptr(), symbolic.row_idx());
        let mut factor = CholeskyFactor { vertex, inverse_diagonal: Vec::new(), col_start: vec![0], row: Vec::new(), val: Vec::new() };
        for j in 0..free.len() {
            // faer stores each column's diagonal first.
            let (first, end) = (col_ptr[j], col_ptr[j + 1]);
            debug_assert_eq!(row_idx[first], j);
            factor.inverse_diagonal.push(1.0 / values[first]);
            factor.row.extend(row_idx[first + 1..end].iter().map(|&r| index(r)));
            factor.val.extend_from_slice(&values[first + 1..end]);
            factor.col_start.push(index(factor.row.len()));
        }
        factor
    }

    /// Stored entries of L (the diagonal included).
    pub fn nnz(&self) -> usize {
        self.val.len() + self.inverse_diagonal.len()
    }

    /// Solves `M_ff a_f = F_f`: reads the free vertices' `force`, writes their `accel` (pinned
    /// vertices' entries are left as they are). `y`: scratch of one entry per free vertex.
    pub fn solve(&self, force: &[Vec3], accel: &mut [Vec3], y: &mut [Vec3]) {
        for (yi, &v) in y.iter_mut().zip(&self.vertex) {
            *yi = force[v as usize];
        }
        let column = |j: usize| self.col_start[j] as usize..self.col_start[j + 1] as usize;
        // L z = P F, column by column: z_j is final once the columns before it are applied.
        for j in 0..y.len() {
            let range = column(j);
            let z = y[j] * self.inverse_diagonal[j];
            y[j] = z;
            for (&r, &l) in self.row[range.clone()].iter().zip(&self.val[range]) {
                y[r as usize] -= z * l;
            }
        }
        // Lᵀ x = z, from the last column: row j of Lᵀ is column j of L. The column's products
        // go into SUM_LANES partial sums taken in turn (one sum would wait on the latency of
        // each addition in turn), added in a fixed order.
        for j in (0..y.len()).rev() {
            let range = column(j);
            let (rows, vals) = (&self.row[range.clone()], &self.val[range]);
            let mut sums = [Vec3::zeros(); SUM_LANES];
            let mut chunks = rows.chunks_exact(SUM_LANES).zip(vals.chunks_exact(SUM_LANES));
            for (r, l) in &mut chunks {
                for k in 0..SUM_LANES {
                    sums[k] += y[r[k] as usize] * l[k];
                }
            }
            let tail = rows.len() - rows.len() % SUM_LANES;
            for (k, (&r, &l)) in rows[tail..].iter().zip(&vals[tail..]).enumerate() {
                sums[k] += y[r as usize] * l;
            }
            let s = (sums[0] + sums[1]) + (sums[2] + sums[3]);
            y[j] = (y[j] - s) * self.inverse_diagonal[j];
        }
        for (yi, &v) in y.iter().zip(&self.vertex) {
            accel[v as usize] = *yi;
        }
    }
}
