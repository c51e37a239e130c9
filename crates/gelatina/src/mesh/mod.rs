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
pub use glue::{glue, merge};
pub use single_tet::single_tet;
pub use surface::Surface;
pub use tet_mesh::{signed_volume, TetMesh, DEGENERATE_RELATIVE_VOLUME};
pub use tet_rest::TetRest;
pub use torus::{torus, TorusParams};
