//! Generalized forces on vertices: elastic (DESIGN §2–3), internal viscosity (§5) and gravity
//! (§4), and the acceleration they produce through the mass matrix.

mod coloring;
mod dynamics;
mod tet_loop;
mod viscosity;

pub use coloring::{coloring_is_valid, ForceTet, TetColoring};
pub use dynamics::{acceleration, pin_reactions, DynamicsWorkspace, StageFailure};
pub use tet_loop::{elastic_energy, tet_forces, LoopSummary, PARALLEL_MIN_TETS};
pub use viscosity::{viscous_stress, ViscousStress};
