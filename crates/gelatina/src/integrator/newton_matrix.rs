//! Newton's matrix of an implicit step (docs/physics.md §8.4): symmetric, over the free vertices'
//! coordinates, with the sparsity of the vertex graph in 3×3 blocks, which never changes.
//!
//! It is stored whole (both triangles) in compressed columns, so the three columns of a vertex
//! have the same rows and a 3×3 block is found from one offset; the lower triangle is copied out
//! for faer's sparse Cholesky, whose symbolic factorization (AMD ordering) is computed once and
//! reused for every numeric factorization. Above [`CHOLESKY_MAX_FREE_VERTICES`] (or when asked)
//! the system is solved instead by conjugate gradients preconditioned by the inverse 3×3
//! diagonal blocks, started from zero. Every buffer is allocated here, none per solve.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use rayon::prelude::*;

use crate::error::{GelatinaError, Result};
use crate::{Mat3, Vec3};

/// Up to this many free vertices `auto` factorizes Newton's matrix; above, it runs PCG
/// (measured crossover: docs/benchmarks.md, "Newton's linear solve").
pub const CHOLESKY_MAX_FREE_VERTICES: usize = 60_000;
/// PCG stops when the preconditioned residual falls below this fraction of the right-hand
/// side's: Newton tolerates an inexact direction, and its own test decides convergence.
pub const PCG_RELATIVE_TOLERANCE: f64 = 1e-8;
/// PCG gives up after this many iterations per unknown's square root (a well-conditioned
/// system needs far fewer).
const PCG_ITERATIONS_PER_SQRT_DOF: f64 = 20.0;
/// Columns per parallel task of the matrix–vector product.
const COLUMNS_PER_TASK: usize = 2048;

/// How Newton's linear system is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LinearSolverKind {
    /// Cholesky up to [`CHOLESKY_MAX_FREE_VERTICES`] free vertices, PCG above.
    #[default]
    Auto,
    /// Sparse Cholesky (symbolic factorization once, numeric per Newton iteration).
    Cholesky,
    /// Conjugate gradients with the inverse 3×3 diagonal blocks as preconditioner.
    Pcg,
}

/// The entries of a [`NewtonMatrix`], to add 3×3 blocks into.
pub struct Blocks<'a> {
    col_ptr: &'a [usize],
    values: &'a mut [f64],
}

impl Blocks<'_> {
    /// Adds `block` at block (r, c) given by its [`NewtonMatrix::block_offset`].
    #[inline]
    pub fn add_block(&mut self, c: u32, offset: u32, block: &Mat3) {
        for j in 0..3 {
            let start = self.col_ptr[3 * c as usize + j] + offset as usize;
            for i in 0..3 {
                self.values[start + i] += block[(i, j)];
            }
        }
    }

    /// A copyable handle for threads that add disjoint blocks.
    pub fn shared(&mut self) -> SharedBlocks<'_> {
        SharedBlocks { col_ptr: self.col_ptr, values: self.values.as_mut_ptr(), _values: std::marker::PhantomData }
    }
}

/// [`Blocks`] shared between threads that never add to the same block at once.
#[derive(Clone, Copy)]
pub struct SharedBlocks<'a> {
    col_ptr: &'a [usize],
    values: *mut f64,
    _values: std::marker::PhantomData<&'a mut [f64]>,
}

impl SharedBlocks<'_> {
    /// Adds `block` at block (r, c), as [`Blocks::add_block`].
    ///
    /// # Safety
    /// No other thread may add to the same block while this one does.
    #[inline]
    pub unsafe fn add_block(&self, c: u32, offset: u32, block: &Mat3) {
        for j in 0..3 {
            let start = self.col_ptr[3 * c as usize + j] + offset as usize;
            for i in 0..3 {
                // SAFETY: the caller's promise; start + i is an entry of the matrix.
                unsafe { *self.values.add(start + i) += block[(i, j)] };
            }
        }
    }
}

/// The numeric side of the Cholesky path.
struct Cholesky {
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    lower_col_ptr: Vec<usize>,
    lower_row_idx: Vec<usize>,
    /// For each entry of the lower triangle, its index in the full matrix's values.
    lower_from_full: Vec<u32>,
    lower_values: Vec<f64>,
    factor_stack: MemBuffer,
    solve_stack: MemBuffer,
    factorized: bool,
}

/// The scratch of the PCG path.
struct Pcg {
    inverse_diagonal: Vec<Mat3>,
    /// Residual, preconditioned residual, product, direction.
    vectors: [Vec<f64>; 4],
    max_iterations: usize,
}

enum Solver {
    Cholesky(Box<Cholesky>),
    Pcg(Pcg),
}

/// Newton's matrix over `3 · free_vertex_count` unknowns (vertex k's coordinates at 3k..3k+3).
pub struct NewtonMatrix {
    /// Free index of every vertex of the model, or `u32::MAX` for an eliminated one.
    pub free_index: Vec<u32>,
    /// Model index of every free vertex.
    pub free_vertices: Vec<usize>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Entries, column by column: the same layout as `row_idx`.
    pub values: Vec<f64>,
    solver: Solver,
    /// Iterations of the last PCG solve (0 on the Cholesky path).
    pub last_iterations: usize,
    /// The free vertices coupled to each free vertex (sorted, itself included): the pattern.
    rows: Vec<Vec<u32>>,
    /// Counts the pattern's changes ([`NewtonMatrix::extend`]): offsets found by
    /// [`NewtonMatrix::block_offset`] hold while it stays the same.
    pub generation: u64,
    /// Times the pattern grew, and the seconds its re-analysis took.
    pub extensions: u64,
    /// See `extensions`.
    pub extension_seconds: f64,
}

impl NewtonMatrix {
    /// The matrix whose block (r, c) is structurally non-zero where vertices r and c share a
    /// tet (and on the diagonal): `neighbours[i]` lists the model vertices coupled to vertex i
    /// (any order, repeats allowed); eliminated vertices (`eliminated[i]`) have no unknowns.
    pub fn new(neighbours: &[Vec<u32>], eliminated: &[bool], kind: LinearSolverKind) -> Result<NewtonMatrix> {
        let free_vertices: Vec<usize> = (0..eliminated.len()).filter(|&i| !eliminated[i]).collect();
        let mut free_index = vec![u32::MAX; eliminated.len()];
        for (k, &i) in free_vertices.iter().enumerate() {
            free_index[i] = k as u32;
        }
        let nf = free_vertices.len();
        let rows: Vec<Vec<u32>> = free_vertices
            .iter()
            .map(|&i| {
                let mut rows: Vec<u32> = neighbours[i].iter().map(|&j| free_index[j as usize]).filter(|&k| k != u32::MAX).collect();
                rows.push(free_index[i]);
                rows.sort_unstable();
                rows.dedup();
                rows
            })
            .collect();
        let (col_ptr, row_idx) = Self::compress(&rows);
        let values = vec![0.0; row_idx.len()];
        let use_cholesky = match kind {
            LinearSolverKind::Cholesky => true,
            LinearSolverKind::Pcg => false,
            LinearSolverKind::Auto => nf <= CHOLESKY_MAX_FREE_VERTICES,
        };
        let solver = if use_cholesky { Solver::Cholesky(Box::new(Self::analyse(&col_ptr, &row_idx)?)) } else { Self::pcg(nf) };
        Ok(NewtonMatrix {
            free_index,
            free_vertices,
            col_ptr,
            row_idx,
            values,
            solver,
            last_iterations: 0,
            rows,
            generation: 0,
            extensions: 0,
            extension_seconds: 0.0,
        })
    }

    /// The compressed columns of the block pattern `rows` (three columns per vertex).
    fn compress(rows: &[Vec<u32>]) -> (Vec<usize>, Vec<usize>) {
        let mut col_ptr = Vec::with_capacity(3 * rows.len() + 1);
        let mut row_idx = Vec::with_capacity(9 * rows.iter().map(Vec::len).sum::<usize>());
        col_ptr.push(0);
        for r in rows {
            for _ in 0..3 {
                for &k in r {
                    row_idx.extend((0..3).map(|d| 3 * k as usize + d));
                }
                col_ptr.push(row_idx.len());
            }
        }
        (col_ptr, row_idx)
    }

    /// Grows the pattern to hold the blocks coupling each pair of model vertices in
    /// `couplings` (eliminated ones ignored), keeping every block it had; returns whether it
    /// changed. A change clears the entries, re-analyses the Cholesky factor's structure and
    /// moves `generation` on (earlier offsets are void). Contacts between surfaces call this
    /// with the vertices they couple: the pattern grows with the contacts a run meets.
    pub fn extend(&mut self, couplings: impl Iterator<Item = (usize, usize)>) -> Result<bool> {
        let mut grew = false;
        for (a, b) in couplings {
            let (fa, fb) = (self.free_index[a], self.free_index[b]);
            if fa == u32::MAX || fb == u32::MAX || fa == fb {
                continue;
            }
            for (r, c) in [(fa, fb), (fb, fa)] {
                let row = &mut self.rows[c as usize];
                if let Err(at) = row.binary_search(&r) {
                    row.insert(at, r);
                    grew = true;
                }
            }
        }
        if !grew {
            return Ok(false);
        }
        let start = std::time::Instant::now();
        (self.col_ptr, self.row_idx) = Self::compress(&self.rows);
        self.values = vec![0.0; self.row_idx.len()];
        if let Solver::Cholesky(_) = self.solver {
            self.solver = Solver::Cholesky(Box::new(Self::analyse(&self.col_ptr, &self.row_idx)?));
        }
        self.generation += 1;
        self.extensions += 1;
        self.extension_seconds += start.elapsed().as_secs_f64();
        Ok(true)
    }

    fn pcg(nf: usize) -> Solver {
        let max_iterations = (PCG_ITERATIONS_PER_SQRT_DOF * ((3 * nf) as f64).sqrt()).ceil() as usize + 10;
        Solver::Pcg(Pcg { inverse_diagonal: vec![Mat3::zeros(); nf], vectors: std::array::from_fn(|_| vec![0.0; 3 * nf]), max_iterations })
    }

    fn analyse(col_ptr: &[usize], row_idx: &[usize]) -> Result<Cholesky> {
        let n = col_ptr.len() - 1;
        let mut lower_col_ptr = Vec::with_capacity(n + 1);
        let (mut lower_row_idx, mut lower_from_full) = (Vec::new(), Vec::new());
        lower_col_ptr.push(0);
        for c in 0..n {
            for (e, &r) in row_idx.iter().enumerate().take(col_ptr[c + 1]).skip(col_ptr[c]) {
                if r >= c {
                    lower_row_idx.push(r);
                    lower_from_full.push(e as u32);
                }
            }
            lower_col_ptr.push(lower_row_idx.len());
        }
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &lower_col_ptr, None, &lower_row_idx);
        let symbolic = factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, Default::default())
            .map_err(|e| GelatinaError::Factorization(format!("Newton's matrix: {e:?}")))?;
        // Sequential: on the reference machine's two threads faer's parallel factorization of the
        // bunny's matrix (14k unknowns) ran slower than one thread (docs/benchmarks.md).
        let factor_stack = MemBuffer::new(symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()));
        let solve_stack = MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq));
        Ok(Cholesky {
            l_values: vec![0.0; symbolic.len_val()],
            symbolic,
            lower_values: vec![0.0; lower_row_idx.len()],
            lower_col_ptr,
            lower_row_idx,
            lower_from_full,
            factor_stack,
            solve_stack,
            factorized: false,
        })
    }

    /// Number of unknowns.
    pub fn dim(&self) -> usize {
        3 * self.free_vertices.len()
    }

    /// Stored entries of the Cholesky factor (0 on the PCG path).
    pub fn factor_nnz(&self) -> usize {
        match &self.solver {
            Solver::Cholesky(c) => c.l_values.len(),
            Solver::Pcg(_) => 0,
        }
    }

    /// "cholesky" or "pcg".
    pub fn solver_name(&self) -> &'static str {
        match self.solver {
            Solver::Cholesky(_) => "cholesky",
            Solver::Pcg(_) => "pcg",
        }
    }

    /// Offset of block (free vertex `r`, free vertex `c`) within its columns, for
    /// [`NewtonMatrix::add_block`]; None where the pattern has no such block.
    pub fn block_offset(&self, r: u32, c: u32) -> Option<u32> {
        let (start, end) = (self.col_ptr[3 * c as usize], self.col_ptr[3 * c as usize + 1]);
        let rows = &self.row_idx[start..end];
        rows.binary_search(&(3 * r as usize)).ok().map(|k| k as u32)
    }

    /// Sets every entry to zero (before an assembly).
    pub fn clear(&mut self) {
        self.values.iter_mut().for_each(|v| *v = 0.0);
        if let Solver::Cholesky(c) = &mut self.solver {
            c.factorized = false;
        }
    }

    /// Adds `block` at block (r, c) given by its [`NewtonMatrix::block_offset`].
    #[inline]
    pub fn add_block(&mut self, c: u32, offset: u32, block: &Mat3) {
        self.split().1.add_block(c, offset, block);
    }

    /// The free index of every vertex, and the entries to add blocks into, borrowed apart.
    pub fn split(&mut self) -> (&[u32], Blocks<'_>) {
        (&self.free_index, Blocks { col_ptr: &self.col_ptr, values: &mut self.values })
    }

    /// Adds `s` to the diagonal entries of free vertex `k`.
    #[inline]
    pub fn add_diagonal(&mut self, k: u32, s: Vec3) {
        let offset = self.block_offset(k, k).expect("the pattern holds every diagonal block");
        self.add_block(k, offset, &Mat3::from_diagonal(&s));
    }

    /// `out = A x` (both of length [`NewtonMatrix::dim`]).
    pub fn mul(&self, x: &[f64], out: &mut [f64]) {
        spmv(&self.col_ptr, &self.row_idx, &self.values, x, out);
    }

    /// Prepares solves with the current entries: the numeric Cholesky factorization, or the
    /// preconditioner. Fails when the matrix is not positive definite.
    pub fn factorize(&mut self) -> Result<()> {
        match &mut self.solver {
            Solver::Cholesky(c) => {
                for (l, &e) in c.lower_values.iter_mut().zip(&c.lower_from_full) {
                    *l = self.values[e as usize];
                }
                let n = self.col_ptr.len() - 1;
                let pattern = SymbolicSparseColMatRef::new_checked(n, n, &c.lower_col_ptr, None, &c.lower_row_idx);
                c.symbolic
                    .factorize_numeric_llt(
                        &mut c.l_values,
                        SparseColMatRef::new(pattern, &c.lower_values),
                        Side::Lower,
                        LltRegularization::default(),
                        Par::Seq,
                        MemStack::new(&mut c.factor_stack),
                        Default::default(),
                    )
                    .map_err(|e| GelatinaError::Factorization(format!("Newton's matrix is not positive definite: {e:?}")))?;
                c.factorized = true;
            }
            Solver::Pcg(p) => {
                for k in 0..self.free_vertices.len() {
                    let offset = {
                        let (start, end) = (self.col_ptr[3 * k], self.col_ptr[3 * k + 1]);
                        self.row_idx[start..end].binary_search(&(3 * k)).expect("diagonal block")
                    };
                    let block = Mat3::from_fn(|i, j| self.values[self.col_ptr[3 * k + j] + offset + i]);
                    p.inverse_diagonal[k] = block.try_inverse().ok_or_else(|| {
                        GelatinaError::Factorization(format!("Newton's matrix has a singular diagonal block at free vertex {k}"))
                    })?;
                }
            }
        }
        Ok(())
    }

    /// Solves `A x = rhs` with the factorization of the last [`NewtonMatrix::factorize`]
    /// (`rhs` is overwritten by the solution). Fails when PCG does not converge.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<()> {
        self.last_iterations = 0;
        match &mut self.solver {
            Solver::Cholesky(c) => {
                debug_assert!(c.factorized, "solve before factorize");
                let n = rhs.len();
                let b = MatMut::from_column_major_slice_mut(rhs, n, 1);
                LltRef::new(&c.symbolic, &c.l_values).solve_in_place_with_conj(Conj::No, b, Par::Seq, MemStack::new(&mut c.solve_stack));
                Ok(())
            }
            Solver::Pcg(_) => self.pcg_solve(rhs),
        }
    }

    fn pcg_solve(&mut self, b: &mut [f64]) -> Result<()> {
        let Solver::Pcg(p) = &mut self.solver else { unreachable!("pcg_solve runs on the PCG path") };
        let [r, z, q, d] = &mut p.vectors;
        let precondition = |inv: &[Mat3], r: &[f64], z: &mut [f64]| {
            for (k, m) in inv.iter().enumerate() {
                let v = m * Vec3::new(r[3 * k], r[3 * k + 1], r[3 * k + 2]);
                z[3 * k..3 * k + 3].copy_from_slice(v.as_slice());
            }
        };
        let dot = |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(a, b)| a * b).sum() };
        // x = 0, r = b; x is built in b's place.
        r.copy_from_slice(b);
        b.iter_mut().for_each(|x| *x = 0.0);
        let x = b;
        precondition(&p.inverse_diagonal, r, z);
        d.copy_from_slice(z);
        let mut rz = dot(r, z);
        if rz == 0.0 {
            return Ok(());
        }
        let target = rz * PCG_RELATIVE_TOLERANCE * PCG_RELATIVE_TOLERANCE;
        for it in 0..p.max_iterations {
            spmv(&self.col_ptr, &self.row_idx, &self.values, d, q);
            let dq = dot(d, q);
            if dq.is_nan() || dq <= 0.0 {
                return Err(GelatinaError::Factorization("Newton's matrix is not positive definite (PCG)".into()));
            }
            let alpha = rz / dq;
            for k in 0..x.len() {
                x[k] += alpha * d[k];
                r[k] -= alpha * q[k];
            }
            precondition(&p.inverse_diagonal, r, z);
            let rz_next = dot(r, z);
            if rz_next <= target {
                self.last_iterations = it + 1;
                return Ok(());
            }
            let beta = rz_next / rz;
            rz = rz_next;
            for k in 0..d.len() {
                d[k] = z[k] + beta * d[k];
            }
        }
        self.last_iterations = p.max_iterations;
        Err(GelatinaError::Factorization(format!("PCG did not converge in {} iterations", p.max_iterations)))
    }
}

/// `out = A x` for the symmetric matrix stored whole in compressed columns: column c's entries
/// are row c's, so each output is a gather over one column.
fn spmv(col_ptr: &[usize], row_idx: &[usize], values: &[f64], x: &[f64], out: &mut [f64]) {
    out.par_iter_mut().with_min_len(COLUMNS_PER_TASK).enumerate().for_each(|(c, o)| {
        *o = (col_ptr[c]..col_ptr[c + 1]).map(|e| values[e] * x[row_idx[e]]).sum();
    });
}

/// The pattern (it grows with the contacts a run meets), the entries and what the solver made
/// of them. A Cholesky factor is not saved: on load it is computed again from the entries it
/// was made from (the same entries give the same factor), and the pattern's analysis from the
/// pattern; PCG's preconditioner is saved as it is.
impl crate::checkpoint::Persist for NewtonMatrix {
    fn persist(&mut self, ar: &mut crate::checkpoint::Archive<'_>) -> Result<()> {
        let mut rows = if ar.is_loading() { Vec::new() } else { self.rows.clone() };
        ar.item(&mut rows)?;
        if ar.is_loading() && rows != self.rows {
            if rows.len() != self.rows.len() {
                return Err(GelatinaError::Checkpoint("the checkpoint's Newton matrix is of another model".into()));
            }
            self.rows = rows;
            (self.col_ptr, self.row_idx) = Self::compress(&self.rows);
            self.values = vec![0.0; self.row_idx.len()];
            if let Solver::Cholesky(_) = self.solver {
                self.solver = Solver::Cholesky(Box::new(Self::analyse(&self.col_ptr, &self.row_idx)?));
            }
        }
        ar.item(&mut self.generation)?;
        ar.item(&mut self.extensions)?;
        ar.fixed(&mut self.values)?;
        ar.item(&mut self.last_iterations)?;
        match &mut self.solver {
            Solver::Cholesky(c) => {
                let mut factorized = c.factorized;
                ar.item(&mut factorized)?;
                if ar.is_loading() && factorized {
                    self.factorize()?;
                }
            }
            Solver::Pcg(p) => ar.fixed(&mut p.inverse_diagonal)?,
        }
        Ok(())
    }
}
