//! Solving `M_ff a_f = F_f` for the free (unpinned) vertices.
//!
//! The free block of the scalar matrix is factorized once with faer's sparse Cholesky (AMD
//! ordering, simplicial or supernodal as faer decides); each solve handles the three coordinates as
//! one 3-column right-hand side. Scratch lives in [`MassSolveWorkspace`], so a solve allocates
//! nothing.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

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

#[derive(Debug)]
enum Method {
    Cholesky { symbolic: Box<SymbolicCholesky<usize>>, l_values: Vec<f64> },
    Lumped { inverse_mass: Vec<f64> },
}

/// Scratch for [`MassSolver::solve`]: one per integrator.
pub struct MassSolveWorkspace {
    rhs: Vec<f64>,
    stack: MemBuffer,
}

impl MassSolver {
    /// Factorizes the block of `mass` over the vertices with `pinned[i] == false`.
    pub fn new(mass: &MassMatrix, pinned: &[bool]) -> Result<MassSolver> {
        let n = mass.vertex_count();
        let free_vertices: Vec<usize> = (0..n).filter(|&i| !pinned[i]).collect();
        let method = match mass.kind {
            MassKind::Lumped => Method::Lumped { inverse_mass: free_vertices.iter().map(|&i| 1.0 / mass.lumped[i]).collect() },
            MassKind::Consistent => Self::factorize(mass, &free_vertices)?,
        };
        Ok(MassSolver { free_vertices, method })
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
        let symbolic = factorize_symbolic_cholesky(symbolic_a, Side::Lower, SymmetricOrdering::Amd, Default::default())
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
        Ok(Method::Cholesky { symbolic: Box::new(symbolic), l_values })
    }

    /// Number of stored entries of the Cholesky factor (0 for lumped mass).
    pub fn factor_nnz(&self) -> usize {
        match &self.method {
            Method::Cholesky { l_values, .. } => l_values.len(),
            Method::Lumped { .. } => 0,
        }
    }

    /// Scratch sized for this solver.
    pub fn workspace(&self) -> MassSolveWorkspace {
        let stack = match &self.method {
            Method::Cholesky { symbolic, .. } => MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(3, Par::Seq)),
            Method::Lumped { .. } => MemBuffer::new(faer::dyn_stack::StackReq::EMPTY),
        };
        MassSolveWorkspace { rhs: vec![0.0; 3 * self.free_vertices.len()], stack }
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
            Method::Cholesky { symbolic, l_values } => {
                for (k, &i) in self.free_vertices.iter().enumerate() {
                    ws.rhs[3 * k..3 * k + 3].copy_from_slice(force[i].as_slice());
                }
                let nf = self.free_vertices.len();
                let rhs = MatMut::from_row_major_slice_mut(&mut ws.rhs, nf, 3);
                LltRef::new(symbolic, l_values).solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(&mut ws.stack));
                for (k, &i) in self.free_vertices.iter().enumerate() {
                    accel[i] = Vec3::new(ws.rhs[3 * k], ws.rhs[3 * k + 1], ws.rhs[3 * k + 2]);
                }
            }
        }
    }
}
