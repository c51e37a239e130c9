//! The implicit family (docs/physics.md §8.4): each stage's incremental potential over the
//! model (`potential.rs`) and the methods' steps built from those stages (`stepper.rs`).
//! Newton's method and its matrix, which need no model, are in `integrator/`.

mod potential;
mod stepper;

pub use potential::{BARRIER_DISTANCE_RELATIVE, BARRIER_STIFFNESS};
pub(crate) use stepper::ImplicitStepper;
