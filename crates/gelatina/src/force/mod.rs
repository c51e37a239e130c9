//! Generalized forces on vertices: elastic (DESIGN §2–3), internal viscosity (§5) and gravity
//! (§4), and the acceleration they produce through the mass matrix.

mod dynamics;
mod incidence;
mod tet_loop;
mod viscosity;

pub use dynamics::{acceleration, pin_reactions, DynamicsWorkspace, StageFailure};
pub use incidence::VertexIncidence;
pub use tet_loop::{elastic_energy, tet_corner_forces, LoopSummary, PARALLEL_MIN_TETS};
pub use viscosity::{viscous_stress, ViscousStress};
