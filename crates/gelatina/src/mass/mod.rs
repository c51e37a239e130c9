//! Mass: the consistent mass matrix of linear tets (docs/physics.md §4), its lumped variant, and the
//! factorized solve used at every integrator stage.

mod cholesky_factor;
mod matrix;
mod solver;

pub use matrix::{MassKind, MassMatrix};
pub use solver::{MassSolveMethod, MassSolveWorkspace, MassSolver, CHEBYSHEV_TOLERANCE, CHOLESKY_MAX_FREE_VERTICES};

/// The model's mass: the matrix and the factorized solve of its free block.
#[derive(Debug)]
pub struct Mass {
    /// Mass matrix (scalar, n×n).
    pub matrix: MassMatrix,
    /// Factorized mass of the free vertices.
    pub solver: MassSolver,
}
