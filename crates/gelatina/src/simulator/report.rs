//! What a run reports: step counters, the energy audit at a frame, and what the constraints and
//! contacts do at a frame.

use crate::Vec3;

/// Counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepStats {
    /// Accepted steps.
    pub steps: u64,
    /// Steps rejected by the error test.
    pub rejected_error: u64,
    /// Steps rejected because a stage inverted a tet or produced a non-finite value.
    pub rejected_stage: u64,
    /// Evaluations of the force loop and mass solve.
    pub rhs_evaluations: u64,
    /// Size of the last accepted step [s].
    pub last_step: f64,
    /// Smallest accepted step [s].
    pub min_step: f64,
    /// Largest accepted step [s].
    pub max_step: f64,
    /// Wall time spent on collisions [s]: detection, impacts and contact forces.
    pub collision_seconds: f64,
    /// Explicit methods: searches of the surfaces' hierarchies for candidate pairs (one per
    /// surface pair searched; the lists are kept between them).
    pub pair_searches: u64,
    /// Explicit methods: the candidate pairs those searches kept, summed.
    pub pair_candidates: u64,
    /// Implicit methods: Newton's iterations, line-search halvings and where their time went.
    pub newton: crate::integrator::NewtonStats,
    /// Implicit methods: the barrier contact's searches, CCD queries, pair Hessians and
    /// friction passes.
    pub contact: super::implicit::ContactStats,
}

impl StepStats {
    /// All rejected steps.
    pub fn rejected(&self) -> u64 {
        self.rejected_error + self.rejected_stage
    }
}

/// The energy audit at one instant [J]:
/// `total = kinetic + elastic + gravitational + barrier_energy + dissipated + drag_dissipated +
/// contact_dissipated + numerical_dissipated − external_work − prescribed_work − constraint_work`
/// is constant up to the integration error.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnergyAudit {
    /// Time [s].
    pub time: f64,
    /// ½vᵀMv.
    pub kinetic: f64,
    /// Σ V0 ψ(C).
    pub elastic: f64,
    /// −Σ m_i g·x_i.
    pub gravitational: f64,
    /// Energy dissipated by internal viscosity since the start.
    pub dissipated: f64,
    /// Energy taken by drag since the start (negative when wind does net work).
    pub drag_dissipated: f64,
    /// Work done by point forces, impulses, springs and callbacks since the start.
    pub external_work: f64,
    /// Work done by prescribed motion since the start.
    pub prescribed_work: f64,
    /// Work done by constraint forces since the start (Baumgarte corrections, soft constraints).
    pub constraint_work: f64,
    /// Energy taken by contacts since the start: impacts (restitution below 1) and friction;
    /// under implicit steps, the barrier contact's friction and damping.
    pub contact_dissipated: f64,
    /// Under implicit steps, the change since the start of the energy stored in the contact
    /// barrier κ Σ b(d) (zero for the explicit methods).
    pub barrier_energy: f64,
    /// Energy the implicit methods' numerical damping took since the start (zero for the
    /// explicit ones, whose error the audit's drift shows instead).
    pub numerical_dissipated: f64,
    /// The balance: stored energies plus losses minus work done.
    pub total: f64,
}

/// What the constraints do at a frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameConstraints {
    /// Reaction forces [N] at pinned then prescribed vertices ([`Model::reaction_vertices`]).
    pub reactions: Vec<Vec3>,
    /// Force [N] each constraint exerts on its first vertex.
    pub forces: Vec<Vec3>,
    /// Violation |h| [m] of each constraint.
    pub drift: Vec<f64>,
    /// (vertex, force [N]) on each vertex that contacts in force push at the frame (a contact
    /// between surfaces acts on the vertices of both primitives, weighted); under implicit
    /// steps, the barrier's forces.
    pub contacts: Vec<(usize, Vec3)>,
}

/// The counters and step sizes, not the seconds (those belong to the process that measured
/// them); an implicit method's counters travel with its stepper.
impl crate::checkpoint::Persist for StepStats {
    fn persist(&mut self, ar: &mut crate::checkpoint::Archive<'_>) -> crate::error::Result<()> {
        for count in [&mut self.steps, &mut self.rejected_error, &mut self.rejected_stage, &mut self.rhs_evaluations] {
            ar.item(count)?;
        }
        ar.item(&mut self.last_step)?;
        ar.item(&mut self.min_step)?;
        ar.item(&mut self.max_step)
    }
}
