//! Contact response (docs/physics.md §9): impulses through the mass matrix at impacts, and unilateral
//! constraint forces with Coulomb friction while contacts stay closed ([`super::Contact`] says
//! what a contact is). The mass is scalar per coordinate, so with `W = M_ff⁻¹`
//! the Delassus operator between contacts k and l is the scalar `D_kl = Σ_ij w_ki w_lj W_ij`
//! (columns of W computed once per vertex by a mass solve, and cached). Both levels are solved
//! together for all contacts by projected Gauss–Seidel, a small complementarity problem:
//!
//! - impacts (velocities): `j_n ≥ 0`, `u̇_n⁺ ≥ −e u̇_n⁻` (e = 0 below `RESTING_SPEED`), tangential
//!   impulse towards zero slip within `μ_k j_n`; then `Δv = M⁻¹ Gᵀ j`;
//! - closed contacts (accelerations): `f_n ≥ 0`, `ü_n + 2ζω ġ + ω² g ≥ 0` (drift stabilized as
//!   for bilateral constraints), complementary; sliding contacts feel `μ_k f_n` against their
//!   slip (the force that would stop the slip at a fast rate, capped at `μ_k f_n`: continuous in
//!   the state, so it does not jump inside a step as a slip reverses), sticking ones a
//!   tangential force within `μ_s f_n` that drives the slip to zero; then
//!   `Δa = M⁻¹ Gᵀ f`. A contact that would pull gets `f_n = 0`: it is released.

use std::collections::HashMap;

use super::contact::{Contact, ContactSource};
use super::contact_response::ContactResponse;
use super::rigid_impact::RigidImpactWorkspace;
use super::CollisionModel;
use crate::checkpoint::{Archive, Persist};
use crate::error::Result;
use crate::mass::Mass;
use crate::mass::{MassSolveWorkspace, MassSolver};
use crate::Vec3;

/// The persistent contact set: the contacts in force, their last forces, the forces their solves
/// start from, and whether each sticks. It lives across steps; the rest of the workspace is the
/// solver's.
#[derive(Debug, Default)]
pub struct ContactSet {
    /// The contacts in force (closed at the start of the current step).
    pub contacts: Vec<Contact>,
    /// Force (or, after an impact, impulse) of each contact from the last solve [N or N·s].
    pub force: Vec<Vec3>,
    /// The forces every resting solve of a step starts from [N]: those of the last accepted
    /// step's final evaluation (zero for contacts new to the set).
    warm: Vec<Vec3>,
    /// Whether each contact sticks (static friction) for the current step.
    sticking: Vec<bool>,
}

/// The contact set and the solver's scratch: the cached columns of the inverse mass, the
/// Delassus block of the set, and the buffers of a solve.
#[derive(Debug, Default)]
pub struct ContactWorkspace {
    /// The contacts in force, with their warm starts and stick/slide state.
    pub set: ContactSet,
    /// How contacts respond (the model's tunables).
    pub params: ContactResponse,
    /// Scratch of `set_contacts`: the warm forces of the previous set, by pair.
    previous_warm: HashMap<([usize; 4], ContactSource), Vec3>,
    /// Scratch of a resting solve: each contact's slip times its friction rate [m/s²] and its
    /// friction coefficient.
    friction: Vec<(Vec3, f64)>,
    /// Slot in `column_store` of each vertex whose inverse-mass column is cached.
    column_slot: HashMap<usize, usize>,
    /// The cached columns: `W e_i` for vertex i (one coordinate; the mass is scalar per
    /// coordinate), each of the model's vertex count.
    column_store: Vec<Vec<f64>>,
    /// Each contact's terms as (weight, column slot), zero weight past its count.
    term_slots: Vec<[(f64, usize); 4]>,
    /// The Delassus operator by rows, its non-zeros only (contacts on different bodies do not
    /// couple: the inverse mass has no entries between bodies): (column, D_kl).
    coupling_start: Vec<usize>,
    coupling: Vec<(usize, f64)>,
    /// D_kk.
    diag: Vec<f64>,
    /// Scratch of a solve: the least normal value of each contact, the share of its force it
    /// takes (see [`Contact::share`]), and its current value.
    target: Vec<f64>,
    share: Vec<f64>,
    values: Vec<Vec3>,
    scatter: Vec<Vec3>,
    response: Vec<Vec3>,
    base: Vec<Vec3>,
    /// Impacts of rigid-impact bodies: their pass, which contacts it took, and its impulses.
    rigid: RigidImpactWorkspace,
}

impl ContactWorkspace {
    /// An empty workspace for contacts that respond as `params` says.
    pub fn new(params: ContactResponse) -> Self {
        ContactWorkspace { params, ..Default::default() }
    }

    /// Sets the contacts in force and prepares their Delassus block (computing inverse-mass
    /// columns not yet cached).
    pub fn set_contacts(&mut self, contacts: &[Contact], solver: &MassSolver, mass_ws: &mut MassSolveWorkspace, n: usize) {
        // A pair that stays in the set keeps its warm start: the set changes at most steps of a
        // moving stack (normals and weights follow the bodies), and solves started from zero
        // there fell short of the force redundant pairs need.
        self.previous_warm.clear();
        self.previous_warm.extend(self.set.contacts.iter().zip(&self.set.warm).map(|(c, &f)| (c.pair(), f)));
        self.set.contacts.clear();
        self.set.contacts.extend_from_slice(contacts);
        self.set.force.resize(contacts.len(), Vec3::zeros());
        self.set.force.iter_mut().for_each(|f| *f = Vec3::zeros());
        self.set.warm.clear();
        self.set.warm.extend(contacts.iter().map(|c| self.previous_warm.get(&c.pair()).copied().unwrap_or_else(Vec3::zeros)));
        self.set.sticking.clear();
        self.set.sticking.resize(contacts.len(), false);
        if self.scatter.len() != n {
            self.scatter = vec![Vec3::zeros(); n];
            self.response = vec![Vec3::zeros(); n];
        }
        for &vertex in contacts.iter().flat_map(|c| &c.vertices) {
            if let std::collections::hash_map::Entry::Vacant(entry) = self.column_slot.entry(vertex) {
                self.scatter[vertex] = Vec3::new(1.0, 0.0, 0.0);
                solver.solve(&self.scatter, &mut self.response, mass_ws);
                self.scatter[vertex] = Vec3::zeros();
                entry.insert(self.column_store.len());
                self.column_store.push(self.response.iter().map(|r| r.x).collect());
            }
        }
        let m = contacts.len();
        self.coupling_start.clear();
        self.coupling.clear();
        self.diag.clear();
        // Each contact's inverse-mass columns, looked up once rather than for every pair.
        self.term_slots.clear();
        for c in contacts {
            let mut slots = [(0.0, 0); 4];
            for (slot, (j, w_j)) in slots.iter_mut().zip(c.terms()) {
                *slot = (w_j, self.column_slot[&j]);
            }
            self.term_slots.push(slots);
        }
        for (k, ck) in contacts.iter().enumerate() {
            self.coupling_start.push(self.coupling.len());
            for (l, terms_l) in self.term_slots.iter().enumerate() {
                let mut d = 0.0;
                for &(w_j, slot) in terms_l.iter().take_while(|(w, _)| *w != 0.0) {
                    let column = &self.column_store[slot];
                    d += w_j * ck.terms().map(|(i, w_i)| w_i * column[i]).sum::<f64>();
                }
                if d != 0.0 {
                    self.coupling.push((l, d));
                }
                if k == l {
                    self.diag.push(d);
                }
            }
        }
        self.coupling_start.push(self.coupling.len());
        self.base.resize(m, Vec3::zeros());
        self.target.resize(m, 0.0);
        self.share.resize(m, 1.0);
    }

    /// Projected Gauss–Seidel on the current contacts, starting from `force`. `base[k]` is the
    /// relative velocity (or acceleration) of contact k without contact forces, `target[k]` the
    /// least normal component allowed; `tangential(k, value_t, f_n, D_kk)` returns the
    /// tangential force that the contact takes given its tangential value without it and its
    /// normal force. Contact k takes `share[k]` of the force that would meet its target. The
    /// contacts' values are kept up to date as each force changes (one sparse row of D per
    /// update).
    fn pgs(&mut self, contacts: &[Contact], tangential: impl Fn(usize, Vec3, f64, f64) -> Vec3) {
        let m = contacts.len();
        // Plain slices, borrowed apart: the sweep below is the collision code's hottest loop on a
        // resting stack, and through `self` every update reloaded each vector's address.
        let values = &mut self.values;
        values.clear();
        values.extend_from_slice(&self.base[..m]);
        let (force, coupling, start) = (&mut self.set.force[..m], &self.coupling[..], &self.coupling_start[..=m]);
        let (diag, target, share) = (&self.diag[..m], &self.target[..m], &self.share[..m]);
        // Row k of D (contact k's couplings): `coupling[start[k]..start[k + 1]]`.
        let row = |k: usize| &coupling[start[k]..start[k + 1]];
        for (l, &f) in force.iter().enumerate() {
            if f != Vec3::zeros() {
                add_row(values, row(l), f);
            }
        }
        for _ in 0..self.params.sweeps {
            let (mut change, mut largest) = (0.0f64, 0.0f64);
            for (k, c) in contacts.iter().enumerate() {
                let n = c.normal;
                let w_kk = diag[k];
                let value = values[k] - force[k] * w_kk;
                let f_n = ((target[k] - n.dot(&value)) / w_kk).max(0.0);
                let value_t = value - n * n.dot(&value);
                let f = (n * f_n + tangential(k, value_t, f_n, w_kk)) * share[k];
                let delta = f - force[k];
                if delta != Vec3::zeros() {
                    add_row(values, row(k), delta);
                }
                // Squared norms: the test below compares their largest (no root per contact).
                change = change.max(delta.norm_squared());
                largest = largest.max(f.norm_squared());
                force[k] = f;
            }
            if change <= self.params.tolerance * self.params.tolerance * largest {
                break;
            }
        }
    }

    /// Adds `M⁻¹ Σ f` to `values` (accelerations or velocities).
    fn apply(&mut self, solver: &MassSolver, mass_ws: &mut MassSolveWorkspace, values: &mut [Vec3]) {
        for (c, f) in self.set.contacts.iter().zip(&self.set.force) {
            for (i, w) in c.terms() {
                self.scatter[i] += f * w;
            }
        }
        solver.solve(&self.scatter, &mut self.response, mass_ws);
        for (v, r) in values.iter_mut().zip(&self.response) {
            *v += r;
        }
        for c in &self.set.contacts {
            for (i, _) in c.terms() {
                self.scatter[i] = Vec3::zeros();
            }
        }
    }

    /// Decides for each contact whether it sticks or slides during the next step, at velocities
    /// `v`: it stays so within the step, so that the friction force is smooth there. A sliding
    /// contact sticks once its slip is below [`STICK_SPEED`], a sticking one slides once above
    /// [`SLIP_SPEED`]. Returns whether any contact changed.
    pub fn classify_friction(&mut self, v: &[Vec3]) -> bool {
        let mut changed = false;
        for (c, sticking) in self.set.contacts.iter().zip(&mut self.set.sticking) {
            let u = c.relative(v);
            let speed = (u - c.normal * c.normal.dot(&u)).norm();
            let stick = if *sticking { speed <= self.params.slip_speed } else { speed <= self.params.stick_speed };
            changed |= stick != *sticking;
            *sticking = stick;
        }
        changed
    }

    /// Contact forces on the closed contacts at state (x, v) with accelerations `a` (every other
    /// force included); adds their effect to `a` and returns their power [W].
    pub fn resting_forces(&mut self, x: &[Vec3], v: &[Vec3], solver: &MassSolver, mass_ws: &mut MassSolveWorkspace, a: &mut [Vec3]) -> f64 {
        if self.set.contacts.is_empty() {
            return 0.0;
        }
        let (omega, zeta) = (self.params.frequency, self.params.damping_ratio);
        for (b, c) in self.base.iter_mut().zip(&self.set.contacts) {
            *b = c.relative(a);
        }
        // Every solve of a step starts from the same forces, so that within the step they are a
        // function of the state: started from the last evaluation's (another stage's), the
        // iteration's unconverged part (redundant pairs between two faces in contact) made them
        // depend on the order of the evaluations, and the error estimate saw it. Started from
        // zero instead, the unconverged part was force missing from redundant pairs: cubes
        // stacked face on face with their edges aligned sank into each other. (Figures:
        // docs/benchmarks.md, session 11.)
        self.set.force.copy_from_slice(&self.set.warm);
        for ((t, w), c) in self.target.iter_mut().zip(&mut self.share).zip(&self.set.contacts) {
            *w = c.share(x);
            // A contact not touching takes no force: holding its gap on the stabilization curve
            // would push a separating pair apart (positive work) or hold one hovering.
            let gap = c.gap(x);
            *t = if c.touch.touches(gap) {
                -2.0 * zeta * omega * c.normal.dot(&c.relative(v)) - omega * omega * gap
            } else {
                f64::NEG_INFINITY
            };
        }
        // The force that would bring the slip to rest at the contact's rate, within its cone: a
        // sticking contact holds within μ_s f_n; a sliding one feels μ_k f_n against its slip,
        // turning smoothly with it (a direction fixed for the step, or the slip's own, would
        // jump inside a step where the slip reverses or passes through zero, and the error
        // estimate would reject the step over and over; figures in docs/benchmarks.md). The slip
        // term and the cone's coefficient are fixed for the solve: computed once, not in every
        // sweep.
        self.friction.clear();
        self.friction.extend(self.set.contacts.iter().zip(&self.set.sticking).map(|(c, &sticking)| {
            let (n, u) = (c.normal, c.relative(v));
            let slip = u - n * n.dot(&u);
            let (limit, rate) = if sticking {
                (c.material.static_friction, self.params.stick_rate)
            } else {
                (c.material.kinetic_friction, self.params.slide_rate)
            };
            (slip * rate, limit)
        }));
        // Moved out so that the closure can read them while the solve writes the forces.
        let contacts = std::mem::take(&mut self.set.contacts);
        let friction = std::mem::take(&mut self.friction);
        let tangential = |k: usize, a_t: Vec3, f_n: f64, w_kk: f64| {
            let (drive, limit) = friction[k];
            within_cone(-(a_t + drive) / w_kk, limit * f_n)
        };
        self.pgs(&contacts, tangential);
        self.set.contacts = contacts;
        self.friction = friction;
        self.apply(solver, mass_ws, a);
        self.set.contacts.iter().zip(&self.set.force).map(|(c, f)| f.dot(&c.relative(v))).sum()
    }

    /// After an accepted step: the next step's resting solves start from the forces of its last
    /// evaluation.
    pub fn accept_step(&mut self) {
        self.set.warm.copy_from_slice(&self.set.force);
    }

    /// The force (or impulse) of the last solve on vertex `i` [N or N·s]: `Σ_k w_ki f_k`.
    pub fn force_on(&self, i: usize) -> Vec3 {
        let mut total = Vec3::zeros();
        for (c, f) in self.set.contacts.iter().zip(&self.set.force) {
            for (j, w) in c.terms() {
                if j == i {
                    total += f * w;
                }
            }
        }
        total
    }

    /// The force (or impulse) of the last solve on each vertex it acts on, `w_i f` summed over
    /// the contacts, appended to `out` as (vertex, force).
    pub fn nodal_forces(&self, out: &mut Vec<(usize, Vec3)>) {
        let start = out.len();
        for (c, f) in self.set.contacts.iter().zip(&self.set.force) {
            if *f != Vec3::zeros() {
                out.extend(c.terms().map(|(i, w)| (i, f * w)));
            }
        }
        out[start..].sort_unstable_by_key(|&(i, _)| i);
        let mut merged = start;
        for k in start..out.len() {
            if merged > start && out[merged - 1].0 == out[k].0 {
                let f = out[k].1;
                out[merged - 1].1 += f;
            } else {
                out[merged] = out[k];
                merged += 1;
            }
        }
        out.truncate(merged);
    }

    /// Impact impulses on the touching contacts at positions `x` and velocities `v`, applied to `v` (the caller
    /// accounts for the kinetic energy they remove). Contacts that separate get no impulse.
    /// Contacts of rigid-impact bodies (with static colliders or with each other) first take
    /// their restitution on those bodies' rigid motion (see `rigid_impact`); the vertex
    /// impulses then only stop what still approaches there.
    pub fn impact_impulses(&mut self, model: &CollisionModel, mass: &Mass, x: &[Vec3], mass_ws: &mut MassSolveWorkspace, v: &mut [Vec3]) {
        if self.set.contacts.is_empty() {
            return;
        }
        for (b, c) in self.base.iter_mut().zip(&self.set.contacts) {
            *b = c.relative(v);
        }
        self.rigid.apply(model, &mass.matrix, &self.set.contacts, x, v);
        for (k, (t, (c, u))) in self.target.iter_mut().zip(self.set.contacts.iter().zip(&self.base)).enumerate() {
            let vn = c.normal.dot(u);
            let e = if -vn > self.params.resting_speed && !self.rigid.handled[k] { c.material.restitution } else { 0.0 };
            // Approaching contacts leave at e times their speed; the others must not approach;
            // those not touching yet take no impulse (continuous detection watches them).
            *t = if c.touch.touches(c.gap(x)) { (-e * vn).max(0.0) } else { f64::NEG_INFINITY };
        }
        if self.rigid.handled.iter().any(|&h| h) {
            for (b, c) in self.base.iter_mut().zip(&self.set.contacts) {
                *b = c.relative(v);
            }
        }
        // An impact starts from no impulse (the last forces are of another kind); every touching
        // contact takes its whole impulse.
        self.set.force.iter_mut().for_each(|f| *f = Vec3::zeros());
        self.share.iter_mut().for_each(|w| *w = 1.0);
        let contacts = std::mem::take(&mut self.set.contacts);
        let tangential = |k: usize, v_t: Vec3, j_n: f64, w_kk: f64| within_cone(-v_t / w_kk, contacts[k].material.kinetic_friction * j_n);
        self.pgs(&contacts, tangential);
        self.set.contacts = contacts;
        self.apply(&mass.solver, mass_ws, v);
        // What the contacts record: both passes' impulses.
        for (f, r) in self.set.force.iter_mut().zip(&self.rigid.impulses) {
            *f += r;
        }
    }
}

/// `values[l] += f D_kl` over the entries `(l, D_kl)` of one row of the Delassus operator.
#[inline(always)]
fn add_row(values: &mut [Vec3], row: &[(usize, f64)], f: Vec3) {
    for &(l, d) in row {
        values[l] += f * d;
    }
}

/// The tangential force (or impulse) `wanted`, shortened to the Coulomb limit `limit` if longer.
fn within_cone(wanted: Vec3, limit: f64) -> Vec3 {
    let norm = wanted.norm();
    if norm > limit {
        wanted * (limit / norm)
    } else {
        wanted
    }
}

impl Persist for ContactSet {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        ar.item(&mut self.contacts)?;
        ar.item(&mut self.force)?;
        ar.item(&mut self.warm)?;
        ar.item(&mut self.sticking)
    }
}

/// The set with everything derived from it: the cached inverse-mass columns (an iterative mass
/// solve computes them to its tolerance from its last warm start, so they are kept as they are
/// rather than computed again), the Delassus block, and the solve's buffers.
impl Persist for ContactWorkspace {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        ar.item(&mut self.set)?;
        ar.map(&mut self.column_slot)?;
        ar.item(&mut self.column_store)?;
        ar.item(&mut self.term_slots)?;
        ar.item(&mut self.coupling_start)?;
        ar.item(&mut self.coupling)?;
        ar.item(&mut self.diag)?;
        ar.item(&mut self.target)?;
        ar.item(&mut self.share)?;
        ar.item(&mut self.values)?;
        ar.item(&mut self.scatter)?;
        ar.item(&mut self.response)?;
        ar.item(&mut self.base)?;
        ar.item(&mut self.friction)?;
        ar.item(&mut self.rigid)
    }
}
