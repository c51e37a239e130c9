//! Tetrahedral meshes: validation, surfaces, primitives, transforms and gluing — the paper's
//! "library to create, glue and position tetrahedra".

mod box_grid;
mod glue;
mod single_tet;
mod surface;
mod tet_mesh;
mod tet_rest;
mod torus;
mod transform;

pub use box_grid::{box_grid, BoxParams, TetsPerCube};

/// The most tets a primitive makes: ten times the largest benchmark mesh (a million tets), a few
/// gigabytes once built. A primitive asking for more (a typo of `cells = [1000, 1000, 1000]`, or
/// counts whose product overflows) is refused before anything is allocated; larger meshes come
/// from files.
pub const MAX_PRIMITIVE_TETS: usize = 10_000_000;

/// The product of `counts` when it is at most [`MAX_PRIMITIVE_TETS`] (no overflow on the way).
pub(crate) fn primitive_tets(counts: &[usize]) -> Option<usize> {
    counts.iter().try_fold(1_usize, |p, &c| p.checked_mul(c)).filter(|&n| n <= MAX_PRIMITIVE_TETS)
}
pub use glue::{glue, merge};
pub use single_tet::single_tet;
pub use surface::Surface;
pub use tet_mesh::{signed_volume, TetMesh, DEGENERATE_RELATIVE_VOLUME};
pub use tet_rest::TetRest;
pub use torus::{torus, TorusParams};
