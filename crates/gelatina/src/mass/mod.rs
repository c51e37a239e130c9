//! Mass: the consistent mass matrix of linear tets (DESIGN §4), its lumped variant, and the
//! factorized solve used at every integrator stage.

mod matrix;
mod solver;

pub use matrix::{MassKind, MassMatrix};
pub use solver::{MassSolveWorkspace, MassSolver};
