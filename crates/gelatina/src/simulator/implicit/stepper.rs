//! The implicit methods' steps (docs/physics.md §8.4), each stage a minimization of its
//! incremental potential by Newton's method:
//!
//! - backward Euler: `τ = h`, `x̂ = x_n + h v_n`, `v = (x − x_n)/h`;
//! - BDF2 over steps h_{n−1}, h (ω = h/h_{n−1}): `x_{n+1} = A x_n − B x_{n−1} + d h v_{n+1}` and
//!   the same for v, with `A = (1+ω)²/(1+2ω)`, `B = ω²/(1+2ω)`, `d = (1+ω)/(1+2ω)`; so `τ = d h`,
//!   `x_b = A x_n − B x_{n−1}`, `x̂ = x_b + τ(A v_n − B v_{n−1})`, `v = (x − x_b)/τ`;
//! - TR-BDF2 (γ = 2 − √2): a trapezoidal stage to t + γh (`τ = γh/2`,
//!   `x̂ = x_n + γh v_n + (γh)²/4 a_n`, `v = (x − x_n)/τ − v_n`), then the BDF2 stage above over
//!   the points t, t + γh (ω = (1−γ)/γ, the same τ). Its local error is
//!   `2k h (f_n/γ − f_γ/(γ(1−γ)) + f_{n+1}/(1−γ))`, `k = (−3γ² + 4γ − 2)/(12(2 − γ))`
//!   (Hosea & Shampine 1996), applied to (x, v) with f = (v, a); it is filtered through Newton's
//!   matrix, `(M/τ² + K)⁻¹ (M/τ²)`, as Shampine does for stiff problems, so that stiff modes the
//!   method damps do not shrink the step.
//!
//! Every stage's acceleration is the method's own, `a = (x − x̂)/τ²`: with Newton converged it
//! satisfies `M a = f` with every force, the barrier's included. Eliminated vertices are put on
//! their paths with `x̂_p = x_p − τ² a_p`, so the inertia term couples them to the free ones
//! exactly as the explicit elimination does.

use super::potential::{coupled_vertices, minimize_held, Held, PotentialWorkspace, Stage, StagePotential};
use crate::checkpoint::{Archive, Persist};
use crate::dynamics::Powers;
use crate::error::Result;
use crate::force::elastic_energy;
use crate::integrator::{
    ImplicitSettings, IncrementalPotential, IntegratorKind, NewtonMatrix, NewtonStats, NewtonWorkspace, StageFailure, StepOutcome,
    Tolerances,
};
use crate::model::Model;
use crate::simulator::system::{
    StateVector, AUDIT_BARRIER, AUDIT_COMPONENTS, AUDIT_CONSTRAINT, AUDIT_CONTACT, AUDIT_DRAG, AUDIT_EXTERNAL, AUDIT_NUMERICAL,
    AUDIT_PRESCRIBED, AUDIT_VISCOUS,
};
use crate::Vec3;

/// TR-BDF2's γ: with it both stages have the same τ, so they share Newton's matrix scale.
const GAMMA: f64 = 2.0 - std::f64::consts::SQRT_2;
/// Newton's scale is at least this fraction of the model's size whatever the tolerances: a
/// change below it is rounding in the solve (tolerances set for explicit methods, atol = 1e-9
/// m/s, would ask for less).
const NEWTON_ROUNDING_RELATIVE: f64 = 1e-13;

/// A stage with friction is solved at most this many times, the friction re-lagged at each
/// solution (IPC's lagged iterations): the normal forces and tangents of the stage's start,
/// then of its solution.
const FRICTION_PASSES: u32 = 3;
/// The passes stop when Σ μλ changes by less than this fraction.
const FRICTION_LAG_TOLERANCE: f64 = 1e-2;

/// A step that ends with a contact closer than this fraction of d̂ doubles the barrier's
/// stiffness κ for the steps after it (IPC's adaptive κ: the start value balances a vertex's
/// weight, but a contact carrying much more, or stopping an impact, is pressed deep into the
/// band, where the barrier's curvature grows as d̂²/d² and the gap heads for rounding).
const KAPPA_RAISE_FRACTION: f64 = 0.1;
/// κ is doubled at most this many times in a run (2¹⁰ ≈ 1000×).
const KAPPA_MAX_RAISES: u32 = 10;

/// A guess that would cross a collider is moved back to this fraction of the way.
const GUESS_DOMAIN_FRACTION: f64 = 0.9;
/// Hard constraints hold within this fraction of the model's size at a stage's end (the
/// explicit methods' drift is of the same order, held by Baumgarte).
pub const CONSTRAINT_TOLERANCE_RELATIVE: f64 = 1e-9;

/// BDF2's coefficients (A, B, d) for a step `omega` times the previous one.
fn bdf2_coefficients(omega: f64) -> (f64, f64, f64) {
    let s = 1.0 + 2.0 * omega;
    ((1.0 + omega).powi(2) / s, omega * omega / s, (1.0 + omega) / s)
}

/// The end state of a stage.
struct StageEnd {
    x: Vec<Vec3>,
    v: Vec<Vec3>,
    a: Vec<Vec3>,
    powers: Powers,
}

impl StageEnd {
    fn new(n: usize) -> StageEnd {
        StageEnd { x: vec![Vec3::zeros(); n], v: vec![Vec3::zeros(); n], a: vec![Vec3::zeros(); n], powers: Powers::default() }
    }
}

/// An implicit method's storage: allocated once, reused by every step.
pub(crate) struct ImplicitStepper {
    kind: IntegratorKind,
    settings: ImplicitSettings,
    matrix: NewtonMatrix,
    newton: NewtonWorkspace,
    potential: PotentialWorkspace,
    stage: Stage,
    /// The trapezoidal stage's end (TR-BDF2) and the step's end.
    mid: StageEnd,
    end: StageEnd,
    /// BDF2's previous step: its start state and length (None after a restart).
    previous: Option<f64>,
    x_previous: Vec<Vec3>,
    v_previous: Vec<Vec3>,
    /// Error estimate and its filtered form over the free unknowns.
    estimate: Vec<f64>,
    /// Newton's scale of each free unknown [m].
    newton_scale: Vec<f64>,
    /// |h| of each constraint row at the last multiplier update [m].
    violation: Vec<f64>,
    /// Hard constraints' tolerance [m].
    constraint_tolerance: f64,
    /// The model's size [m] (the rest bounding box's diagonal).
    extent: f64,
    mass_product: Vec<Vec3>,
    scratch: Vec<Vec3>,
    /// Solution at the end of the last attempted step, and its derivative (v, a, audit rates).
    pub y_new: Vec<f64>,
    /// See `y_new`.
    pub f_new: Vec<f64>,
    /// Newton's counters.
    pub stats: NewtonStats,
    /// Newton iterations of the last attempted step.
    pub last_iterations: u32,
    /// Friction passes and residual (the rest of the contact counters are the potential's).
    friction: (u64, f64),
    /// Times κ was doubled.
    kappa_raises: u32,
}

impl ImplicitStepper {
    pub fn new(model: &Model, kind: IntegratorKind, settings: ImplicitSettings, layout: StateVector) -> Result<ImplicitStepper> {
        settings.newton.validate()?;
        let n = model.vertex_count();
        let matrix = NewtonMatrix::new(&coupled_vertices(model), &model.holds.vertex_eliminated, settings.linear_solver)?;
        let potential = PotentialWorkspace::new(model, &matrix);
        let unknowns = matrix.dim();
        let extent = crate::model::extent(&model.mesh.vertex_rest_x);
        let mut stage = Stage::new(n);
        stage.friction.reserve(super::potential::vertex_colliders(model));
        Ok(ImplicitStepper {
            kind,
            settings,
            newton: NewtonWorkspace::new(n, unknowns),
            potential,
            stage,
            mid: StageEnd::new(n),
            end: StageEnd::new(n),
            previous: None,
            x_previous: vec![Vec3::zeros(); n],
            v_previous: vec![Vec3::zeros(); n],
            estimate: vec![0.0; unknowns],
            newton_scale: vec![0.0; unknowns],
            violation: vec![0.0; model.constraints.row_count()],
            constraint_tolerance: CONSTRAINT_TOLERANCE_RELATIVE * extent,
            extent,
            mass_product: vec![Vec3::zeros(); n],
            scratch: vec![Vec3::zeros(); n],
            y_new: vec![0.0; layout.dim()],
            f_new: vec![0.0; layout.dim()],
            stats: NewtonStats::default(),
            last_iterations: 0,
            friction: (0, 0.0),
            kappa_raises: 0,
            matrix,
        })
    }

    /// The barrier's forces at positions `x` [N], per vertex they push.
    pub fn barrier_forces(&mut self, model: &Model, x: &[Vec3]) -> Vec<(usize, Vec3)> {
        self.potential.barrier_forces(model, x)
    }

    /// The barrier contact's counters over the run.
    pub fn contact_stats(&self) -> super::ContactStats {
        let mut c = self.potential.surface.as_ref().map(|s| s.stats).unwrap_or_default();
        (c.friction_passes, c.friction_residual) = self.friction;
        c.stiffness_scale = self.potential.stiffness_scale;
        c
    }

    /// "cholesky" or "pcg".
    pub fn linear_solver_name(&self) -> &'static str {
        self.matrix.solver_name()
    }

    /// Entries of the Cholesky factor of Newton's matrix (0 with PCG).
    pub fn factor_nnz(&self) -> usize {
        self.matrix.factor_nnz()
    }

    /// Forgets BDF2's previous step (after velocities jumped, or the state was replaced).
    pub fn restart(&mut self) {
        self.previous = None;
    }

    /// After the step from (x_n, v_n) of length h was accepted: BDF2's history moves on.
    pub fn accept(&mut self, layout: StateVector, y_start: &[f64], h: f64) {
        self.x_previous.copy_from_slice(layout.x(y_start));
        self.v_previous.copy_from_slice(layout.v(y_start));
        self.previous = Some(h);
    }

    /// Sets up the stage ending at `t_end` from its start `(x_s, v_s)` and its target.
    #[allow(clippy::too_many_arguments)] // the stage's definition, as in the module's formulas
    fn set_stage(
        &mut self,
        model: &Model,
        t_ref: f64,
        t_end: f64,
        tau: f64,
        start: (&[Vec3], &[Vec3]),
        x_base: impl Fn(usize) -> Vec3,
        v_offset: impl Fn(usize) -> Vec3,
        x_hat: impl Fn(usize) -> Vec3,
    ) -> std::result::Result<(), StageFailure> {
        let st = &mut self.stage;
        st.t = t_end;
        st.t_ref = t_ref;
        st.tau = tau;
        for i in 0..st.x_hat.len() {
            st.x_base[i] = x_base(i);
            st.v_offset[i] = v_offset(i);
            st.x_hat[i] = x_hat(i);
        }
        model.for_each_prescribed(t_end, t_ref, |i, k| {
            st.x_base[i] = k.x;
            st.v_offset[i] = k.v;
            st.x_hat[i] = k.x - k.a * (tau * tau);
        });
        st.x_start.copy_from_slice(start.0);
        st.v_start.copy_from_slice(start.1);
        self.potential.friction_contacts(model, start.0, &mut st.friction, &mut st.pair_friction)?;
        // Lagged forces: quadratic drag and callbacks at the stage's start.
        st.lagged.iter_mut().for_each(|f| *f = Vec3::zeros());
        let loads = &model.loads;
        let drag = loads.add_quadratic_drag(start.0, start.1, &model.mesh.surface_faces, &mut st.lagged);
        let other = if loads.callbacks.is_empty() {
            0.0
        } else {
            loads.add_callbacks(t_ref, start.0, start.1, &mut self.scratch, &mut st.lagged).map_err(|_| StageFailure::Callback)?
        };
        st.lagged_power = (drag, other);
        Ok(())
    }

    /// Solves the current stage from the guess in `out.x`; fills `out` (x, v, a, powers). Newton
    /// stops at `fraction` of the error test's tolerance for the velocities, `atol + rtol |v_i|`
    /// for vertex i (at the stage's start), in its root-mean-square norm: a position change d is
    /// a velocity change d/τ.
    fn solve_stage(&mut self, model: &Model, tol: &Tolerances, which: Which) -> std::result::Result<(), StageFailure> {
        let (fraction, tau) = (self.settings.newton.tolerance, self.stage.tau);
        let floor = NEWTON_ROUNDING_RELATIVE * self.extent;
        for (k, &i) in self.matrix.free_vertices.iter().enumerate() {
            let speed = self.stage.v_start[i].norm();
            let scale = (fraction * tau * (tol.atol + tol.rtol * speed)).max(floor);
            self.newton_scale[3 * k..3 * k + 3].iter_mut().for_each(|s| *s = scale);
        }
        let out = match which {
            Which::Mid => &mut self.mid,
            Which::End => &mut self.end,
        };
        model.for_each_prescribed(self.stage.t, self.stage.t_ref, |i, k| out.x[i] = k.x);
        let mut potential = StagePotential { model, stage: &self.stage, ws: &mut self.potential };
        // The guess must lie in Φ's domain, reached from the stage's start (which always lies in
        // it) without passing through a collider: the barrier's distance is unsigned, so a
        // vertex that jumped through an obstacle's face would look admissible on its far side.
        for (d, (g, s)) in self.scratch.iter_mut().zip(out.x.iter().zip(&self.stage.x_start)) {
            *d = g - s;
        }
        let bound = potential.step_bound(&self.stage.x_start, &self.scratch);
        if bound < 1.0 {
            for (g, (s, d)) in out.x.iter_mut().zip(self.stage.x_start.iter().zip(&self.scratch)) {
                *g = s + d * (GUESS_DOMAIN_FRACTION * bound);
            }
            model.for_each_prescribed(self.stage.t, self.stage.t_ref, |i, k| out.x[i] = k.x);
        }
        if potential.value(&out.x).is_err() {
            out.x.copy_from_slice(&self.stage.x_start);
            model.for_each_prescribed(self.stage.t, self.stage.t_ref, |i, k| out.x[i] = k.x);
        }
        let max_iterations = self.settings.newton.max_iterations;
        let mut pass = 1;
        loop {
            let held = Held { tolerance: self.constraint_tolerance, penalty_per_mass: 1.0 / (tau * tau), violation: &mut self.violation };
            let mut potential = StagePotential { model, stage: &self.stage, ws: &mut self.potential };
            self.last_iterations += minimize_held(
                &mut potential,
                &mut self.matrix,
                &mut self.newton,
                &mut out.x,
                &self.newton_scale,
                max_iterations,
                &mut self.stats,
                held,
            )?;
            let has_friction = !(self.stage.friction.is_empty() && self.stage.pair_friction.is_empty());
            if !has_friction && pass > 1 || pass == FRICTION_PASSES || model.collision.vertices.is_empty() {
                break;
            }
            // Lag the friction at the solution instead; solve again if it moved.
            let bounds =
                |st: &Stage| st.friction.iter().map(|f| f.bound).sum::<f64>() + st.pair_friction.iter().map(|f| f.bound).sum::<f64>();
            let before = bounds(&self.stage);
            let st = &mut self.stage;
            self.potential.friction_contacts(model, &out.x, &mut st.friction, &mut st.pair_friction)?;
            let after = bounds(&self.stage);
            let residual = if before.max(after) > 0.0 { (after - before).abs() / before.max(after) } else { 0.0 };
            if residual <= FRICTION_LAG_TOLERANCE {
                self.friction.1 = self.friction.1.max(residual);
                break;
            }
            pass += 1;
            self.friction.0 += 1;
            if pass == FRICTION_PASSES {
                self.friction.1 = self.friction.1.max(residual);
            }
        }
        let mut potential = StagePotential { model, stage: &self.stage, ws: &mut self.potential };
        out.powers = potential.powers(&out.x)?;
        let st = &self.stage;
        let tau2 = st.tau * st.tau;
        for i in 0..out.x.len() {
            out.v[i] = st.velocity(i, out.x[i]);
            out.a[i] = (out.x[i] - st.x_hat[i]) / tau2;
        }
        for &p in &model.holds.pinned_vertices {
            out.v[p] = Vec3::zeros();
            out.a[p] = Vec3::zeros();
        }
        model.for_each_prescribed(st.t, st.t_ref, |i, k| {
            out.v[i] = k.v;
            out.a[i] = k.a;
        });
        Ok(())
    }

    /// Attempts a step of size `h` from `(t, y)` with `f = (v, a, audit rates)` there; with
    /// `check_error` false (fixed steps) there is no error test.
    #[allow(clippy::too_many_arguments)] // the step's inputs, as EmbeddedRk::attempt's
    pub fn attempt(
        &mut self,
        model: &Model,
        layout: StateVector,
        t: f64,
        y: &[f64],
        f: &[f64],
        h: f64,
        tol: &Tolerances,
        check_error: bool,
    ) -> StepOutcome {
        self.last_iterations = 0;
        match self.try_step(model, layout, t, y, f, h, tol, check_error) {
            Ok(outcome) => outcome,
            Err(failure) => StepOutcome::StageFailed(failure),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn try_step(
        &mut self,
        model: &Model,
        layout: StateVector,
        t: f64,
        y: &[f64],
        f: &[f64],
        h: f64,
        tol: &Tolerances,
        check_error: bool,
    ) -> std::result::Result<StepOutcome, StageFailure> {
        let (xn, vn, an) = (layout.x(y), layout.v(y), layout.v(f));
        let mut error_norm = 0.0;
        match self.kind {
            IntegratorKind::TrBdf2 => {
                let (h1, tau) = (GAMMA * h, GAMMA * h / 2.0);
                self.set_stage(model, t, t + h1, tau, (xn, vn), |i| xn[i], |i| -vn[i], |i| xn[i] + vn[i] * h1 + an[i] * (h1 * h1 / 4.0))?;
                for i in 0..xn.len() {
                    self.mid.x[i] = xn[i] + vn[i] * h1;
                }
                self.solve_stage(model, tol, Which::Mid)?;
                let (a, b, d) = bdf2_coefficients((1.0 - GAMMA) / GAMMA);
                let tau2 = d * (1.0 - GAMMA) * h;
                let (xm, vm) = (std::mem::take(&mut self.mid.x), std::mem::take(&mut self.mid.v));
                let base = |i: usize| xm[i] * a - xn[i] * b;
                let set = self.set_stage(
                    model,
                    t,
                    t + h,
                    tau2,
                    (&xm, &vm),
                    base,
                    |_| Vec3::zeros(),
                    |i| base(i) + (vm[i] * a - vn[i] * b) * tau2,
                );
                for i in 0..xn.len() {
                    self.end.x[i] = xm[i] + vm[i] * ((1.0 - GAMMA) * h);
                }
                (self.mid.x, self.mid.v) = (xm, vm);
                set?;
                self.solve_stage(model, tol, Which::End)?;
                if check_error {
                    error_norm = self.error_norm(model, layout, y, f, h, tol);
                }
            }
            IntegratorKind::Bdf2 if self.previous.is_some() => {
                let omega = h / self.previous.expect("checked");
                let (a, b, d) = bdf2_coefficients(omega);
                let tau = d * h;
                let (xp, vp) = (std::mem::take(&mut self.x_previous), std::mem::take(&mut self.v_previous));
                let base = |i: usize| xn[i] * a - xp[i] * b;
                let set =
                    self.set_stage(model, t, t + h, tau, (xn, vn), base, |_| Vec3::zeros(), |i| base(i) + (vn[i] * a - vp[i] * b) * tau);
                (self.x_previous, self.v_previous) = (xp, vp);
                set?;
                for i in 0..xn.len() {
                    self.end.x[i] = xn[i] + vn[i] * h;
                }
                self.solve_stage(model, tol, Which::End)?;
            }
            _ => {
                // Backward Euler (and BDF2's first step).
                self.set_stage(model, t, t + h, h, (xn, vn), |i| xn[i], |_| Vec3::zeros(), |i| xn[i] + vn[i] * h)?;
                for i in 0..xn.len() {
                    self.end.x[i] = xn[i] + vn[i] * h;
                }
                self.solve_stage(model, tol, Which::End)?;
            }
        }
        self.write_result(model, layout, y, f, h);
        Ok(if error_norm <= 1.0 { StepOutcome::Accepted { error_norm } } else { StepOutcome::Rejected { error_norm } })
    }

    /// TR-BDF2's scaled error norm (Hairer's, over x and v), from the filtered estimate.
    #[allow(clippy::too_many_arguments)]
    fn error_norm(&mut self, model: &Model, layout: StateVector, y: &[f64], f: &[f64], h: f64, tol: &Tolerances) -> f64 {
        let k = (-3.0 * GAMMA * GAMMA + 4.0 * GAMMA - 2.0) / (12.0 * (2.0 - GAMMA));
        let (c0, c1, c2) = (2.0 * k * h / GAMMA, -2.0 * k * h / (GAMMA * (1.0 - GAMMA)), 2.0 * k * h / (1.0 - GAMMA));
        let (xn, vn, an) = (layout.x(y), layout.v(y), layout.v(f));
        let tau2 = self.stage.tau * self.stage.tau;
        let mut sum = 0.0;
        // Block 0: positions (f = v); block 1: velocities (f = a).
        for block in 0..2 {
            let raw = |i: usize| -> Vec3 {
                if block == 0 {
                    vn[i] * c0 + self.mid.v[i] * c1 + self.end.v[i] * c2
                } else {
                    an[i] * c0 + self.mid.a[i] * c1 + self.end.a[i] * c2
                }
            };
            for i in 0..xn.len() {
                self.scratch[i] = if self.matrix.free_index[i] == u32::MAX { Vec3::zeros() } else { raw(i) };
            }
            model.mass.matrix.mul(&self.scratch, &mut self.mass_product);
            for (kf, &i) in self.matrix.free_vertices.iter().enumerate() {
                self.estimate[3 * kf..3 * kf + 3].copy_from_slice((self.mass_product[i] / tau2).as_slice());
            }
            let filtered = self.matrix.solve_in_place(&mut self.estimate).is_ok();
            for (kf, &i) in self.matrix.free_vertices.iter().enumerate() {
                let e =
                    if filtered { Vec3::new(self.estimate[3 * kf], self.estimate[3 * kf + 1], self.estimate[3 * kf + 2]) } else { raw(i) };
                let (y0, y1) = if block == 0 { (xn[i], self.end.x[i]) } else { (vn[i], self.end.v[i]) };
                for c in 0..3 {
                    let scale = tol.atol + tol.rtol * y0[c].abs().max(y1[c].abs());
                    sum += (e[c] / scale).powi(2);
                }
            }
        }
        (sum / layout.error_dim().max(1) as f64).sqrt()
    }
}

impl ImplicitStepper {
    /// Fills `y_new` and `f_new` from the step's end: x, v, a, and the audit integrals. The
    /// physical terms' rates are integrated by the trapezoidal rule over the stages; the
    /// barrier's energy change is the contacts'; what the energy balance still misses is the
    /// method's numerical dissipation, its own line.
    fn write_result(&mut self, model: &Model, layout: StateVector, y: &[f64], f: &[f64], h: f64) {
        let (xn, vn) = (layout.x(y), layout.v(y));
        let (e0, r0) = (layout.audit(y), layout.audit(f));
        let rates = |p: &Powers| {
            let mut r = [0.0; AUDIT_COMPONENTS];
            r[AUDIT_VISCOUS] = p.viscous_dissipation;
            r[AUDIT_DRAG] = -p.drag;
            r[AUDIT_EXTERNAL] = p.external;
            r[AUDIT_PRESCRIBED] = p.prescribed;
            r[AUDIT_CONTACT] = -p.contact;
            r
        };
        let end_rates = rates(&self.end.powers);
        let mut e1: [f64; AUDIT_COMPONENTS] = std::array::from_fn(|k| e0[k]);
        // Contact: the friction's and damping's loss here; the barrier's energy change below, its
        // own line.
        let physical = [AUDIT_VISCOUS, AUDIT_DRAG, AUDIT_EXTERNAL, AUDIT_PRESCRIBED, AUDIT_CONTACT];
        let stages: &[(f64, [f64; AUDIT_COMPONENTS])] = if self.kind == IntegratorKind::TrBdf2 {
            &[(GAMMA * h, rates(&self.mid.powers)), ((1.0 - GAMMA) * h, end_rates)]
        } else {
            &[(h, end_rates)]
        };
        let mut before: [f64; AUDIT_COMPONENTS] = std::array::from_fn(|k| r0[k]);
        for (dt, r) in stages {
            for &k in &physical {
                e1[k] += 0.5 * dt * (before[k] + r[k]);
            }
            before = *r;
        }
        let (x1, v1) = (&self.end.x, &self.end.v);
        let (b0, b1) = (self.potential.barrier_energy(model, xn), self.potential.barrier_energy(model, x1));
        e1[AUDIT_BARRIER] += b1 - b0;
        // Adapt κ after a step that pressed a contact deep into the band: the stored energy
        // jumps with κ, and since nothing physical did that work the numerical line takes it.
        let raised = if self.kappa_raises < KAPPA_MAX_RAISES
            && self.potential.closest_contact(model, x1) < KAPPA_RAISE_FRACTION * self.potential.barrier_distance
        {
            self.potential.scale_barrier(2.0);
            self.kappa_raises += 1;
            b1
        } else {
            0.0
        };
        let mechanical = |x: &[Vec3], v: &[Vec3], e: &[f64]| {
            model.mass.matrix.kinetic_energy(v)
                + elastic_energy(&model.elastic, x)
                + model.gravitational_energy(x)
                + e[AUDIT_VISCOUS]
                + e[AUDIT_DRAG]
                + e[AUDIT_CONTACT]
                + e[AUDIT_BARRIER]
                - e[AUDIT_EXTERNAL]
                - e[AUDIT_PRESCRIBED]
                - e[AUDIT_CONSTRAINT]
        };
        let lost = mechanical(xn, vn, e0) - mechanical(x1, v1, &e1);
        e1[AUDIT_NUMERICAL] += lost - raised;
        e1[AUDIT_BARRIER] += raised;
        let mut r1 = end_rates;
        r1[AUDIT_NUMERICAL] = lost / h;
        let (yx, yv, ye) = layout.blocks_mut(&mut self.y_new);
        yx.copy_from_slice(x1);
        yv.copy_from_slice(v1);
        ye.copy_from_slice(&e1);
        let (fx, fa, fe) = layout.blocks_mut(&mut self.f_new);
        fx.copy_from_slice(v1);
        fa.copy_from_slice(&self.end.a);
        fe.copy_from_slice(&r1);
    }
}

#[derive(Clone, Copy)]
enum Which {
    Mid,
    End,
}

impl Persist for StageEnd {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        ar.fixed(&mut self.x)?;
        ar.fixed(&mut self.v)?;
        ar.fixed(&mut self.a)?;
        ar.item(&mut self.powers)
    }
}

/// Newton's matrix (with its factor's reuse), the stage and its ends, BDF2's history, the
/// potential's state (κ, contacts, slips, multipliers), the counters and κ's raises; the
/// error estimate, scales and buffers are scratch of one attempt.
impl Persist for ImplicitStepper {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        ar.item(&mut self.matrix)?;
        ar.item(&mut self.newton)?;
        ar.item(&mut self.potential)?;
        ar.item(&mut self.stage)?;
        ar.item(&mut self.mid)?;
        ar.item(&mut self.end)?;
        ar.item(&mut self.previous)?;
        ar.fixed(&mut self.x_previous)?;
        ar.fixed(&mut self.v_previous)?;
        ar.fixed(&mut self.violation)?;
        ar.item(&mut self.stats)?;
        ar.item(&mut self.last_iterations)?;
        ar.item(&mut self.friction)?;
        ar.item(&mut self.kappa_raises)
    }
}
