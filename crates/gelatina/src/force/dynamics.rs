//! The right-hand side of the equations of motion: `M_ff a_f = F_f`, `a_p = 0` (pins by
//! elimination, DESIGN §7), with F = elastic + viscous + gravity.

use super::tet_loop::tet_forces;
use crate::mass::MassSolveWorkspace;
use crate::model::Model;
use crate::Vec3;

/// Why a stage of an integrator step cannot be used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StageFailure {
    /// A tet reached zero or negative volume (the barrier was jumped over).
    Inverted {
        /// The tet.
        tet: usize,
    },
    /// A force or acceleration is NaN or infinite.
    NonFinite,
}

/// Scratch of the force and mass-solve evaluation; one per integrator.
pub struct DynamicsWorkspace {
    /// Vertex forces [N], shape (vertex_count, 3).
    pub force: Vec<Vec3>,
    /// Mass-solve scratch.
    pub mass: MassSolveWorkspace,
}

impl DynamicsWorkspace {
    /// Allocates scratch for `model`.
    pub fn new(model: &Model) -> Self {
        DynamicsWorkspace { force: vec![Vec3::zeros(); model.vertex_count()], mass: model.mass_solver.workspace() }
    }
}

/// Total generalized force on each vertex (into `ws.force`); returns the dissipated power [W].
pub fn total_forces(model: &Model, x: &[Vec3], v: &[Vec3], ws: &mut DynamicsWorkspace) -> Result<f64, StageFailure> {
    let summary = tet_forces(model, x, v, &mut ws.force);
    if let Some(tet) = summary.inverted_tet {
        return Err(StageFailure::Inverted { tet });
    }
    for (f, g) in ws.force.iter_mut().zip(&model.vertex_gravity_force) {
        *f += g;
    }
    Ok(summary.dissipated_power)
}

/// Accelerations [m/s²] (shape (vertex_count, 3)) at positions `x` and velocities `v`;
/// returns the power dissipated by viscosity [W].
pub fn acceleration(model: &Model, x: &[Vec3], v: &[Vec3], ws: &mut DynamicsWorkspace, a: &mut [Vec3]) -> Result<f64, StageFailure> {
    let power = total_forces(model, x, v, ws)?;
    model.mass_solver.solve(&ws.force, a, &mut ws.mass);
    if !power.is_finite() || a.iter().any(|ai| !(ai.x.is_finite() && ai.y.is_finite() && ai.z.is_finite())) {
        return Err(StageFailure::NonFinite);
    }
    Ok(power)
}

/// Reaction force [N] that each pin exerts on the body, in the order of
/// [`Model::pinned_vertices`]: `R_p = (M a)_p − F_p` with `a_p = 0`.
pub fn pin_reactions(model: &Model, x: &[Vec3], v: &[Vec3], ws: &mut DynamicsWorkspace) -> Result<Vec<Vec3>, StageFailure> {
    let mut a = vec![Vec3::zeros(); model.vertex_count()];
    acceleration(model, x, v, ws, &mut a)?;
    let mut ma = vec![Vec3::zeros(); model.vertex_count()];
    model.mass.mul(&a, &mut ma);
    Ok(model.pinned_vertices.iter().map(|&p| ma[p] - ws.force[p]).collect())
}
