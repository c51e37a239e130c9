//! Impacts on a body's rigid motion: restitution as a stiff body shows it.
//!
//! Vertex impulses through the consistent mass (the paper's response, [`super::ContactWorkspace`])
//! stop the touching vertices only; the rest of the body runs on into them and the body rebounds
//! elastically, so a dropped block bounces higher than `e²` of its drop height whatever `e`
//! says, and a block with `e = 0` still bounces. That is right for soft bodies (a jelly squashes
//! and springs back) but not what a user who models a stiff one means by restitution. A body
//! whose impacts are *rigid* takes its impulses on its six rigid modes instead:
//!
//! - its velocity is split `v = Φα + v_d`, with `Φ_i = [I, −[r_i]×]` the rigid modes about the
//!   centre of mass (`r_i = x_i − c`) and `v_d` M-orthogonal to them (`Φᵀ M v_d = 0`); α is the
//!   centre's velocity V and the angular velocity Ω, from the momentum `p = Σ_j m_j v_j` and
//!   the angular momentum `L = Σ_ij M_ij r_i × v_j` with the inertia
//!   `I = Σ_ij M_ij ((r_i·r_j) I₃ − r_i r_jᵀ)` (exact for the linear field of the consistent mass);
//! - a contact's velocity from the rigid parts is `u = Σ w_i (V + Ω × r_i)`; an impulse f on it
//!   changes V by `s f / m` and Ω by `I⁻¹ (ρ × f)` (s = Σ w_i, ρ = Σ w_i r_i over the body's
//!   vertices), so the contact's 3×3 Delassus block is `Σ_b (s²/m) I₃ − [ρ]× I⁻¹ [ρ]×`;
//! - the impulses (normal `u_n⁺ ≥ −e u_n⁻`, friction within `μ_k j_n`) come from sequential
//!   impulses over the contacts between rigid-impact bodies and static colliders, or between two
//!   rigid-impact bodies; the deformation velocity `v_d` is left as it was.
//!
//! Because `v_d` is M-orthogonal to the rigid modes, the kinetic energy changes only by the
//! rigid part's change; the vertex-impulse pass that follows (with `e = 0` on these contacts)
//! stops whatever deformation still approaches. Newton restitution at several contacts with
//! friction can, in rare configurations, give back more energy than it took; then the pass is
//! solved again with `e = 0`, which only takes energy.

use super::contact::Contact;
use super::contact_material::ImpactResponse;
use super::CollisionModel;
use crate::mass::MassKind;
use crate::mass::MassMatrix;
use crate::{Mat3, Vec3};

/// Sequential-impulse sweeps over the contacts of the rigid pass.
const SWEEPS: usize = 60;
/// A sweep whose largest impulse change is below this fraction of the largest impulse ends it.
const TOLERANCE: f64 = 1e-10;
/// Relative rise of the rigid kinetic energy taken as rounding (e = 1 keeps it exactly).
const ENERGY_ROUNDING: f64 = 1e-9;

/// The rigid part of one body's motion at an impact.
#[derive(Debug, Clone, Copy, Default)]
struct RigidPart {
    mass: f64,
    centre: Vec3,
    inverse_inertia: Mat3,
    inertia: Mat3,
    /// Velocity of the centre and angular velocity before the impact [m/s, rad/s].
    velocity: Vec3,
    angular_velocity: Vec3,
    /// Their changes from the impulses so far.
    delta_velocity: Vec3,
    delta_angular: Vec3,
}

impl RigidPart {
    /// Velocity of the centre and angular velocity, with the impulses' changes so far or not.
    fn motion(&self, with_delta: bool) -> (Vec3, Vec3) {
        if with_delta {
            (self.velocity + self.delta_velocity, self.angular_velocity + self.delta_angular)
        } else {
            (self.velocity, self.angular_velocity)
        }
    }

    fn kinetic_energy(&self, with_delta: bool) -> f64 {
        let (v, w) = self.motion(with_delta);
        0.5 * (self.mass * v.norm_squared() + w.dot(&(self.inertia * w)))
    }
}

/// One contact of the rigid pass: up to two bodies, with the sums that its impulse acts through.
#[derive(Debug, Clone, Copy)]
struct RigidContact {
    /// Index into the workspace's contact list (and the caller's).
    contact: usize,
    /// The bodies (second `usize::MAX` when one) with s = Σ w_i and ρ = Σ w_i r_i over each.
    bodies: [(usize, f64, Vec3); 2],
    /// The Delassus block and the least normal velocity allowed after the impact.
    block: Mat3,
    target: f64,
    impulse: Vec3,
}

/// Scratch of the rigid pass, kept between impacts.
#[derive(Debug, Default)]
pub struct RigidImpactWorkspace {
    parts: Vec<RigidPart>,
    /// Whether each body's rigid part was computed for the current impact.
    ready: Vec<bool>,
    active: Vec<RigidContact>,
    /// Whether the last pass took each contact.
    pub handled: Vec<bool>,
    /// The impulse of the last pass on each contact [N·s] (zero on those it did not take).
    pub impulses: Vec<Vec3>,
}

impl RigidImpactWorkspace {
    /// Applies rigid-mode impulses to the touching contacts (positions `x`, velocities `v`) that
    /// join rigid-impact bodies to static colliders or to each other; marks those in `handled`
    /// and sets each one's impulse in `impulses`. Approaches slower than [`RESTING_SPEED`] are
    /// inelastic, as for vertex impulses.
    pub fn apply(&mut self, model: &CollisionModel, mass: &MassMatrix, contacts: &[Contact], x: &[Vec3], v: &mut [Vec3]) {
        let rigid_body = |vertex: usize| {
            let b = model.body_of_vertex(vertex);
            (model.bodies[b].contact.impact == ImpactResponse::Rigid).then_some(b)
        };
        self.parts.resize(model.bodies.len(), RigidPart::default());
        self.ready.clear();
        self.ready.resize(model.bodies.len(), false);
        self.active.clear();
        self.handled.clear();
        self.handled.resize(contacts.len(), false);
        self.impulses.clear();
        self.impulses.resize(contacts.len(), Vec3::zeros());
        for (k, c) in contacts.iter().enumerate() {
            if !c.touch.touches(c.gap(x)) {
                continue;
            }
            let mut bodies = [(usize::MAX, 0.0, Vec3::zeros()); 2];
            let mut all_rigid = true;
            for (i, _) in c.terms() {
                match rigid_body(i) {
                    Some(b) if bodies[0].0 == usize::MAX || bodies[0].0 == b => bodies[0].0 = b,
                    Some(b) if bodies[1].0 == usize::MAX || bodies[1].0 == b => bodies[1].0 = b,
                    _ => all_rigid = false,
                }
            }
            // A contact within one body has no rigid answer: rigid motion keeps its distances.
            let pair = c.terms().count() > 1;
            if !all_rigid || (pair && bodies[1].0 == usize::MAX) {
                continue;
            }
            for &(b, _, _) in &bodies {
                if b != usize::MAX && !self.ready[b] {
                    self.parts[b] = rigid_part(model, mass, b, x, v);
                    self.ready[b] = true;
                }
            }
            for (i, w) in c.terms() {
                let b = model.body_of_vertex(i);
                let slot = if bodies[0].0 == b { &mut bodies[0] } else { &mut bodies[1] };
                slot.1 += w;
                slot.2 += (x[i] - self.parts[b].centre) * w;
            }
            let mut block = Mat3::zeros();
            for &(b, s, rho) in bodies.iter().filter(|s| s.0 != usize::MAX) {
                let p = &self.parts[b];
                let cross = rho.cross_matrix();
                block += Mat3::identity() * (s * s / p.mass) - cross * p.inverse_inertia * cross;
            }
            self.active.push(RigidContact { contact: k, bodies, block, target: 0.0, impulse: Vec3::zeros() });
            self.handled[k] = true;
        }
        if self.active.is_empty() {
            return;
        }
        for a in &mut self.active {
            let c = &contacts[a.contact];
            let vn = c.normal.dot(&rigid_velocity(&self.parts, a, false));
            let e = if -vn > model.response.resting_speed { c.material.restitution } else { 0.0 };
            a.target = (-e * vn).max(0.0);
        }
        let before: f64 = self.touched_parts().map(|p| p.kinetic_energy(false)).sum();
        self.solve(contacts);
        let after: f64 = self.touched_parts().map(|p| p.kinetic_energy(true)).sum();
        if after > before * (1.0 + ENERGY_ROUNDING) {
            // Newton restitution gave energy back (see the module documentation): inelastic.
            for a in &mut self.active {
                a.target = 0.0;
                a.impulse = Vec3::zeros();
            }
            self.parts.iter_mut().for_each(|p| (p.delta_velocity, p.delta_angular) = (Vec3::zeros(), Vec3::zeros()));
            self.solve(contacts);
        }
        for a in &self.active {
            self.impulses[a.contact] = a.impulse;
        }
        for (b, part) in self.parts.iter().enumerate() {
            if self.ready[b] {
                for i in model.bodies[b].vertices.clone() {
                    v[i] += part.delta_velocity + part.delta_angular.cross(&(x[i] - part.centre));
                }
            }
        }
    }

    fn touched_parts(&self) -> impl Iterator<Item = &RigidPart> {
        self.parts.iter().zip(&self.ready).filter(|(_, &r)| r).map(|(p, _)| p)
    }

    /// Sequential impulses: per contact the normal impulse towards its target (never pulling),
    /// then the tangential impulse towards zero slip (a 2×2 solve in the tangent plane),
    /// shortened to the kinetic friction cone.
    fn solve(&mut self, contacts: &[Contact]) {
        for _ in 0..SWEEPS {
            let (mut change, mut largest) = (0.0f64, 0.0f64);
            for k in 0..self.active.len() {
                let a = self.active[k];
                let c = &contacts[a.contact];
                let n = c.normal;
                let u = rigid_velocity(&self.parts, &a, true);
                let k_nn = n.dot(&(a.block * n));
                if k_nn <= 0.0 {
                    continue;
                }
                let j_n = (a.impulse.dot(&n) + (a.target - n.dot(&u)) / k_nn).max(0.0);
                let mut impulse = a.impulse + n * (j_n - a.impulse.dot(&n));
                // The slip after the normal change, then the tangential change that stops it.
                let slip = {
                    let u = u + a.block * (impulse - a.impulse);
                    u - n * n.dot(&u)
                };
                let t1 = if n.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
                let t1 = (t1 - n * n.dot(&t1)).normalize();
                let t2 = n.cross(&t1);
                let (k11, k12, k22) = (t1.dot(&(a.block * t1)), t1.dot(&(a.block * t2)), t2.dot(&(a.block * t2)));
                let det = k11 * k22 - k12 * k12;
                if det > 0.0 {
                    let (r1, r2) = (-slip.dot(&t1), -slip.dot(&t2));
                    let (d1, d2) = ((k22 * r1 - k12 * r2) / det, (k11 * r2 - k12 * r1) / det);
                    let tangential = impulse - n * n.dot(&impulse) + t1 * d1 + t2 * d2;
                    let limit = c.material.kinetic_friction * j_n;
                    let norm = tangential.norm();
                    let tangential = if norm > limit { tangential * (limit / norm) } else { tangential };
                    impulse = n * j_n + tangential;
                }
                let delta = impulse - a.impulse;
                for &(b, s, rho) in a.bodies.iter().filter(|s| s.0 != usize::MAX) {
                    let p = &mut self.parts[b];
                    p.delta_velocity += delta * (s / p.mass);
                    p.delta_angular += p.inverse_inertia * rho.cross(&delta);
                }
                self.active[k].impulse = impulse;
                change = change.max(delta.norm());
                largest = largest.max(impulse.norm());
            }
            if change <= TOLERANCE * largest {
                break;
            }
        }
    }
}

/// A contact's velocity from the rigid parts of its bodies (with the changes so far, or not):
/// `Σ_b s_b V_b + Ω_b × ρ_b`.
fn rigid_velocity(parts: &[RigidPart], a: &RigidContact, with_delta: bool) -> Vec3 {
    let mut u = Vec3::zeros();
    for &(b, s, rho) in a.bodies.iter().filter(|s| s.0 != usize::MAX) {
        let (v, w) = parts[b].motion(with_delta);
        u += v * s + w.cross(&rho);
    }
    u
}

/// The mass, centre, inertia and rigid velocity of body b at positions x and velocities v.
fn rigid_part(model: &CollisionModel, mass_matrix: &MassMatrix, b: usize, x: &[Vec3], v: &[Vec3]) -> RigidPart {
    let range = model.bodies[b].vertices.clone();
    let lumped = &mass_matrix.lumped[range.clone()];
    let mass: f64 = lumped.iter().sum();
    let centre = range.clone().zip(lumped).map(|(i, m)| x[i] * *m).sum::<Vec3>() / mass;
    let momentum: Vec3 = range.clone().zip(lumped).map(|(i, m)| v[i] * *m).sum();
    let (mut inertia, mut angular_momentum) = (Mat3::zeros(), Vec3::zeros());
    // Entries M_ij of the body's rows (the bodies do not couple); the lumped matrix is diagonal.
    let mut entry = |i: usize, j: usize, m: f64| {
        let (ri, rj) = (x[i] - centre, x[j] - centre);
        inertia += (Mat3::identity() * ri.dot(&rj) - ri * rj.transpose()) * m;
        angular_momentum += ri.cross(&v[j]) * m;
    };
    for i in range {
        match mass_matrix.kind {
            MassKind::Consistent => {
                for e in mass_matrix.row_start[i]..mass_matrix.row_start[i + 1] {
                    entry(i, mass_matrix.col[e], mass_matrix.val[e]);
                }
            }
            MassKind::Lumped => entry(i, i, mass_matrix.lumped[i]),
        }
    }
    // Symmetric in exact arithmetic; symmetrize so that the energy form is exact.
    let inertia = (inertia + inertia.transpose()) * 0.5;
    let inverse_inertia = inertia.try_inverse().unwrap_or_else(Mat3::zeros);
    RigidPart {
        mass,
        centre,
        inverse_inertia,
        inertia,
        velocity: momentum / mass,
        angular_velocity: inverse_inertia * angular_momentum,
        delta_velocity: Vec3::zeros(),
        delta_angular: Vec3::zeros(),
    }
}

/// What a pass leaves for its caller (the rest is computed anew by every pass).
impl crate::checkpoint::Persist for RigidImpactWorkspace {
    fn persist(&mut self, ar: &mut crate::checkpoint::Archive<'_>) -> crate::error::Result<()> {
        ar.item(&mut self.handled)?;
        ar.item(&mut self.impulses)
    }
}
