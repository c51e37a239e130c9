//! gelatina — dynamic animation of elastic solid bodies.
//!
//! Bodies are meshes of linear tetrahedra (each tet deforms affinely), the elastic energy is
//! non-linear, the motion follows Lagrange's equations with a consistent sparse mass matrix, and
//! the equations are integrated by adaptive embedded Runge–Kutta methods. The method is the one of
//! Liesenfeld & Stolfi, "Animação Dinâmica de Corpos Elásticos" (UNICAMP).
//!
//! The crate is pure computation: no file formats, no printing, no Python.
//!
//! ```
//! use gelatina::{mesh, Material, ModelBuilder, Simulator, IntegratorKind, Tolerances};
//! let torus = mesh::torus(&mesh::TorusParams::default()).unwrap();
//! let material = Material::liesenfeld_stolfi_from_young(1e5, 0.3, 1000.0).unwrap();
//! let mut builder = ModelBuilder::new([0.0, 0.0, -9.81]);
//! let body = builder.add_body("torus", torus, material).unwrap();
//! builder.pin(body, &[0]).unwrap();
//! let model = std::sync::Arc::new(builder.finalize().unwrap());
//! let mut sim = Simulator::new(model, IntegratorKind::Dopri5, Tolerances::default()).unwrap();
//! sim.advance_to(0.05).unwrap();
//! assert!(sim.frame_positions().iter().all(|p| p.iter().all(|c| c.is_finite())));
//! ```
#![warn(missing_docs)]

pub mod checkpoint;
pub mod collision;
pub mod constraint;
pub mod dynamics;
pub mod error;
pub mod force;
pub mod integrator;
pub mod lanes;
pub mod limits;
pub mod mass;
pub mod material;
pub mod mesh;
pub mod model;
pub mod run_settings;
pub mod simulator;
pub mod state;
pub mod vocabulary;

pub use error::{GelatinaError, MeshError};
pub use integrator::{ImplicitSettings, IntegratorKind, LinearSolverKind, NewtonSettings, Tolerances};
pub use material::Material;
pub use mesh::TetMesh;
pub use model::{BodyId, Model, ModelBuilder, VertexId};
pub use run_settings::RunSettings;
pub use simulator::{solve_static, EnergyAudit, FrameConstraints, Simulator, StaticSolution, StepStats};
pub use state::State;

/// A 3-vector of `f64`.
pub type Vec3 = nalgebra::Vector3<f64>;
/// A 3×3 matrix of `f64`.
pub type Mat3 = nalgebra::Matrix3<f64>;
