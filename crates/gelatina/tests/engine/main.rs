//! Integration tests of the engine, in one binary (one link instead of one per file).
//! `no_allocation.rs` stays a binary of its own: it installs a counting global allocator.

mod common;

mod barrier_contact;
mod body_contact;
mod builder_validation;

mod conservation;
mod constraints;
mod contact;
mod elastic_forces;
mod fuzz;
mod implicit;
mod integrator_order;
mod inversion_rejection;
mod lane_kernel;
mod mass_matrix;
mod resume;
mod torus_hanging;
