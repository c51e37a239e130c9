//! The implicit family (docs/physics.md §8.4): each stage's incremental potential over the
//! model (`potential.rs`, with the surfaces' barrier contact in `surface_contact.rs`) and the methods' steps built from those stages (`stepper.rs`), and static equilibrium (`static_solve.rs`).
//! Newton's method and its matrix, which need no model, are in `integrator/`.

mod potential;
mod static_solve;
mod stepper;
mod surface_contact;

pub(crate) use potential::barrier_distance;
pub use potential::{BARRIER_DISTANCE_RELATIVE, BARRIER_STIFFNESS, FRICTION_SLIP_SPEED, REST_SELF_GAP_FRACTION};
pub use static_solve::{solve_static, StaticSolution, STATIC_TOLERANCE_RELATIVE};
pub(crate) use stepper::ImplicitStepper;
pub use stepper::CONSTRAINT_TOLERANCE_RELATIVE;
pub(crate) use surface_contact::start_too_close;
pub use surface_contact::{ContactStats, START_GAP_FRACTION};
