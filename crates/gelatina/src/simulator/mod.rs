//! The Simulator: drives an integrator through a run, gives frames at exact times by dense
//! output, and keeps the energy audit (docs/physics.md §8).
//!
//! The integrated vector is `y = (x, v, e)`: positions and velocities of every vertex (pinned
//! ones included, with zero velocity and acceleration, so they stay exactly in place; prescribed
//! ones overwritten by their paths) and the audit integrals `e` (energy dissipated by viscosity
//! and by drag, work of external forces, of prescribed motion and of constraint forces so far),
//! integrated with the same accuracy as the motion.
//!
//! Velocities jump at events (impulses, keys of linear prescribed paths): a step never crosses
//! one; the jump is applied through the mass matrix when the next step starts, so a frame at the
//! event's time shows the state just before it.
//!
//! Layout: `system.rs` (the equations as an ODE system, the typed view of y), `report.rs` (what a
//! run reports), `implicit/` (the implicit methods' stages and steps), this file (the stepping).
//! It stays whole: steps, contact updates, events and frames all move the same `(t, y, f)` and
//! its previous step, and read best together. Explicit and implicit steps are attempted by
//! their own engines and driven from here alike, sharing the frames, events and audit, their
//! steps proposed by the same [`crate::integrator::StepController`].

use std::sync::Arc;

mod implicit;
mod report;
mod system;

use implicit::ImplicitStepper;
pub use implicit::{
    StaticSolution, BARRIER_DISTANCE_RELATIVE, BARRIER_STIFFNESS, CONSTRAINT_TOLERANCE_RELATIVE, FRICTION_SLIP_SPEED,
    REST_SELF_GAP_FRACTION, START_GAP_FRACTION, STATIC_TOLERANCE_RELATIVE,
};
pub use report::{EnergyAudit, FrameConstraints, StepStats};
use system::{
    place_prescribed, ElasticSystem, StateVector, AUDIT_BARRIER, AUDIT_CONSTRAINT, AUDIT_CONTACT, AUDIT_DRAG, AUDIT_EXTERNAL,
    AUDIT_NUMERICAL, AUDIT_PRESCRIBED, AUDIT_VISCOUS,
};

use crate::checkpoint::Archive;
use crate::collision::{Contact, Detector};
use crate::dynamics::{reactions, DynamicsWorkspace, StageFailure};
use crate::error::{GelatinaError, Result};
use crate::force::{elastic_energy, PARALLEL_MIN_TETS};
use crate::integrator::{
    hermite_cubic, hermite_quintic, initial_step, initial_step_of_order, EmbeddedRk, ImplicitSettings, IntegratorKind, OdeSystem,
    StepControl, StepController, StepOutcome, Tolerances, MIN_STEP_RELATIVE, RKF45,
};
use crate::model::Model;
use crate::state::State;
use crate::Vec3;

/// An implicit method keeps its step unless the controller would grow it by at least this
/// factor (measured on the benchmark torus: at rtol 3e-2, 34 factorizations instead of 59 and
/// 17 % less time, docs/benchmarks.md).
const IMPLICIT_STEP_HOLD: f64 = 1.5;
/// A step within this fraction of the remaining time to the stop time is stretched to reach it.
const STOP_SNAP_RELATIVE: f64 = 1e-9;

/// What attempts the steps.
enum Stepper {
    /// An embedded explicit Runge–Kutta pair.
    Explicit(EmbeddedRk),
    /// An implicit method.
    Implicit(Box<ImplicitStepper>),
}

/// Drives one run of a model.
pub struct Simulator {
    model: Arc<Model>,
    system: ElasticSystem,
    stepper: Stepper,
    kind: IntegratorKind,
    tol: Tolerances,
    /// Proposes each next step from the last one's error.
    controller: StepController,
    t: f64,
    y: Vec<f64>,
    f: Vec<f64>,
    t_prev: f64,
    y_prev: Vec<f64>,
    f_prev: Vec<f64>,
    h: f64,
    stop_time: f64,
    stats: StepStats,
    frame_time: f64,
    frame_y: Vec<f64>,
    next_event: usize,
    event_force: Vec<Vec3>,
    event_dv: Vec<Vec3>,
    /// A step was cut short at a new contact: its impulses are due when the next step starts.
    pending_impact: bool,
    /// Contact detection (None without anything to collide with).
    detector: Option<Detector>,
    next_contacts: Vec<Contact>,
    /// Impact impulses since the last frame was read: (vertex, impulse [N·s]).
    impulses: Vec<(usize, Vec3)>,
    scratch_y: Vec<f64>,
    /// The audit's total at the start [J] (kinetic + elastic + gravitational energy there).
    audit_origin: f64,
}

impl Simulator {
    /// A simulator starting from the model's initial state.
    pub fn new(model: Arc<Model>, kind: IntegratorKind, tol: Tolerances) -> Result<Self> {
        let state = model.initial_state();
        Self::with_state(model, kind, tol, &state)
    }

    /// A simulator starting from `state` (positions and velocities of every vertex).
    pub fn with_state(model: Arc<Model>, kind: IntegratorKind, tol: Tolerances, state: &State) -> Result<Self> {
        tol.validate()?;
        let n = model.vertex_count();
        if state.x.len() != n || state.v.len() != n {
            return Err(GelatinaError::InvalidArgument(format!(
                "the state has {} positions and {} velocities; the model has {n} vertices",
                state.x.len(),
                state.v.len()
            )));
        }
        if kind.is_implicit() {
            check_implicit_support(&model, kind, &tol, &state.x)?;
        }
        let layout = StateVector { n };
        let mut system = ElasticSystem { ws: DynamicsWorkspace::new(&model), model: model.clone(), layout, t_ref: state.t };
        let mut y = layout.vector_of(&state.x, &state.v);
        for &p in &model.holds.pinned_vertices {
            if state.v[p] != Vec3::zeros() {
                return Err(GelatinaError::InvalidArgument(format!("pinned vertex {p} has a non-zero initial velocity")));
            }
        }
        place_prescribed(&model, layout, state.t, state.t, &mut y);
        // Initial velocities that violate the constraints are projected onto them (an impulse
        // through the mass matrix); the kinetic energy it removes is constraint work.
        if !model.constraints.is_empty() {
            let (x, v) = layout.x_v_mut(&mut y);
            let before = model.mass.matrix.kinetic_energy(v);
            if !model.constraints.project_velocities(x, &model.mass.solver, &mut system.ws.constraints, v) {
                return Err(GelatinaError::Model("the constraints are singular in the initial configuration".into()));
            }
            y[layout.audit_index(AUDIT_CONSTRAINT)] = model.mass.matrix.kinetic_energy(layout.v(&y)) - before;
        }
        let mut f = vec![0.0; system.dim()];
        system
            .rhs(state.t, &y, &mut f)
            .map_err(|e| GelatinaError::IntegrationFailed { time: state.t, reason: describe(e, "the initial state") })?;
        let (stepper, h) = match kind.tableau() {
            Some(tableau) => {
                let mut rk = EmbeddedRk::new(tableau, system.dim());
                let h = match tol.fixed_step {
                    Some(h) => h,
                    None => initial_step(&mut system, &mut rk, state.t, &y, &f, &tol).min(tol.max_step),
                };
                (Stepper::Explicit(rk), h)
            }
            None => {
                let h = match tol.fixed_step {
                    Some(h) => h,
                    None => {
                        let mut scratch = EmbeddedRk::new(&RKF45, system.dim());
                        initial_step_of_order(&mut system, &mut scratch, state.t, &y, &f, &tol, kind.error_order()).min(tol.max_step)
                    }
                };
                let stepper = ImplicitStepper::new(&model, kind, ImplicitSettings::default(), layout)?;
                (Stepper::Implicit(Box::new(stepper)), h)
            }
        };
        let stats = StepStats { rhs_evaluations: 2, min_step: f64::INFINITY, ..Default::default() };
        let mut sim = Simulator {
            system,
            stepper,
            kind,
            tol,
            controller: StepController::new(kind.error_order(), StepControl::default()),
            t: state.t,
            y_prev: y.clone(),
            f_prev: f.clone(),
            frame_y: y.clone(),
            y,
            f,
            t_prev: state.t,
            h,
            stop_time: f64::INFINITY,
            stats,
            frame_time: state.t,
            next_event: model.event_times.partition_point(|&e| e < state.t),
            event_force: vec![Vec3::zeros(); n],
            event_dv: vec![Vec3::zeros(); n],
            pending_impact: false,
            // Implicit steps keep vertices off the planes with a barrier inside Newton's solve.
            detector: (model.collision.is_active() && !kind.is_implicit()).then(|| Detector::new(&model.collision, &state.x)),
            next_contacts: Vec::new(),
            impulses: Vec::new(),
            scratch_y: vec![0.0; layout.dim()],
            audit_origin: 0.0,
            model,
        };
        // Whatever the audit's terms add up to at the start is the balance to keep.
        let start = sim.audit();
        sim.audit_origin = start.total - start.numerical_dissipated;
        Ok(sim)
    }

    /// Sets the step-size controller's factors (before the run; the defaults are the engine's).
    pub fn set_step_control(&mut self, control: StepControl) -> Result<()> {
        control.validate()?;
        self.controller.control = control;
        Ok(())
    }

    /// Sets the implicit methods' Newton and linear-solver settings (before the run; ignored by
    /// the explicit methods).
    pub fn set_implicit_settings(&mut self, settings: ImplicitSettings) -> Result<()> {
        settings.newton.validate()?;
        if let Stepper::Implicit(s) = &mut self.stepper {
            **s = ImplicitStepper::new(&self.model, self.kind, settings, self.system.layout)?;
        }
        Ok(())
    }

    /// The linear solver of Newton's systems ("cholesky" or "pcg"), and the entries of its
    /// factor; None for explicit methods.
    pub fn newton_solver(&self) -> Option<(&'static str, usize)> {
        match &self.stepper {
            Stepper::Implicit(s) => Some((s.linear_solver_name(), s.factor_nnz())),
            Stepper::Explicit(_) => None,
        }
    }

    /// Steps never go past `stop_time` [s] (the end of the run).
    pub fn set_stop_time(&mut self, stop_time: f64) {
        self.stop_time = stop_time;
    }

    /// The model.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The integrator in use.
    pub fn kind(&self) -> IntegratorKind {
        self.kind
    }

    /// Counters so far.
    pub fn stats(&self) -> StepStats {
        let (newton, contact) = match &self.stepper {
            Stepper::Implicit(s) => (s.stats, s.contact_stats()),
            Stepper::Explicit(_) => Default::default(),
        };
        let (pair_searches, pair_candidates) = self.detector.as_ref().map_or((0, 0), Detector::pair_searches);
        let collision_seconds =
            self.stats.collision_seconds + self.system.ws.contact_seconds + contact.search_seconds + contact.pair_seconds;
        StepStats { collision_seconds, newton, contact, pair_searches, pair_candidates, ..self.stats }
    }

    /// Time reached by the integrator [s] (at or past the last frame).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Step size the next step will try [s].
    pub fn next_step(&self) -> f64 {
        self.h
    }

    /// Integrates until `target` [s] and sets the frame to the state at exactly `target`,
    /// interpolated inside the last step.
    pub fn advance_to(&mut self, target: f64) -> Result<()> {
        if !target.is_finite() || target < self.t_prev {
            return Err(GelatinaError::InvalidArgument(format!(
                "cannot advance to t = {target}: the simulation is at t = {} (frames must move forward)",
                self.t_prev
            )));
        }
        // Parallel work started from a rayon worker goes to that worker's own deque; started from
        // outside the pool, every parallel call is injected into a global queue that allocates as
        // it grows. So a run that uses threads steps on a worker thread.
        if self.model.tet_count() >= PARALLEL_MIN_TETS || self.model.mass.solver.is_parallel() {
            rayon::scope(|_| self.step_until(target))?;
        } else {
            self.step_until(target)?;
        }
        self.interpolate_frame(target);
        Ok(())
    }

    fn step_until(&mut self, target: f64) -> Result<()> {
        while self.t < target {
            self.step()?;
        }
        Ok(())
    }

    fn step(&mut self) -> Result<()> {
        if self.detector.is_some() {
            // The contact forces of the evaluation inside are timed by the force loop itself.
            let (start, solved) = (std::time::Instant::now(), self.system.ws.contact_seconds);
            self.update_contacts()?;
            self.stats.collision_seconds += start.elapsed().as_secs_f64() - (self.system.ws.contact_seconds - solved);
        }
        while self.model.event_times.get(self.next_event).is_some_and(|&e| e <= self.t) {
            self.apply_event()?;
            self.next_event += 1;
        }
        let fixed = self.tol.fixed_step.is_some();
        let mut after_rejection = false;
        // Why the attempts of this step failed, for the report should the step size collapse.
        let mut last_failure: Option<StageFailure> = None;
        let mut failed_attempts = 0_u32;
        // Steps end on the stop time and on every event.
        let barrier = self.model.event_times.get(self.next_event).map_or(self.stop_time, |&e| e.min(self.stop_time));
        self.system.t_ref = self.t;
        loop {
            let remaining = barrier - self.t;
            let mut h = self.h.min(self.tol.max_step);
            // Land exactly on the stop time rather than leave a sliver of a step after it.
            let lands_on_stop = remaining > 0.0 && h >= remaining * (1.0 - STOP_SNAP_RELATIVE);
            if lands_on_stop {
                h = remaining;
            }
            if h < MIN_STEP_RELATIVE * self.t.abs().max(1.0) {
                return Err(GelatinaError::IntegrationFailed {
                    time: self.t,
                    reason: diverged(self.kind, self.stats.steps + 1, h, failed_attempts, last_failure),
                });
            }
            let outcome = match &mut self.stepper {
                Stepper::Explicit(rk) => {
                    let tab = rk.tableau;
                    self.stats.rhs_evaluations += tab.stages() as u64 - 1 + u64::from(!tab.fsal);
                    rk.attempt(&mut self.system, self.t, &self.y, &self.f, h, &self.tol, !fixed)
                }
                Stepper::Implicit(s) => s.attempt(&self.model, self.system.layout, self.t, &self.y, &self.f, h, &self.tol, !fixed),
            };
            match outcome {
                StepOutcome::Accepted { error_norm } => {
                    let (y_new, f_new) = match &mut self.stepper {
                        Stepper::Explicit(rk) => (&mut rk.y_new, &mut rk.f_new),
                        Stepper::Implicit(s) => (&mut s.y_new, &mut s.f_new),
                    };
                    std::mem::swap(&mut self.y_prev, &mut self.y);
                    std::mem::swap(&mut self.y, y_new);
                    std::mem::swap(&mut self.f_prev, &mut self.f);
                    std::mem::swap(&mut self.f, f_new);
                    if let Stepper::Implicit(s) = &mut self.stepper {
                        s.accept(self.system.layout, &self.y_prev, h);
                    }
                    self.t_prev = self.t;
                    self.t = if lands_on_stop { barrier } else { self.t + h };
                    place_prescribed(&self.model, self.system.layout, self.t, self.t_prev, &mut self.y);
                    self.system.ws.contact.accept_step();
                    if self.detector.is_some() {
                        let (start, solved) = (std::time::Instant::now(), self.system.ws.contact_seconds);
                        self.stop_at_new_contact()?;
                        self.stats.collision_seconds += start.elapsed().as_secs_f64() - (self.system.ws.contact_seconds - solved);
                    }
                    self.stats.steps += 1;
                    self.stats.last_step = h;
                    self.stats.min_step = self.stats.min_step.min(h);
                    self.stats.max_step = self.stats.max_step.max(h);
                    if !fixed {
                        let proposed = self.controller.after_accept(h, error_norm, after_rejection);
                        // An implicit step of the same size keeps Newton's matrix valid (M/τ²
                        // unchanged): a small growth is not worth a new factorization.
                        let hold = self.kind.is_implicit() && proposed > h && proposed < IMPLICIT_STEP_HOLD * h;
                        self.h = if hold { h } else { proposed };
                    }
                    return Ok(());
                }
                StepOutcome::Rejected { error_norm } => {
                    failed_attempts += 1;
                    self.stats.rejected_error += 1;
                    after_rejection = true;
                    self.h = self.controller.after_reject(h, error_norm);
                }
                StepOutcome::StageFailed(failure) => {
                    if fixed {
                        return Err(GelatinaError::IntegrationFailed {
                            time: self.t,
                            reason: format!(
                                "step {}: {}; {}",
                                self.stats.steps + 1,
                                describe(failure, "a step of the fixed size"),
                                remedy(self.kind, Some(failure), true)
                            ),
                        });
                    }
                    failed_attempts += 1;
                    last_failure = Some(failure);
                    self.stats.rejected_stage += 1;
                    after_rejection = true;
                    self.h = self.controller.after_stage_failure(h);
                }
            }
        }
    }

    /// The contacts in force for the next step (see [`Detector::contacts`]). When the set
    /// changes, or impacts are due, the derivative is evaluated again (a step of zero length).
    fn update_contacts(&mut self) -> Result<()> {
        let (model, layout) = (self.model.clone(), self.system.layout);
        let x = layout.x(&self.y);
        let detector = self.detector.as_mut().expect("update_contacts runs with a detector");
        detector.contacts(&model.collision, x, &mut self.next_contacts);
        // A touching vertex that approaches needs an impulse, not only a contact force (which
        // would stop it only over the stabilization time, inside the collider).
        let v = layout.v(&self.y);
        if self.next_contacts.iter().any(|c| c.impacting(x, v)) {
            self.pending_impact = true;
        }
        let ws = &mut self.system.ws;
        // The same pairs with (nearly) the same normals and weights keep their factorized
        // Delassus block and the derivative already evaluated.
        let same_pairs = ws.contact.set.contacts.len() == self.next_contacts.len()
            && ws.contact.set.contacts.iter().zip(&self.next_contacts).all(|(a, b)| a.same_pair(b) && a.nearly_same_geometry(b));
        let same = same_pairs && ws.contact.set.contacts.iter().zip(&self.next_contacts).all(|(a, b)| a.touch == b.touch);
        if !same_pairs {
            ws.contact.set_contacts(&self.next_contacts, &model.mass.solver, &mut ws.mass, layout.n);
        } else if !same {
            // Only which of them touch changed: the Delassus block stays.
            ws.contact.set.contacts.iter_mut().zip(&self.next_contacts).for_each(|(a, b)| a.touch = b.touch);
        }
        let impact = std::mem::take(&mut self.pending_impact);
        if impact {
            let before = model.mass.matrix.kinetic_energy(layout.v(&self.y));
            let (x, v) = layout.x_v_mut(&mut self.y);
            ws.contact.impact_impulses(&model.collision, &model.mass, x, &mut ws.mass, v);
            ws.contact.nodal_forces(&mut self.impulses);
            if !model.constraints.project_velocities(x, &model.mass.solver, &mut ws.constraints, v) {
                return Err(GelatinaError::IntegrationFailed { time: self.t, reason: "the constraints are singular at an impact".into() });
            }
            let after = model.mass.matrix.kinetic_energy(layout.v(&self.y));
            self.y[layout.audit_index(AUDIT_CONTACT)] += before - after;
        }
        // Whether each contact sticks or slides is decided here, for the whole step, so that the
        // friction force is smooth within a step.
        let friction_changed = ws.contact.classify_friction(layout.v(&self.y));
        if same && !impact && !friction_changed {
            return Ok(());
        }
        let t = self.t;
        self.restart_at(t, "the state at a contact")
    }

    /// Restarts the integration at the current state, at time `t` (after its velocities
    /// jumped): the derivative is evaluated anew and the last step becomes one of zero length,
    /// so frames at this time interpolate from the new state. `what` names the state in errors.
    fn restart_at(&mut self, t: f64, what: &str) -> Result<()> {
        if let Stepper::Implicit(s) = &mut self.stepper {
            s.restart();
        }
        self.system.t_ref = t;
        self.system.rhs(t, &self.y, &mut self.f).map_err(|e| GelatinaError::IntegrationFailed { time: t, reason: describe(e, what) })?;
        self.stats.rhs_evaluations += 1;
        self.t_prev = t;
        self.y_prev.copy_from_slice(&self.y);
        self.f_prev.copy_from_slice(&self.f);
        Ok(())
    }

    /// After an accepted step: if a contact not in force started during it (a vertex crossed a
    /// plane, or continuous detection found a hit against an obstacle face or between surfaces,
    /// with linear motion over the step), the step ends at the earliest one, with the state there
    /// from dense output; the impact is applied when the next step starts. The step-size
    /// controller keeps its proposal: contacts do not reset it.
    fn stop_at_new_contact(&mut self) -> Result<()> {
        let (model, layout) = (self.model.clone(), self.system.layout);
        let (x0, x1) = (layout.x(&self.y_prev), layout.x(&self.y));
        let detector = self.detector.as_mut().expect("stop_at_new_contact runs with a detector");
        let Some((s, flag)) = detector.earliest_new_contact(&model.collision, x0, x1) else { return Ok(()) };
        detector.flagged = Some(flag);
        let h = self.t - self.t_prev;
        let t_c = self.t_prev + s * h;
        if t_c <= self.t_prev {
            self.pending_impact = true;
            return Ok(());
        }
        self.hermite_into(t_c);
        std::mem::swap(&mut self.y, &mut self.scratch_y);
        self.system.t_ref = self.t_prev;
        self.system
            .rhs(t_c, &self.y, &mut self.f)
            .map_err(|e| GelatinaError::IntegrationFailed { time: t_c, reason: describe(e, "the state at a contact") })?;
        self.stats.rhs_evaluations += 1;
        self.t = t_c;
        self.stats.last_step = t_c - self.t_prev;
        self.pending_impact = true;
        Ok(())
    }

    /// The dense-output state at time `target` inside the last step, into `scratch_y`.
    fn hermite_into(&mut self, target: f64) {
        let mut out = std::mem::take(&mut self.scratch_y);
        self.dense_output(target, &mut out);
        self.scratch_y = out;
    }

    /// The state at `target` in [t_prev, t] from the last step's ends: the quintic Hermite of
    /// (x, v, a) (x' = v is the v block of y, x'' = a the v block of f), cubic Hermite for the
    /// audit integrals, prescribed vertices on their paths.
    fn dense_output(&self, target: f64, out: &mut [f64]) {
        let h = self.t - self.t_prev;
        let s = (target - self.t_prev) / h;
        let n3 = 3 * self.system.layout.n;
        let (y0, y1, f0, f1) = (&self.y_prev, &self.y, &self.f_prev, &self.f);
        for m in 0..n3 {
            let (x, v) = hermite_quintic(s, h, [y0[m], y1[m]], [y0[n3 + m], y1[n3 + m]], [f0[n3 + m], f1[n3 + m]]);
            out[m] = x;
            out[n3 + m] = v;
        }
        for d in 2 * n3..self.system.layout.dim() {
            out[d] = hermite_cubic(s, h, [y0[d], y1[d]], [f0[d], f1[d]]);
        }
        place_prescribed(&self.model, self.system.layout, target, self.t_prev, out);
    }

    /// Impact impulses applied since the last call: (vertex, impulse [N·s]).
    pub fn take_impulses(&mut self) -> Vec<(usize, Vec3)> {
        std::mem::take(&mut self.impulses)
    }

    /// Applies the velocity jumps of the event at the current time through the mass matrix:
    /// prescribed vertices take their new path velocity (the free ones respond with
    /// `Δv_f = −M_ff⁻¹ M_fp Δv_p`), then impulses act (`Δv_f = M_ff⁻¹ J_f`), each followed by a
    /// projection onto the constraints. The kinetic energy each adds is work done.
    fn apply_event(&mut self) -> Result<()> {
        let (model, layout, t) = (self.model.clone(), self.system.layout, self.t);
        let failed = || GelatinaError::IntegrationFailed { time: t, reason: "the constraints are singular at an event".into() };
        let m = &model.mass.matrix;
        let kinetic = |y: &[f64]| m.kinetic_energy(layout.v(y));
        for phase in [AUDIT_PRESCRIBED, AUDIT_EXTERNAL] {
            let before = kinetic(&self.y);
            self.event_force.iter_mut().for_each(|f| *f = Vec3::zeros());
            let (x, v) = layout.x_v_mut(&mut self.y);
            if phase == AUDIT_PRESCRIBED {
                let force = &mut self.event_force;
                model.for_each_prescribed(t, t, |p, k| {
                    let dv = k.v - v[p];
                    v[p] = k.v;
                    for e in m.row_start[p]..m.row_start[p + 1] {
                        force[m.col[e]] -= dv * m.val[e];
                    }
                });
            } else {
                for imp in model.loads.impulses.iter().filter(|i| i.time == t) {
                    for &i in &imp.vertices {
                        self.event_force[i] += imp.impulse;
                    }
                }
            }
            model.mass.solver.solve(&self.event_force, &mut self.event_dv, &mut self.system.ws.mass);
            for (vi, dv) in v.iter_mut().zip(&self.event_dv) {
                *vi += dv;
            }
            if !model.constraints.project_velocities(x, &model.mass.solver, &mut self.system.ws.constraints, v) {
                return Err(failed());
            }
            self.y[layout.audit_index(phase)] += kinetic(&self.y) - before;
        }
        self.restart_at(t, "the state after an event")
    }

    fn interpolate_frame(&mut self, target: f64) {
        self.frame_time = target;
        let h = self.t - self.t_prev;
        if h <= 0.0 || target >= self.t {
            self.frame_y.copy_from_slice(&self.y);
            return;
        }
        let mut out = std::mem::take(&mut self.frame_y);
        self.dense_output(target, &mut out);
        if self.kind.is_implicit() && self.behind_a_plane(&out) {
            // The interpolant may overshoot where the barrier stopped a vertex close to a plane;
            // the segment between two states on the free side stays there (planes are convex).
            let s = (target - self.t_prev) / h;
            for (o, (a, b)) in out.iter_mut().zip(self.y_prev.iter().zip(&self.y)) {
                *o = a + (b - a) * s;
            }
            place_prescribed(&self.model, self.system.layout, target, self.t_prev, &mut out);
        }
        self.frame_y = out;
    }

    /// Whether a colliding vertex of state `y` lies on or behind a plane collider.
    fn behind_a_plane(&self, y: &[f64]) -> bool {
        let x = self.system.layout.x(y);
        let collision = &self.model.collision;
        collision.vertices.iter().any(|&(i, _)| collision.planes.iter().any(|p| p.gap(x[i]).is_nan() || p.gap(x[i]) <= 0.0))
    }

    /// Time of the current frame [s].
    pub fn frame_time(&self) -> f64 {
        self.frame_time
    }

    /// Vertex positions at the frame [m], shape (vertex_count, 3).
    pub fn frame_positions(&self) -> &[Vec3] {
        self.system.layout.x(&self.frame_y)
    }

    /// Vertex velocities at the frame [m/s], shape (vertex_count, 3).
    pub fn frame_velocities(&self) -> &[Vec3] {
        self.system.layout.v(&self.frame_y)
    }

    /// Energy dissipated by viscosity up to the frame [J].
    pub fn frame_dissipated(&self) -> f64 {
        self.system.layout.audit(&self.frame_y)[AUDIT_VISCOUS]
    }

    /// The energy audit at the frame.
    pub fn audit(&self) -> EnergyAudit {
        let (x, v) = (self.frame_positions(), self.frame_velocities());
        let kinetic = self.model.mass.matrix.kinetic_energy(v);
        let elastic = elastic_energy(&self.model.elastic, x);
        let gravitational = self.model.gravitational_energy(x);
        let e = self.system.layout.audit(&self.frame_y);
        let [dissipated, drag_dissipated, external_work, prescribed_work, constraint_work, contact_dissipated, integrated_numerical, barrier_energy] =
            [AUDIT_VISCOUS, AUDIT_DRAG, AUDIT_EXTERNAL, AUDIT_PRESCRIBED, AUDIT_CONSTRAINT, AUDIT_CONTACT, AUDIT_NUMERICAL, AUDIT_BARRIER]
                .map(|k| e[k]);
        let balance = kinetic + elastic + gravitational + barrier_energy + dissipated + drag_dissipated + contact_dissipated
            - external_work
            - prescribed_work
            - constraint_work;
        // The implicit methods' numerical line is what the balance misses, at a frame between
        // steps (an interpolated state) as at the steps' ends.
        let numerical_dissipated = if self.kind.is_implicit() { self.audit_origin - balance } else { integrated_numerical };
        EnergyAudit {
            time: self.frame_time,
            kinetic,
            elastic,
            gravitational,
            dissipated,
            drag_dissipated,
            external_work,
            prescribed_work,
            constraint_work,
            contact_dissipated,
            barrier_energy,
            numerical_dissipated,
            total: balance + numerical_dissipated,
        }
    }

    /// The run's complete state as a checkpoint's words (see [`crate::checkpoint`]): a simulator
    /// of the same model, integrator, tolerances and settings given them by
    /// [`Simulator::restore`] goes on from here exactly as this one does. Taken after a frame
    /// and everything read from it (reading a frame's reactions or contacts updates warm starts
    /// that the next steps use).
    pub fn checkpoint(&mut self) -> Result<Vec<u64>> {
        let mut words = Vec::new();
        let mut ar = Archive::saving(&mut words);
        self.persist_run(&mut ar)?;
        ar.finish()?;
        Ok(words)
    }

    /// Goes on from a checkpoint of [`Simulator::checkpoint`]. Refused (with the reason) when
    /// it is of another integrator, tolerances or model size, or damaged; after a refusal the
    /// simulator is half overwritten and must be dropped.
    pub fn restore(&mut self, words: &[u64]) -> Result<()> {
        let mut ar = Archive::loading(words)?;
        self.persist_run(&mut ar)?;
        ar.finish()
    }

    /// Everything a run carries from one step to the next, in the checkpoint's order: first
    /// what identifies the simulator (checked on load), then the state.
    fn persist_run(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        let identity = |s: &Simulator| -> Vec<u64> {
            let c = s.controller.control;
            let mut words = vec![s.kind as u64, s.system.layout.n as u64, s.system.layout.dim() as u64];
            words.extend(
                [s.tol.rtol, s.tol.atol, s.tol.max_step, s.tol.fixed_step.unwrap_or(f64::NAN), c.safety, c.min_factor, c.max_factor]
                    .map(f64::to_bits),
            );
            words.push(c.stage_failure_shrink.to_bits());
            words
        };
        let ours = identity(self);
        let mut theirs = ours.clone();
        ar.item(&mut theirs)?;
        if theirs != ours {
            return Err(GelatinaError::Checkpoint(format!(
                "the checkpoint is of another run: its integrator, vertex count, state size, tolerances \
                 (rtol, atol, max_step, fixed_step) and step control are {theirs:?} as words, this run's {ours:?}"
            )));
        }
        ar.item(&mut self.t)?;
        ar.fixed(&mut self.y)?;
        ar.fixed(&mut self.f)?;
        ar.item(&mut self.t_prev)?;
        ar.fixed(&mut self.y_prev)?;
        ar.fixed(&mut self.f_prev)?;
        ar.item(&mut self.h)?;
        ar.item(&mut self.stats)?;
        ar.item(&mut self.frame_time)?;
        ar.fixed(&mut self.frame_y)?;
        ar.item(&mut self.next_event)?;
        ar.item(&mut self.pending_impact)?;
        let mut detects = self.detector.is_some();
        ar.item(&mut detects)?;
        match (&mut self.detector, detects) {
            (Some(d), true) => ar.item(d)?,
            (None, false) => {}
            _ => return Err(GelatinaError::Checkpoint("the checkpoint is of a model that collides differently".into())),
        }
        ar.item(&mut self.impulses)?;
        ar.item(&mut self.audit_origin)?;
        ar.item(&mut self.system.t_ref)?;
        ar.item(&mut self.system.ws)?;
        match &mut self.stepper {
            Stepper::Explicit(_) => Ok(()),
            Stepper::Implicit(s) => ar.item(s.as_mut()),
        }
    }

    /// Reactions at pinned and prescribed vertices, constraint forces and drift at the frame.
    pub fn frame_constraints(&mut self) -> Result<FrameConstraints> {
        let x = self.frame_positions().to_vec();
        let v = self.frame_velocities().to_vec();
        let ws = &mut self.system.ws;
        let reactions = reactions(&self.model, self.frame_time, &x, &v, ws)
            .map_err(|e| GelatinaError::IntegrationFailed { time: self.frame_time, reason: describe(e, "the frame") })?;
        let set = &self.model.constraints;
        let mut contacts = Vec::new();
        match &mut self.stepper {
            Stepper::Implicit(s) => contacts = s.barrier_forces(&self.model, &x),
            Stepper::Explicit(_) => ws.contact.nodal_forces(&mut contacts),
        }
        Ok(FrameConstraints { reactions, forces: set.primary_forces(&ws.constraints), drift: set.drift(&ws.constraints), contacts })
    }

    /// Reaction forces [N] at the frame, in the order of `Model::reaction_vertices` (pinned
    /// vertices, then prescribed ones).
    pub fn frame_reactions(&mut self) -> Result<Vec<Vec3>> {
        Ok(self.frame_constraints()?.reactions)
    }

    /// The state at the frame.
    pub fn frame_state(&self) -> State {
        State { t: self.frame_time, x: self.frame_positions().to_vec(), v: self.frame_velocities().to_vec() }
    }
}

/// Why the implicit integrators' barrier contact cannot start from the model's initial state
/// (a colliding vertex or surface pair closer than [`START_GAP_FRACTION`] d̂, named with its
/// distance), with d̂ [m]; None when it can.
pub fn barrier_start_problem(model: &Model) -> Option<(String, f64)> {
    barrier_start_problem_at(model, &model.initial_state().x)
}

/// [`barrier_start_problem`] for a start at positions `x`.
fn barrier_start_problem_at(model: &Model, x: &[Vec3]) -> Option<(String, f64)> {
    let d_hat = implicit::barrier_distance(model);
    let names: Vec<String> = model.bodies.iter().map(|b| b.name.clone()).collect();
    implicit::start_too_close(&model.collision, &names, x, d_hat).map(|what| (what, d_hat))
}

/// The static equilibrium of `model` (see [`implicit::solve_static`]); refuses what implicit
/// steps do not handle yet.
pub fn solve_static(model: &Model, settings: ImplicitSettings) -> Result<StaticSolution> {
    let tol = Tolerances { fixed_step: Some(1.0), ..Default::default() };
    check_implicit_support(model, IntegratorKind::ImplicitEuler, &tol, &model.mesh.vertex_rest_x)?;

    implicit::solve_static(model, settings)
}

/// Implicit steps handle every feature; fixed-step methods need their step, and the barrier
/// contact a start with every surface at least [`implicit::START_GAP_FRACTION`] d̂ from
/// every other (positions `x`).
fn check_implicit_support(model: &Model, kind: IntegratorKind, tol: &Tolerances, x: &[Vec3]) -> Result<()> {
    let name = kind.name();
    if !kind.is_adaptive() && tol.fixed_step.is_none() {
        return Err(GelatinaError::InvalidArgument(format!(
            "integrator '{name}' takes fixed steps: give fixed_step (dt, for instance 1/fps), or use 'tr-bdf2' for steps chosen by rtol/atol"
        )));
    }
    if let Some((what, d_hat)) = barrier_start_problem_at(model, x) {
        return Err(GelatinaError::InvalidArgument(format!(
            "integrator '{name}' keeps surfaces apart with a barrier that acts within d̂ = {d_hat:.3e} m (1e-3 of the scene's size, or half the closest approach of a surface to itself at rest), \
             and the start is closer than {:.3e} m: {what}; place the bodies at least d̂ from each other and from the colliders \
             (lift a body resting on the floor by d̂), or use an explicit integrator ('rkf45', 'dopri5')",
            implicit::START_GAP_FRACTION * d_hat
        )));
    }
    Ok(())
}

/// Why a run stopped when its step size collapsed: which step, after how many failed attempts,
/// the last failure (naming the tet or vertex), and what to try.
fn diverged(kind: IntegratorKind, step: u64, h: f64, attempts: u32, last: Option<StageFailure>) -> String {
    let why = match last {
        Some(failure) => describe(failure, "the last attempt"),
        None => "the error estimate kept rejecting it".to_owned(),
    };
    format!("step {step} failed {attempts} times and its size fell to {h:e} s; {why}; {}", remedy(kind, last, false))
}

/// What to try after a failure, for the integrator and the kind of failure.
fn remedy(kind: IntegratorKind, failure: Option<StageFailure>, fixed: bool) -> String {
    let step = if fixed { "a smaller fixed_step" } else { "a smaller max_step" };
    match failure {
        Some(StageFailure::Inverted { .. }) | Some(StageFailure::Penetrated { .. }) => format!(
            "try {step}, a material with a volume barrier (neo-hookean, liesenfeld-stolfi), or a finer mesh without \
             slivers (gelatina mesh --report)"
        ),
        Some(StageFailure::NonFinite { .. }) => {
            "check the loads and force callbacks acting there (a NaN or infinite force), and that no tet is degenerate".into()
        }
        Some(StageFailure::Callback) => "the force callback's own error is the cause (see it above)".into(),
        Some(StageFailure::SingularConstraints) => "check for constraints that conflict or repeat each other".into(),
        Some(StageFailure::NotConverged { .. }) | Some(StageFailure::LinearSolve) => {
            format!("try {step}, more newton_max_iterations, or a finer mesh without slivers")
        }
        None if kind.is_implicit() => format!("try {step} or a looser rtol"),
        None => format!(
            "the scene is likely too stiff for an explicit method at this accuracy: try integrator = \"tr-bdf2\" or \
             \"implicit-euler\", {step}, or a mesh without slivers"
        ),
    }
}

fn describe(failure: StageFailure, what: &str) -> String {
    match failure {
        StageFailure::Inverted { tet } => format!("{what} inverts tet {tet} (its volume reached zero)"),
        StageFailure::NonFinite { vertex: Some(v) } => format!("{what} gives vertex {v} a non-finite force or acceleration"),
        StageFailure::NonFinite { vertex: None } => format!("{what} produces a non-finite force or acceleration"),
        StageFailure::Callback => format!("a force callback failed while evaluating {what}"),
        StageFailure::SingularConstraints => {
            format!("the constraints became singular in {what} (a distance constraint's vertices met, or constraints became dependent)")
        }
        StageFailure::Penetrated { vertex } => format!("{what} moves vertex {vertex} onto or through a collider"),
        StageFailure::NotConverged { iterations } => {
            format!("Newton's iteration did not converge in {iterations} iterations for {what} (raise newton_max_iterations, or use a smaller step)")
        }
        StageFailure::LinearSolve => format!("Newton's linear system could not be solved for {what}"),
    }
}
