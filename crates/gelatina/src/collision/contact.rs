//! Contact response against static colliders (DESIGN §9): impulses through the mass matrix at
//! impacts, and unilateral constraint forces with Coulomb friction while contacts stay closed.
//!
//! A contact is a free surface vertex i on a plane (normal n). The mass is scalar per
//! coordinate, so a force f on vertex i changes the acceleration of vertex j by `W_ji f` with
//! `W = M_ff⁻¹`: the Delassus operator of the contacts is the block of W among their vertices
//! (each column computed once by a mass solve and cached). Both levels are solved together for
//! all contacts by projected Gauss–Seidel, a small complementarity problem:
//!
//! - impacts (velocities): `j_n ≥ 0`, `v_n⁺ ≥ −e v_n⁻` (e = 0 below `RESTING_SPEED`), tangential
//!   impulse towards zero slip within `μ_k j_n`; then `Δv = M⁻¹ Σ j`;
//! - closed contacts (accelerations): `f_n ≥ 0`, `a_n + 2ζω ġ + ω² g ≥ 0` (drift stabilized as for
//!   bilateral constraints), complementary; sliding contacts feel `μ_k f_n` against their slip,
//!   sticking ones a tangential force within `μ_s f_n` that drives the slip to zero; then
//!   `Δa = M⁻¹ Σ f`. A contact that would pull gets `f_n = 0`: it is released.

use std::collections::HashMap;

use super::plane::PlaneCollider;
use crate::mass::{MassSolveWorkspace, MassSolver};
use crate::Vec3;

/// Sweeps of projected Gauss–Seidel over the contacts.
pub const PGS_SWEEPS: usize = 40;
/// A sweep whose largest change of force (or impulse) is below this fraction of the largest
/// value ends the iteration early.
const PGS_TOLERANCE: f64 = 1e-10;
/// Normal approach speed [m/s] below which an impact is perfectly inelastic: slow contacts come
/// to rest instead of bouncing forever with ever smaller bounces (Zeno).
pub const RESTING_SPEED: f64 = 0.1;
/// A touching vertex approaching its collider faster than this [m/s] gets an impulse (inelastic
/// below [`RESTING_SPEED`]): contact forces alone would stop it only over the stabilization
/// time, about a millimetre deep at 0.1 m/s.
pub const APPROACH_SPEED: f64 = 1e-3;
/// Slip speed [m/s] below which a closed contact is sticking (static friction).
pub const STICK_SPEED: f64 = 1e-4;
/// Rate [1/s] at which a sticking contact's slip is driven to zero.
pub const STICK_RATE: f64 = 50.0;
/// Drift stabilization of closed contacts: ω [rad/s] and ζ, as `Baumgarte::default`.
pub const CONTACT_FREQUENCY: f64 = 50.0;
/// See [`CONTACT_FREQUENCY`].
pub const CONTACT_DAMPING_RATIO: f64 = 1.0;

/// What a contact touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactSource {
    /// A plane collider (its index).
    Plane(usize),
    /// A face of a triangle-mesh obstacle.
    Obstacle {
        /// The obstacle's index.
        obstacle: usize,
        /// The face's index.
        face: usize,
    },
}

/// A free surface vertex touching a collider, with the collider's tangent plane there (fixed
/// for the step: the plane itself, or the obstacle face's plane at the nearest point).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Global vertex index.
    pub vertex: usize,
    /// What it touches.
    pub source: ContactSource,
    /// The tangent plane and the combined contact material.
    pub surface: PlaneCollider,
}

impl Contact {
    /// Whether two contacts are the same pair.
    pub fn same_pair(&self, other: &Contact) -> bool {
        self.vertex == other.vertex && self.source == other.source
    }
}

/// Scratch of the contact solves, and the cached columns of the inverse mass.
#[derive(Debug, Default)]
pub struct ContactWorkspace {
    /// The contacts in force (closed at the start of the current step).
    pub contacts: Vec<Contact>,
    /// Force (or, after an impact, impulse) of each contact from the last solve [N or N·s].
    pub force: Vec<Vec3>,
    columns: HashMap<usize, Vec<f64>>,
    w: Vec<f64>,
    scatter: Vec<Vec3>,
    response: Vec<Vec3>,
    base: Vec<Vec3>,
}

impl ContactWorkspace {
    /// Sets the contacts in force and prepares their Delassus block (computing inverse-mass
    /// columns not yet cached).
    pub fn set_contacts(&mut self, contacts: &[Contact], solver: &MassSolver, mass_ws: &mut MassSolveWorkspace, n: usize) {
        self.contacts.clear();
        self.contacts.extend_from_slice(contacts);
        self.force.resize(contacts.len(), Vec3::zeros());
        self.force.iter_mut().for_each(|f| *f = Vec3::zeros());
        if self.scatter.len() != n {
            self.scatter = vec![Vec3::zeros(); n];
            self.response = vec![Vec3::zeros(); n];
        }
        for c in contacts {
            if !self.columns.contains_key(&c.vertex) {
                self.scatter[c.vertex] = Vec3::new(1.0, 0.0, 0.0);
                solver.solve(&self.scatter, &mut self.response, mass_ws);
                self.scatter[c.vertex] = Vec3::zeros();
                self.columns.insert(c.vertex, self.response.iter().map(|r| r.x).collect());
            }
        }
        let m = contacts.len();
        self.w.resize(m * m, 0.0);
        for (k, ck) in contacts.iter().enumerate() {
            let column = &self.columns[&ck.vertex];
            for (l, cl) in contacts.iter().enumerate() {
                self.w[k * m + l] = column[cl.vertex];
            }
        }
        self.base.resize(m, Vec3::zeros());
    }

    /// `Σ_{l≠k} W_kl f_l`: what the other `m − 1` contacts' forces do at contact k.
    fn coupled(&self, m: usize, k: usize) -> Vec3 {
        let mut sum = Vec3::zeros();
        for l in (0..m).filter(|&l| l != k) {
            sum += self.force[l] * self.w[k * m + l];
        }
        sum
    }

    /// Projected Gauss–Seidel on the current contacts. `base[k]` is the velocity (or
    /// acceleration) of contact k's vertex without contact forces; `target_n(k)` the least normal
    /// component allowed; `tangential(k, value)` returns the tangential force that the contact
    /// takes given its tangential value without it and its normal force.
    fn pgs(&mut self, contacts: &[Contact], target_n: &dyn Fn(usize) -> f64, tangential: &dyn Fn(usize, Vec3, f64, f64) -> Vec3) {
        let m = contacts.len();
        for _ in 0..PGS_SWEEPS {
            let (mut change, mut largest) = (0.0f64, 0.0f64);
            for (k, c) in contacts.iter().enumerate() {
                let n = c.surface.normal;
                let w_kk = self.w[k * m + k];
                let value = self.base[k] + self.coupled(m, k);
                let f_n = ((target_n(k) - n.dot(&value)) / w_kk).max(0.0);
                let value_t = value - n * n.dot(&value);
                let f = n * f_n + tangential(k, value_t, f_n, w_kk);
                change = change.max((f - self.force[k]).norm());
                largest = largest.max(f.norm());
                self.force[k] = f;
            }
            if change <= PGS_TOLERANCE * largest {
                break;
            }
        }
    }

    /// Adds `M⁻¹ Σ f` to `values` (accelerations or velocities).
    fn apply(&mut self, solver: &MassSolver, mass_ws: &mut MassSolveWorkspace, values: &mut [Vec3]) {
        for (c, f) in self.contacts.iter().zip(&self.force) {
            self.scatter[c.vertex] += f;
        }
        solver.solve(&self.scatter, &mut self.response, mass_ws);
        for (v, r) in values.iter_mut().zip(&self.response) {
            *v += r;
        }
        for c in &self.contacts {
            self.scatter[c.vertex] = Vec3::zeros();
        }
    }

    /// Contact forces on the closed contacts at state (x, v) with accelerations `a` (every other
    /// force included); adds their effect to `a` and returns their power [W].
    pub fn resting_forces(&mut self, x: &[Vec3], v: &[Vec3], solver: &MassSolver, mass_ws: &mut MassSolveWorkspace, a: &mut [Vec3]) -> f64 {
        if self.contacts.is_empty() {
            return 0.0;
        }
        let (omega, zeta) = (CONTACT_FREQUENCY, CONTACT_DAMPING_RATIO);
        for (b, c) in self.base.iter_mut().zip(&self.contacts) {
            *b = a[c.vertex];
        }
        // Moved out so that the closures can read them while the solve writes the forces.
        let contacts = std::mem::take(&mut self.contacts);
        let target = |k: usize| {
            let c = contacts[k];
            let (g, g_dot) = (c.surface.gap(x[c.vertex]), c.surface.normal.dot(&v[c.vertex]));
            -2.0 * zeta * omega * g_dot - omega * omega * g
        };
        let tangential = |k: usize, a_t: Vec3, f_n: f64, w_kk: f64| {
            let c = contacts[k];
            let n = c.surface.normal;
            let slip = v[c.vertex] - n * n.dot(&v[c.vertex]);
            let speed = slip.norm();
            if speed > STICK_SPEED {
                -slip * (c.surface.material.kinetic_friction * f_n / speed)
            } else {
                // The force that would bring the slip to rest at STICK_RATE, within the cone.
                within_cone(-(a_t + slip * STICK_RATE) / w_kk, c.surface.material.static_friction * f_n)
            }
        };
        self.pgs(&contacts, &target, &tangential);
        self.contacts = contacts;
        self.apply(solver, mass_ws, a);
        self.contacts.iter().zip(&self.force).map(|(c, f)| f.dot(&v[c.vertex])).sum()
    }

    /// Impact impulses on the closed contacts at velocities `v`, applied to `v` (the caller
    /// accounts for the kinetic energy they remove). Contacts that separate get no impulse.
    pub fn impact_impulses(&mut self, solver: &MassSolver, mass_ws: &mut MassSolveWorkspace, v: &mut [Vec3]) {
        if self.contacts.is_empty() {
            return;
        }
        for (b, c) in self.base.iter_mut().zip(&self.contacts) {
            *b = v[c.vertex];
        }
        let contacts = std::mem::take(&mut self.contacts);
        let before: Vec<f64> = contacts.iter().map(|c| c.surface.normal.dot(&v[c.vertex])).collect();
        let target = |k: usize| {
            let vn = before[k];
            let e = if -vn > RESTING_SPEED { contacts[k].surface.material.restitution } else { 0.0 };
            // Approaching contacts leave at e times their speed; the others must not approach.
            (-e * vn).max(0.0)
        };
        let tangential =
            |k: usize, v_t: Vec3, j_n: f64, w_kk: f64| within_cone(-v_t / w_kk, contacts[k].surface.material.kinetic_friction * j_n);
        self.pgs(&contacts, &target, &tangential);
        self.contacts = contacts;
        self.apply(solver, mass_ws, v);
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
