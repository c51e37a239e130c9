//! Generalized forces on vertices: elastic (docs/physics.md §2–3), internal viscosity (§5), gravity (§4)
//! and external forces (§6); the dynamics module gathers them into accelerations.

mod coloring;
mod external;
mod lane_kernel;
mod packets;
mod stiffness;
mod stiffness_lanes;
mod tet_loop;
mod viscosity;

pub use coloring::{coloring_is_valid, ForceTet, TetColoring};
pub use external::{CallbackFailed, Drag, ForceCallback, Impulse, LoadPower, Loads, PointForce, Spring};
pub use lane_kernel::ForceKernel;
pub use packets::{TetPacket, TetPackets, MIXED_MATERIALS, PACKET_TETS};
pub use stiffness::{corner_blocks, viscous_derivative};
pub use stiffness_lanes::{has_lane_blocks, tet_blocks_lanes, LaggedViscosity, LaneBlocks};
pub use tet_loop::{
    elastic_energy, elastic_energy_with, inverted_tet_count, tet_forces, tet_forces_with, ElasticTets, LoopSummary, PARALLEL_MIN_TETS,
};
pub use viscosity::{viscous_stress, ViscousStress};
