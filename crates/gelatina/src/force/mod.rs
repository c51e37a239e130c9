//! Generalized forces on vertices: elastic (DESIGN §2–3), internal viscosity (§5), gravity (§4)
//! and external forces (§6), and the acceleration they produce through the mass matrix with the
//! constraints of §7.

mod coloring;
mod dynamics;
mod external;
mod tet_loop;
mod viscosity;

pub use coloring::{coloring_is_valid, ForceTet, TetColoring};
pub use dynamics::{acceleration, prescribed_kinematics, reactions, DynamicsWorkspace, Powers, StageFailure};
pub use external::{CallbackFailed, Drag, ForceCallback, Impulse, LoadPower, Loads, PointForce, Spring};
pub use tet_loop::{elastic_energy, tet_forces, LoopSummary, PARALLEL_MIN_TETS};
pub use viscosity::{viscous_stress, ViscousStress};
