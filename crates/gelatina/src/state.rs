//! The integrated quantities of a simulation.

use crate::Vec3;

/// Time, positions and velocities; cheap to clone.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Simulated time [s].
    pub t: f64,
    /// Vertex positions [m], shape (vertex_count, 3).
    pub x: Vec<Vec3>,
    /// Vertex velocities [m/s], shape (vertex_count, 3).
    pub v: Vec<Vec3>,
}
