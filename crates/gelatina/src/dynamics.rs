//! The right-hand side of the equations of motion (docs/physics.md §4–7):
//!
//! ```text
//! M_ff a_f = F_f − M_fp a_p + J_fᵀ λ,   a_p given (zero for pins, the path's for prescribed vertices)
//! ```
//!
//! with F = elastic + viscous + gravity + external + soft constraints, and λ from the hard
//! constraints. Besides the accelerations it returns the power of every force that is not the
//! gradient of a stored energy, for the energy audit.

use crate::collision::ContactWorkspace;
use crate::constraint::{ConstraintWorkspace, Kinematics};
use crate::force::{tet_forces, CallbackFailed};
pub use crate::integrator::StageFailure;
use crate::mass::MassSolveWorkspace;
use crate::model::Model;
use crate::Vec3;

impl From<CallbackFailed> for StageFailure {
    fn from(_: CallbackFailed) -> Self {
        StageFailure::Callback
    }
}

/// Power [W] of the forces the audit accounts for separately.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Powers {
    /// Power dissipated by internal viscosity (≥ 0).
    pub viscous_dissipation: f64,
    /// Power of the drag forces (≤ 0 in still air).
    pub drag: f64,
    /// Power of point forces, springs and callbacks.
    pub external: f64,
    /// Power of the prescribed motion: Σ reaction · velocity over prescribed vertices.
    pub prescribed: f64,
    /// Power of the constraint forces (zero for ideal constraints without drift).
    pub constraint: f64,
    /// Power of the contact forces (≤ 0 but for drift corrections).
    pub contact: f64,
}

/// Scratch of the force and mass-solve evaluation; one per integrator.
pub struct DynamicsWorkspace {
    /// Vertex forces [N], shape (vertex_count, 3): everything except constraint forces.
    pub force: Vec<Vec3>,
    /// Mass-solve scratch.
    pub mass: MassSolveWorkspace,
    /// Constraint rows and multipliers of the last evaluation.
    pub constraints: ConstraintWorkspace,
    /// The contacts in force and their last forces.
    pub contact: ContactWorkspace,
    /// Wall time spent solving for contact forces so far [s].
    pub contact_seconds: f64,
    /// Positions and velocities with the prescribed vertices' set from their paths.
    x: Vec<Vec3>,
    v: Vec<Vec3>,
    /// Right-hand side of the free solve, `F − M a_p`.
    rhs: Vec<Vec3>,
    /// Scratch for user callbacks.
    scratch: Vec<Vec3>,
}

impl DynamicsWorkspace {
    /// Allocates scratch for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.vertex_count();
        let sized = |needed: bool| vec![Vec3::zeros(); if needed { n } else { 0 }];
        let prescribed = !model.holds.prescribed_vertices.is_empty();
        DynamicsWorkspace {
            force: vec![Vec3::zeros(); n],
            mass: model.mass.solver.workspace(),
            constraints: model.constraints.workspace(&model.mass.solver),
            contact: ContactWorkspace::new(model.collision.response),
            contact_seconds: 0.0,
            x: sized(prescribed),
            v: sized(prescribed),
            rhs: sized(prescribed),
            scratch: sized(!model.loads.callbacks.is_empty()),
        }
    }
}

/// Accelerations [m/s²] (shape (vertex_count, 3)) at time t, positions `x` and velocities `v`
/// (prescribed vertices' entries are replaced by their paths'); returns the powers for the audit.
/// `t_ref` is the start of the step being taken (see [`crate::constraint::Keyframes::at`]).
pub fn acceleration(
    model: &Model,
    t: f64,
    t_ref: f64,
    x: &[Vec3],
    v: &[Vec3],
    ws: &mut DynamicsWorkspace,
    a: &mut [Vec3],
) -> Result<Powers, StageFailure> {
    if model.holds.prescribed_vertices.is_empty() {
        return accelerate(model, t, t_ref, x, v, ws, a);
    }
    // Move the buffers out so they can be read while the rest of the workspace is written.
    let (mut xe, mut ve) = (std::mem::take(&mut ws.x), std::mem::take(&mut ws.v));
    xe.copy_from_slice(x);
    ve.copy_from_slice(v);
    model.for_each_prescribed(t, t_ref, |i, k| {
        xe[i] = k.x;
        ve[i] = k.v;
    });
    let result = accelerate(model, t, t_ref, &xe, &ve, ws, a);
    (ws.x, ws.v) = (xe, ve);
    result
}

fn accelerate(
    model: &Model,
    t: f64,
    t_ref: f64,
    x: &[Vec3],
    v: &[Vec3],
    ws: &mut DynamicsWorkspace,
    a: &mut [Vec3],
) -> Result<Powers, StageFailure> {
    let summary = tet_forces(&model.elastic, x, v, &mut ws.force);
    if let Some(tet) = summary.inverted_tet {
        return Err(StageFailure::Inverted { tet });
    }
    let mut powers = Powers { viscous_dissipation: summary.dissipated_power, ..Default::default() };
    for (f, g) in ws.force.iter_mut().zip(&model.gravity.vertex_force) {
        *f += g;
    }
    if !model.loads.is_empty() {
        let p = model.loads.add_forces(t, x, v, &model.mass.matrix.lumped, &model.mesh.surface_faces, &mut ws.scratch, &mut ws.force)?;
        (powers.drag, powers.external) = (p.drag, p.other);
    }
    if !model.constraints.is_empty() {
        powers.constraint = model.constraints.add_soft_forces(x, v, &mut ws.constraints, &mut ws.force);
    }
    if model.holds.prescribed_vertices.is_empty() {
        model.mass.solver.solve(&ws.force, a, &mut ws.mass);
    } else {
        // F_f − M_fp a_p: the mass is symmetric, so M_fp a_p is scattered from the rows of p.
        ws.rhs.copy_from_slice(&ws.force);
        let m = &model.mass.matrix;
        model.for_each_prescribed(t, t_ref, |p, k| {
            for e in m.row_start[p]..m.row_start[p + 1] {
                ws.rhs[m.col[e]] -= k.a * m.val[e];
            }
        });
        model.mass.solver.solve(&ws.rhs, a, &mut ws.mass);
        model.for_each_prescribed(t, t_ref, |p, k| a[p] = k.a);
    }
    if !model.constraints.is_empty() {
        powers.constraint += model
            .constraints
            .correct_accelerations(v, &model.mass.solver, &mut ws.constraints, a)
            .ok_or(StageFailure::SingularConstraints)?;
    }
    if !ws.contact.set.contacts.is_empty() {
        // Contacts see the constrained accelerations; a second constraint pass then restores the
        // joints exactly (with contacts, the two are coupled by this splitting, not solved as one
        // complementarity problem).
        let start = std::time::Instant::now();
        powers.contact = ws.contact.resting_forces(x, v, &model.mass.solver, &mut ws.mass, a);
        ws.contact_seconds += start.elapsed().as_secs_f64();
        if !model.constraints.is_empty() {
            let cws = &mut ws.constraints;
            cws.first_pass.copy_from_slice(&cws.lambda);
            powers.constraint +=
                model.constraints.correct_accelerations(v, &model.mass.solver, cws, a).ok_or(StageFailure::SingularConstraints)?;
            for &row in model.constraints.hard_rows() {
                cws.lambda[row] += cws.first_pass[row];
            }
        }
    }
    if !model.holds.prescribed_vertices.is_empty() {
        powers.prescribed = model.holds.prescribed_vertices.iter().map(|&p| reaction(model, p, a, ws).dot(&v[p])).sum();
    }
    let finite =
        |p: &Powers| [p.viscous_dissipation, p.drag, p.external, p.prescribed, p.constraint, p.contact].iter().all(|c| c.is_finite());
    let bad_vertex = a.iter().position(|ai| !(ai.x.is_finite() && ai.y.is_finite() && ai.z.is_finite()));
    if bad_vertex.is_some() || !finite(&powers) {
        return Err(StageFailure::NonFinite { vertex: bad_vertex });
    }
    Ok(powers)
}

/// Force [N] that an eliminated vertex's pin or path exerts on the body, after an evaluation:
/// `R_p = (M a)_p − F_p − (Jᵀλ)_p − C_p`, with `C_p` what contacts push the vertex with (a
/// contact between bodies may touch an eliminated vertex: its work is the contacts', counted in
/// their power, not the path's).
fn reaction(model: &Model, p: usize, a: &[Vec3], ws: &DynamicsWorkspace) -> Vec3 {
    let m = &model.mass.matrix;
    let ma: Vec3 = (m.row_start[p]..m.row_start[p + 1]).map(|e| a[m.col[e]] * m.val[e]).sum();
    let mut constraint = Vec3::zeros();
    for (row, lambda) in ws.constraints.rows.iter().zip(&ws.constraints.lambda) {
        for (i, c) in row.terms() {
            if *i == p {
                constraint += c * *lambda;
            }
        }
    }
    let contact = if ws.contact.set.contacts.is_empty() { Vec3::zeros() } else { ws.contact.force_on(p) };
    ma - ws.force[p] - constraint - contact
}

/// Reaction forces [N] at the pinned and prescribed vertices, in the order of
/// [`Model::reaction_vertices`], at time t and state (x, v). Leaves the constraint rows and
/// multipliers of that state in `ws.constraints`.
pub fn reactions(model: &Model, t: f64, x: &[Vec3], v: &[Vec3], ws: &mut DynamicsWorkspace) -> Result<Vec<Vec3>, StageFailure> {
    let mut a = vec![Vec3::zeros(); model.vertex_count()];
    acceleration(model, t, t, x, v, ws, &mut a)?;
    Ok(model.holds.reaction_vertices.iter().map(|&p| reaction(model, p, &a, ws)).collect())
}

/// Kinematics of a prescribed vertex, for callers outside the force loop.
pub fn prescribed_kinematics(model: &Model, t: f64) -> Vec<(usize, Kinematics)> {
    let mut out = Vec::with_capacity(model.holds.prescribed_vertices.len());
    model.for_each_prescribed(t, t, |i, k| out.push((i, k)));
    out
}

/// The mass solve's warm start, the constraints' and the contacts' state; forces and the
/// prescribed copies are scratch, and the contact solve's seconds a timing (not saved).
impl crate::checkpoint::Persist for DynamicsWorkspace {
    fn persist(&mut self, ar: &mut crate::checkpoint::Archive<'_>) -> crate::error::Result<()> {
        ar.item(&mut self.mass)?;
        ar.item(&mut self.constraints)?;
        ar.item(&mut self.contact)
    }
}

impl crate::checkpoint::Persist for Powers {
    fn persist(&mut self, ar: &mut crate::checkpoint::Archive<'_>) -> crate::error::Result<()> {
        for p in [
            &mut self.viscous_dissipation,
            &mut self.drag,
            &mut self.external,
            &mut self.prescribed,
            &mut self.constraint,
            &mut self.contact,
        ] {
            ar.item(p)?;
        }
        Ok(())
    }
}
