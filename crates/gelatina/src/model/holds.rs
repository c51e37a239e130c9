//! Vertices held by the model rather than moved by the equations of motion: pinned ones (fixed
//! for the whole run) and prescribed ones (on a path); both are eliminated from the free solve.

use crate::constraint::{Kinematics, Prescription};
use crate::Vec3;

/// Pinned and prescribed vertices (global indices).
#[derive(Debug, Clone, Default)]
pub struct Holds {
    /// Whether each vertex is pinned, length vertex_count.
    pub vertex_pinned: Vec<bool>,
    /// Pinned vertices, sorted.
    pub pinned_vertices: Vec<usize>,
    /// Prescribed motions.
    pub prescriptions: Vec<Prescription>,
    /// Every prescribed vertex, in the order of `prescriptions`.
    pub prescribed_vertices: Vec<usize>,
    /// Whether each vertex is pinned or prescribed (eliminated from the free solve).
    pub vertex_eliminated: Vec<bool>,
    /// Vertices with a reaction force: the pinned ones, then the prescribed ones.
    pub reaction_vertices: Vec<usize>,
}

impl Holds {
    /// Calls `f(vertex, kinematics)` for every prescribed vertex at time t, from rest positions
    /// `rest` [m] (`t_ref` as in [`crate::constraint::Keyframes::at`]).
    #[inline]
    pub fn for_each_prescribed(&self, rest: &[Vec3], t: f64, t_ref: f64, mut f: impl FnMut(usize, Kinematics)) {
        for p in &self.prescriptions {
            for &i in &p.vertices {
                f(i, p.motion.at(rest[i], t, t_ref));
            }
        }
    }
}
