//! The incremental potential of one implicit stage (docs/physics.md §8.4):
//!
//! ```text
//! Φ(x) = ½ |x − x̂|²_M / τ² + Ψ(x) − f_gᵀx + τ R(v(x)) + Σ loads + κ Σ b(d(x)),
//! v(x) = (x − x_b)/τ + v_o
//! ```
//!
//! Ψ the elastic energy; R the Rayleigh function of viscosity and of the linear drag and the
//! springs' dampers (viscosity with the geometry of the stage's start: a potential exists and it
//! is first-order consistent); point forces at the stage's time and springs at their anchors'
//! positions; quadratic drag and user callbacks at the stage's start state, constant over the
//! stage (lagged: they have no potential, and the callbacks no Jacobian); `b` the clamped log
//! barrier on each colliding vertex's distance to each plane collider and to the nearest face of
//! each obstacle mesh, and Coulomb friction
//! against the planes as a dissipation potential (`τ μ λ f₀(|v_T|)`, IPC's smoothed friction with
//! the normal force λ lagged at the stage's start), and the constraints: hard ones by an
//! augmented Lagrangian `Σ λ_r h_r + ½ ρ_r h_r²` (the stepper updates λ until h vanishes),
//! compliant ones as their spring energy `½ h²/α`. Its stationarity is
//! `M (x − x̂)/τ² = f(x, v(x))`. Eliminated vertices stay where the stage put them.

use super::surface_contact::{add_pair_blocks, PairFriction, SurfaceContact};
use crate::checkpoint::{Archive, Persist};
use crate::collision::{ccd, point_triangle, Aabb, CcdOptions, ContactMaterial, Obstacle, PairKind};
use crate::constraint::Row;
use crate::dynamics::Powers;
use crate::force::{
    corner_blocks, has_lane_blocks, tet_blocks_lanes, viscous_derivative, ForceKernel, ForceTet, LaggedViscosity, LaneBlocks,
};
use rayon::prelude::*;

use crate::integrator::{minimize, Blocks, IncrementalPotential, NewtonMatrix, NewtonStats, NewtonWorkspace, SharedBlocks, StageFailure};
use crate::material::{cofactor, Hyperelastic, Mat9, Material};
use crate::model::Model;
use crate::{Mat3, Vec3};
use pulp::{Simd, WithSimd};
use std::ops::Range;

/// The barrier acts within this distance of a plane, relative to the model's size: far below
/// anything visible, far above rounding.
pub const BARRIER_DISTANCE_RELATIVE: f64 = 1e-3;
/// The barrier's stiffness of a vertex is this many times its weight per barrier distance
/// (m_i max(|g|, 9.81 m/s²) / d̂): a resting vertex sits 2 % of d̂ inside the band, and one
/// arriving at 3 m/s on a 1 m model stops at about 0.4 d̂.
pub const BARRIER_STIFFNESS: f64 = 1e3;
/// The acceleration that sets the barrier's stiffness when gravity is weaker [m/s²].
const BARRIER_REFERENCE_ACCELERATION: f64 = 9.81;
/// A hard constraint row's augmented-Lagrangian penalty starts at this many times its
/// heaviest vertex's inertia term m/τ²: stiff against the motion, mild on the conditioning.
pub const AL_PENALTY: f64 = 1e4;
/// The penalty grows by this factor when an update shrinks a row's violation too little.
const AL_PENALTY_GROWTH: f64 = 10.0;
/// Below this tangential speed friction is smoothed from zero to Coulomb's μλ (IPC's ε_v): a
/// sticking contact creeps at most this fast [m/s].
pub const FRICTION_SLIP_SPEED: f64 = 1e-3;

/// The most vertex–collider contacts `model` can have at once: every colliding vertex with
/// every plane and obstacle.
pub(crate) fn vertex_colliders(model: &Model) -> usize {
    model.collision.vertices.len() * (model.collision.planes.len() + model.collision.obstacles.len())
}

/// The barrier's reach d̂ for `model` [m]: [`BARRIER_DISTANCE_RELATIVE`] of its size.
/// Within one body's surface the rest shape may already hold primitives closer than that (a
/// fine mesh's thin feature): d̂ is then this fraction of the closest such pair, so that no
/// pair starts in the band.
pub const REST_SELF_GAP_FRACTION: f64 = 0.5;

/// The barrier's reach d̂ for `model` [m]: [`BARRIER_DISTANCE_RELATIVE`] of its size, or less
/// where a surface comes that close to itself at rest ([`REST_SELF_GAP_FRACTION`]).
pub(crate) fn barrier_distance(model: &Model) -> f64 {
    let d_hat = BARRIER_DISTANCE_RELATIVE * crate::model::extent(&model.mesh.vertex_rest_x);
    match super::surface_contact::rest_self_gap(&model.collision, &model.mesh.vertex_rest_x, d_hat) {
        Some(gap) => d_hat.min(REST_SELF_GAP_FRACTION * gap),
        None => d_hat,
    }
}

/// The distance from `p` to the nearest face of `obstacle` within `reach`, and the unit
/// direction from that face's closest point to `p`; None beyond `reach`.
fn obstacle_gap(obstacle: &Obstacle, p: Vec3, reach: f64) -> Option<(f64, Vec3)> {
    let (face, _) = obstacle.nearest_face(p, reach)?;
    let [a, b, c] = obstacle.corners(face);
    let (d2, w) = point_triangle(p, a, b, c);
    let closest = a * w[0] + b * w[1] + c * w[2];
    let d = d2.sqrt();
    Some((d, if d > 0.0 { (p - closest) / d } else { Vec3::zeros() }))
}

/// IPC's friction mollifier f₁(y) = f₀'(y): 2y/ε − y²/ε² below ε, 1 above.
#[inline]
fn friction_mollifier(y: f64, eps: f64) -> f64 {
    if y >= eps {
        1.0
    } else {
        2.0 * y / eps - y * y / (eps * eps)
    }
}

/// The curvature Newton's matrix gives friction along the slip, over μλ/τ (IPC's smoothed
/// friction in the slip speed y, with `ratio` = f₁(y)/y). The exact one, f₁'(y), is zero once
/// sliding (y ≥ ε_v): right for a contact that slides on, and Newton converges quadratically;
/// but a contact that must stop within the stage is then predicted to slide on by about
/// μλτ²/m, far past the sticking band ε_v τ, and Newton zigzags across the stop. A contact
/// whose slip reversed between two of Newton's iterations gets `weight` 1 on f₁(y)/y
/// (≥ f₁'(y), f₁ being concave: the model then lies above the potential and a step lands on
/// the stop instead of crossing it), relaxing to the exact curvature while it no longer
/// reverses (the majorizer alone converges only linearly, slowly for a contact that barely
/// slides).
#[inline]
fn slip_curvature(y: f64, ratio: f64, weight: f64) -> f64 {
    if y < FRICTION_SLIP_SPEED {
        2.0 / FRICTION_SLIP_SPEED - 2.0 * y / (FRICTION_SLIP_SPEED * FRICTION_SLIP_SPEED)
    } else {
        weight * ratio
    }
}

/// One lagged contact's friction and damping at the relative velocity of its contact points.
struct Dissipation {
    /// D/τ = μλ f₀(|u_T|) + ½ η u_n² [W].
    potential: f64,
    /// −∂(D/τ)/∂u [N]: the force on the relative motion.
    force: Vec3,
    /// The tangential relative velocity u_T [m/s].
    slip: Vec3,
    /// |u_T| [m/s].
    y: f64,
    /// f₁(y)/y, with its limit 2/ε_v at y = 0 [s/m].
    ratio: f64,
}

impl Dissipation {
    fn at(rel: Vec3, normal: Vec3, bound: f64, damping: f64) -> Dissipation {
        let rel_n = normal.dot(&rel);
        let slip = rel - normal * rel_n;
        let y = slip.norm();
        let ratio = if y > 0.0 { friction_mollifier(y, FRICTION_SLIP_SPEED) / y } else { 2.0 / FRICTION_SLIP_SPEED };
        Dissipation {
            potential: bound * friction_potential(y, FRICTION_SLIP_SPEED) + 0.5 * damping * rel_n * rel_n,
            force: -slip * (bound * ratio) - normal * (damping * rel_n),
            slip,
            y,
            ratio,
        }
    }

    /// Newton's block for the relative motion (τ D's curvature in position, u = Δx/τ), the
    /// slip's curvature weighted by `weight` (see `slip_curvature`).
    fn block(&self, normal: Vec3, bound: f64, damping: f64, tau: f64, weight: f64) -> Mat3 {
        let normal_part = normal * normal.transpose();
        let unit = if self.y > 0.0 { self.slip / self.y } else { Vec3::zeros() };
        let along = unit * unit.transpose();
        let c = slip_curvature(self.y, self.ratio, weight);
        (along * c + (Mat3::identity() - normal_part - along) * self.ratio) * (bound / tau) + normal_part * (damping / tau)
    }
}

/// f₀(y) = ∫ f₁: −y³/(3ε²) + y²/ε + ε/3 below ε, y above.
#[inline]
fn friction_potential(y: f64, eps: f64) -> f64 {
    if y >= eps {
        y
    } else {
        -y * y * y / (3.0 * eps * eps) + y * y / eps + eps / 3.0
    }
}

/// A vertex touching a plane at a stage's start, with its lagged Coulomb bound.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FrictionContact {
    pub vertex: usize,
    pub normal: Vec3,
    /// μ λ [N]: kinetic friction coefficient times the barrier's normal force at the start.
    pub bound: f64,
    /// η [N·s/m]: the contact's damping of its normal velocity (see [`contact_damping`]).
    pub damping: f64,
}

/// The damping ratio ζ of a contact whose restitution is e: a damped spring's rebound
/// `e = exp(−ζπ/√(1 − ζ²))` solved for ζ (e = 0: critical, 1; e = 1: none).
pub(crate) fn damping_ratio(restitution: f64) -> f64 {
    if restitution <= 0.0 {
        return 1.0;
    }
    let l = restitution.min(1.0).ln();
    -l / (std::f64::consts::PI * std::f64::consts::PI + l * l).sqrt()
}

/// A barrier contact's damping η = 2ζ√(k m) [N·s/m]: the barrier is a spring of stiffness
/// k = κ b''(d) on a mass m, undamped by itself — a body landing on it would bounce on the band
/// for ever (backward Euler's numerical damping hides that; an error-controlled method
/// resolves every rebound). Damped at the ratio its restitution e asks for, it comes to rest as
/// the impulse response does. Lagged like friction: η and the normal from the stage's start.
pub(crate) fn contact_damping(restitution: f64, stiffness: f64, mass: f64) -> f64 {
    2.0 * damping_ratio(restitution) * (stiffness.max(0.0) * mass).sqrt()
}

/// Each friction contact's slip at the last assembly of Newton's matrix, and the weight its
/// slip curvature gives the majorizing curvature (see `slip_curvature`).
#[derive(Debug, Clone, Default)]
pub(crate) struct SlipHistory {
    slip: Vec<(Vec3, f64)>,
}

/// A contact whose slip kept its direction since the last assembly keeps this fraction of its
/// weight on the majorizing curvature: it relaxes towards the exact one (quadratic convergence
/// for a contact that slides on) unless it reverses again.
const SLIP_WEIGHT_DECAY: f64 = 0.25;

impl SlipHistory {
    /// Room for `count` contacts before any allocation.
    fn with_capacity(count: usize) -> SlipHistory {
        SlipHistory { slip: Vec::with_capacity(count) }
    }

    /// Forgets every contact; the stage has `count`.
    fn reset(&mut self, count: usize) {
        self.slip.clear();
        self.slip.resize(count, (Vec3::zeros(), 0.0));
    }

    /// Records contact k's slip `u` (3-D) at an assembly; the weight in [0, 1] of the
    /// majorizing curvature: 1 when the slip just reversed, decaying while it does not.
    fn weight(&mut self, k: usize, u: Vec3) -> f64 {
        let (previous, weight) = &mut self.slip[k];
        let sliding = |w: &Vec3| w.norm() >= FRICTION_SLIP_SPEED;
        *weight = if sliding(previous) && sliding(&u) && previous.dot(&u) < 0.0 { 1.0 } else { *weight * SLIP_WEIGHT_DECAY };
        *previous = u;
        *weight
    }
}

/// The clamped log barrier `b(d) = −(d − d̂)² ln(d/d̂)` for 0 < d < d̂ (zero beyond), with its
/// first and second derivatives.
#[inline]
pub fn barrier(d: f64, d_hat: f64) -> (f64, f64, f64) {
    if d >= d_hat {
        return (0.0, 0.0, 0.0);
    }
    let (g, l) = (d - d_hat, (d / d_hat).ln());
    (-g * g * l, -2.0 * g * l - g * g / d, -2.0 * l - 4.0 * g / d + g * g / (d * d))
}

/// What a stage minimizes over: its target and velocity map, all of shape (vertex_count, 3).
pub(crate) struct Stage {
    /// Time at the stage's end [s].
    pub t: f64,
    /// Start of the step (for paths).
    pub t_ref: f64,
    /// Φ's time scale τ [s].
    pub tau: f64,
    /// Inertial target x̂ [m].
    pub x_hat: Vec<Vec3>,
    /// `v(x) = (x − x_base)/τ + v_offset`.
    pub x_base: Vec<Vec3>,
    /// See `x_base` [m/s].
    pub v_offset: Vec<Vec3>,
    /// Positions and velocities at the stage's start: viscosity's geometry, lagged forces.
    pub x_start: Vec<Vec3>,
    /// See `x_start`.
    pub v_start: Vec<Vec3>,
    /// Lagged forces (quadratic drag, callbacks) at the stage's start [N].
    pub lagged: Vec<Vec3>,
    /// Their power at the start [W]: (drag, other).
    pub lagged_power: (f64, f64),
    /// Contacts with friction, from the stage's start (capacity for every vertex and plane).
    pub friction: Vec<FrictionContact>,
    /// Pairs of surfaces touching at the stage's start, with friction.
    pub pair_friction: Vec<PairFriction>,
    /// A static solve: no inertia and no rates (viscosity, drag, dampers), loads scaled by
    /// `load_scale`, and `regularization · M` [1/s²] added to Newton's matrix only (it keeps
    /// the matrix definite along free rigid motions; the minimizer is Φ's).
    pub statics: Option<Statics>,
}

/// What a static solve changes in a stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Statics {
    /// Fraction of the external loads applied (load stepping).
    pub load_scale: f64,
    /// Weight of the mass matrix in Newton's matrix [1/s²].
    pub regularization: f64,
}

impl Stage {
    pub fn new(n: usize) -> Stage {
        let z = || vec![Vec3::zeros(); n];
        Stage {
            t: 0.0,
            t_ref: 0.0,
            tau: 1.0,
            x_hat: z(),
            x_base: z(),
            v_offset: z(),
            x_start: z(),
            v_start: z(),
            lagged: z(),
            lagged_power: (0.0, 0.0),
            friction: Vec::new(),
            pair_friction: Vec::new(),
            statics: None,
        }
    }

    /// The velocity the stage implies at vertex i for position `x`.
    #[inline]
    pub fn velocity(&self, i: usize, x: Vec3) -> Vec3 {
        (x - self.x_base[i]) / self.tau + self.v_offset[i]
    }
}

/// Where each tet's and each mass entry's blocks go in Newton's matrix, and the scratch of
/// an evaluation; sized once per model.
pub(crate) struct PotentialWorkspace {
    /// Per packed tet (the colouring's order): the offsets of its 16 corner blocks, row-major
    /// (a, b), `u32::MAX` where a corner is eliminated.
    tet_offsets: Vec<[u32; 16]>,
    /// Per mass-matrix entry: the offset of its block, `u32::MAX` where one side is eliminated.
    mass_offsets: Vec<u32>,
    /// Forces on every vertex [N] at the point evaluated.
    pub force: Vec<Vec3>,
    /// M (x − x̂) [kg·m].
    inertia: Vec<Vec3>,
    /// Barrier distance d̂ [m].
    pub barrier_distance: f64,
    /// Barrier stiffness κ of each colliding vertex (the collision model's order) [J/m²].
    barrier_stiffness: Vec<f64>,
    /// κ's factor over its start value (raised by the adaptation).
    pub stiffness_scale: f64,
    /// The surfaces' barrier (between bodies, within one, against obstacles' features); None
    /// when no surfaces collide.
    pub surface: Option<SurfaceContact>,
    /// The matrix pattern's generation the offsets were found for.
    generation: u64,
    /// The friction contacts' slips (planes and obstacles; pairs of surfaces).
    plane_slip: SlipHistory,
    /// See `plane_slip`.
    pair_slip: SlipHistory,
    /// Σ |terms| of Φ at the last evaluation [J].
    magnitude: f64,
    /// Power of the friction forces at the last evaluation [W] (≤ 0).
    friction_power: f64,
    /// The constraint rows at the last evaluation.
    pub rows: Vec<Row>,
    /// The augmented Lagrangian's multiplier estimate λ_r [N] and penalty ρ_r [N/m] of each row
    /// (unused for compliant rows).
    pub multipliers: Vec<f64>,
    /// See `multipliers`.
    pub penalties: Vec<f64>,
    /// Per material: K + μ [Pa], the size of the terms an energy density sums before they
    /// cancel to ψ (ψ ≈ μ|ε|² while its terms are ≈ μ|C|²): what its rounding error scales with.
    material_scale: Vec<f64>,
}

impl PotentialWorkspace {
    /// Where each tet's and each mass entry's blocks lie in `matrix`'s pattern.
    fn offsets(model: &Model, matrix: &NewtonMatrix) -> (Vec<[u32; 16]>, Vec<u32>) {
        let free = |i: u32| matrix.free_index[i as usize];
        let tet_offsets = model
            .elastic
            .coloring
            .tets
            .iter()
            .map(|t| {
                let mut o = [u32::MAX; 16];
                for (a, &va) in t.vertices.iter().enumerate() {
                    for (b, &vb) in t.vertices.iter().enumerate() {
                        let (fa, fb) = (free(va), free(vb));
                        if fa != u32::MAX && fb != u32::MAX {
                            o[4 * a + b] = matrix.block_offset(fa, fb).expect("tets are in the pattern");
                        }
                    }
                }
                o
            })
            .collect();
        let m = &model.mass.matrix;
        let mut mass_offsets = vec![u32::MAX; m.val.len()];
        for i in 0..m.vertex_count() {
            let range = m.row_start[i]..m.row_start[i + 1];
            for (offset, &j) in mass_offsets[range.clone()].iter_mut().zip(&m.col[range]) {
                let (fi, fj) = (free(i as u32), free(j as u32));
                if fi != u32::MAX && fj != u32::MAX {
                    *offset = matrix.block_offset(fi, fj).expect("mass entries are in the pattern");
                }
            }
        }
        (tet_offsets, mass_offsets)
    }

    /// Finds the offsets again after `matrix`'s pattern grew.
    pub fn follow(&mut self, model: &Model, matrix: &NewtonMatrix) {
        if matrix.generation != self.generation {
            (self.tet_offsets, self.mass_offsets) = Self::offsets(model, matrix);
            self.generation = matrix.generation;
        }
    }

    pub fn new(model: &Model, matrix: &NewtonMatrix) -> PotentialWorkspace {
        let (tet_offsets, mass_offsets) = Self::offsets(model, matrix);
        let n = model.vertex_count();
        let barrier_distance = barrier_distance(model);
        let g = model.gravity.acceleration.norm().max(BARRIER_REFERENCE_ACCELERATION);
        let m = &model.mass.matrix;
        let stiffness = |i: usize| BARRIER_STIFFNESS * m.lumped[i] * g / barrier_distance;
        let barrier_stiffness = model.collision.vertices.iter().map(|&(i, _)| stiffness(i)).collect();
        let surface = SurfaceContact::new(&model.collision, &model.mesh.vertex_rest_x, barrier_distance, (0..n).map(stiffness).collect());
        PotentialWorkspace {
            surface,
            stiffness_scale: 1.0,
            generation: matrix.generation,
            plane_slip: SlipHistory::with_capacity(vertex_colliders(model)),
            pair_slip: SlipHistory::default(),
            tet_offsets,
            mass_offsets,
            force: vec![Vec3::zeros(); n],
            inertia: vec![Vec3::zeros(); n],
            barrier_distance,
            barrier_stiffness,
            magnitude: 0.0,
            friction_power: 0.0,
            material_scale: model.elastic.materials.iter().map(|m| m.elastic.moduli().bulk + m.elastic.moduli().shear).collect(),
            rows: vec![Row::default(); model.constraints.row_count()],
            multipliers: vec![0.0; model.constraints.row_count()],
            penalties: vec![0.0; model.constraints.row_count()],
        }
    }

    /// The friction contacts of a stage starting at positions `x`: vertices within the barrier's
    /// band of a plane or obstacle with friction, μ from the collider's and the body's
    /// coefficients; and pairs of surfaces within it (`pairs`).
    pub fn friction_contacts(
        &mut self,
        model: &Model,
        x: &[Vec3],
        out: &mut Vec<FrictionContact>,
        pairs: &mut Vec<PairFriction>,
    ) -> Result<(), StageFailure> {
        match self.surface.as_mut() {
            Some(surface) => surface.friction(&model.collision, x, &model.mass.matrix.lumped, &model.holds.vertex_eliminated, pairs)?,
            None => pairs.clear(),
        }
        out.clear();
        let d_hat = self.barrier_distance;
        let mass = &model.mass.matrix.lumped;
        for (&(i, body), &kappa) in model.collision.vertices.iter().zip(&self.barrier_stiffness) {
            let own = model.collision.bodies[body].contact;
            let mut push = |d: f64, normal: Vec3, material: ContactMaterial| {
                if d <= 0.0 || d >= d_hat {
                    return;
                }
                let (_, slope, curvature) = barrier(d, d_hat);
                let bound = material.kinetic_friction * (-kappa * slope).max(0.0);
                let damping = contact_damping(material.restitution, kappa * curvature, mass[i]);
                if bound > 0.0 || damping > 0.0 {
                    out.push(FrictionContact { vertex: i, normal, bound, damping });
                }
            };
            for plane in &model.collision.planes {
                push(plane.gap(x[i]), plane.normal, plane.material.combine(own));
            }
            for obstacle in &model.collision.obstacles {
                if let Some((d, normal)) = obstacle_gap(obstacle, x[i], d_hat) {
                    push(d, normal, obstacle.material.combine(own));
                }
            }
        }
        self.plane_slip.reset(out.len());
        self.pair_slip.reset(pairs.len());
        Ok(())
    }

    /// The largest |h| of a hard constraint row at the last evaluation [m].
    pub fn hard_violation(&self, model: &Model) -> f64 {
        let set = &model.constraints;
        set.hard_rows().iter().map(|&r| self.rows[r].h.abs()).fold(0.0, f64::max)
    }

    /// The augmented Lagrangian's update after a converged minimization: `λ_r += ρ_r h_r`, and
    /// `ρ_r` ×10 where h fell by less than a quarter since the last update.
    pub fn update_multipliers(&mut self, model: &Model, previous: &mut [f64]) {
        for &r in model.constraints.hard_rows() {
            let h = self.rows[r].h;
            self.multipliers[r] += self.penalties[r] * h;
            if h.abs() > 0.25 * previous[r] {
                self.penalties[r] *= AL_PENALTY_GROWTH;
            }
            previous[r] = h.abs();
        }
    }

    /// Penalties ρ_r = `AL_PENALTY` m_r s, m_r the largest lumped mass among the row's free
    /// vertices and `per_mass` s [1/s²] the stage's inertia per unit mass (1/τ²; for a static
    /// solve, the fastest wave's (c/L)²).
    pub fn set_penalties(&mut self, model: &Model, per_mass: f64) {
        let set = &model.constraints;
        set.evaluate_rows(&model.mesh.vertex_rest_x, &model.mesh.vertex_rest_x, &mut self.rows);
        for &r in set.hard_rows() {
            let m = self.rows[r]
                .terms()
                .iter()
                .filter(|(i, _)| !model.holds.vertex_eliminated[*i])
                .map(|(i, _)| model.mass.matrix.lumped[*i])
                .fold(0.0, f64::max);
            self.penalties[r] = AL_PENALTY * m * per_mass;
        }
    }

    /// The smallest distance of any contact within d̂ at `x` [m]: vertex to plane, vertex to
    /// obstacle, pair of surfaces (∞ when none is that close).
    pub fn closest_contact(&mut self, model: &Model, x: &[Vec3]) -> f64 {
        let d_hat = self.barrier_distance;
        let mut closest = f64::INFINITY;
        for &(i, _) in &model.collision.vertices {
            for plane in &model.collision.planes {
                let d = plane.gap(x[i]);
                if d < d_hat {
                    closest = closest.min(d);
                }
            }
            for obstacle in &model.collision.obstacles {
                if let Some((d, _)) = obstacle_gap(obstacle, x[i], d_hat) {
                    closest = closest.min(d);
                }
            }
        }
        if let Some(surface) = self.surface.as_mut() {
            closest = closest.min(surface.closest(&model.collision, x));
        }
        closest
    }

    /// Multiplies every barrier stiffness κ by `factor` (IPC's adaptation, see the stepper).
    pub fn scale_barrier(&mut self, factor: f64) {
        self.barrier_stiffness.iter_mut().for_each(|k| *k *= factor);
        if let Some(surface) = self.surface.as_mut() {
            surface.scale_stiffness(factor);
        }
        self.stiffness_scale *= factor;
    }

    /// The barrier's forces at `x` [N] on each vertex they push (against planes, obstacles and
    /// between surfaces; friction is the stage's and not included).
    pub fn barrier_forces(&mut self, model: &Model, x: &[Vec3]) -> Vec<(usize, Vec3)> {
        let d_hat = self.barrier_distance;
        let mut force = vec![Vec3::zeros(); x.len()];
        for (&(i, _), &kappa) in model.collision.vertices.iter().zip(&self.barrier_stiffness) {
            for plane in &model.collision.planes {
                let d = plane.gap(x[i]);
                if d > 0.0 && d < d_hat {
                    force[i] -= plane.normal * (kappa * barrier(d, d_hat).1);
                }
            }
            for obstacle in &model.collision.obstacles {
                if let Some((d, n)) = obstacle_gap(obstacle, x[i], d_hat) {
                    if d > 0.0 {
                        force[i] -= n * (kappa * barrier(d, d_hat).1);
                    }
                }
            }
        }
        if let Some(surface) = self.surface.as_mut() {
            // A frame's state lies in the barrier's domain (it interpolates accepted ones).
            let _ = surface.evaluate(&model.collision, x, &mut force, None);
        }
        force.into_iter().enumerate().filter(|(_, f)| *f != Vec3::zeros()).collect()
    }

    /// The barrier's energy κ Σ b(d) at `x` [J] (the audit counts it as the contacts').
    pub fn barrier_energy(&mut self, model: &Model, x: &[Vec3]) -> f64 {
        let mut e = match self.surface.as_mut() {
            // A state the stage accepted lies in the barrier's domain.
            Some(surface) => surface.energy(&model.collision, x).unwrap_or(f64::INFINITY),
            None => 0.0,
        };
        for (&(i, _), &kappa) in model.collision.vertices.iter().zip(&self.barrier_stiffness) {
            for plane in &model.collision.planes {
                e += kappa * barrier(plane.gap(x[i]).max(f64::MIN_POSITIVE), self.barrier_distance).0;
            }
            for obstacle in &model.collision.obstacles {
                if let Some((d, _)) = obstacle_gap(obstacle, x[i], self.barrier_distance) {
                    e += kappa * barrier(d.max(f64::MIN_POSITIVE), self.barrier_distance).0;
                }
            }
        }
        e
    }
}

/// Newton's pattern for `model`: the vertices each vertex is coupled to, by a tet or by a
/// constraint (within a body or across bodies).
pub(crate) fn coupled_vertices(model: &Model) -> Vec<Vec<u32>> {
    let mut neighbours = vec![Vec::new(); model.vertex_count()];
    for t in &model.mesh.tet_vertices {
        for &a in t {
            neighbours[a as usize].extend_from_slice(t);
        }
    }
    for c in &model.constraints.constraints {
        let vertices: Vec<u32> = c.kind.vertices().iter().map(|&v| v as u32).collect();
        for &a in &vertices {
            neighbours[a as usize].extend_from_slice(&vertices);
        }
    }
    neighbours
}

/// The augmented Lagrangian updates its multipliers at most this many times in a stage.
const AL_MAX_UPDATES: u32 = 30;

/// How a minimization holds the hard constraints: their tolerance [m], the penalties' scale
/// (see [`PotentialWorkspace::set_penalties`]) and |h| at the last update, per row.
pub(crate) struct Held<'a> {
    pub tolerance: f64,
    pub penalty_per_mass: f64,
    pub violation: &'a mut [f64],
}

/// [`minimize`] with the hard constraints held by the augmented Lagrangian's outer loop:
/// minimize, then move the multipliers, until every |h| is within the tolerance (one pass when
/// there are none). Returns Newton's iterations.
#[allow(clippy::too_many_arguments)] // minimize's inputs and the constraints' hold
pub(crate) fn minimize_held(
    potential: &mut StagePotential<'_>,
    matrix: &mut NewtonMatrix,
    newton: &mut NewtonWorkspace,
    x: &mut [Vec3],
    scale: &[f64],
    max_iterations: u32,
    stats: &mut NewtonStats,
    held: Held<'_>,
) -> Result<u32, StageFailure> {
    let model = potential.model;
    let constrained = !model.constraints.hard_rows().is_empty();
    if constrained {
        // The multipliers carry over from the last stage (a warm start); the penalties restart.
        potential.ws.set_penalties(model, held.penalty_per_mass);
        held.violation.iter_mut().for_each(|v| *v = f64::INFINITY);
    }
    let mut iterations = 0;
    for _ in 0..=AL_MAX_UPDATES {
        iterations += minimize(potential, matrix, newton, x, scale, max_iterations, stats)?;
        if !constrained {
            return Ok(iterations);
        }
        potential.value(x)?;
        if potential.ws.hard_violation(model) <= held.tolerance {
            return Ok(iterations);
        }
        potential.ws.update_multipliers(model, held.violation);
    }
    Err(StageFailure::NotConverged { iterations })
}

/// One stage's potential over a model.
pub(crate) struct StagePotential<'a> {
    pub model: &'a Model,
    pub stage: &'a Stage,
    pub ws: &'a mut PotentialWorkspace,
}

/// What one evaluation computes besides Φ.
#[derive(Clone, Copy, PartialEq)]
enum Want {
    Value,
    Gradient,
}

#[inline]
fn edges(x: &[Vec3], t: &ForceTet) -> Mat3 {
    let [i0, i1, i2, i3] = t.vertices.map(|i| i as usize);
    Mat3::from_columns(&[x[i1] - x[i0], x[i2] - x[i0], x[i3] - x[i0]])
}

/// `∂E/∂x` at the four corners from `H = ∂E/∂Ds`.
#[inline]
fn corner_gradient(h: &Mat3) -> [Vec3; 4] {
    let (h0, h1, h2) = (h.column(0).into_owned(), h.column(1).into_owned(), h.column(2).into_owned());
    [-(h0 + h1 + h2), h0, h1, h2]
}

impl StagePotential<'_> {
    /// Φ(x); with `Want::Gradient` also the forces on every vertex in `ws.force`, M(x − x̂) in
    /// `ws.inertia`, and Newton's matrix when `matrix` is given. Returns Φ and the viscous and
    /// drag parts of the Rayleigh function (for the audit's powers).
    fn evaluate(&mut self, x: &[Vec3], want: Want, mut matrix: Option<&mut NewtonMatrix>) -> Result<(f64, f64, f64), StageFailure> {
        let (model, stage) = (self.model, self.stage);
        let ws = &mut *self.ws;
        let tau = stage.tau;
        let gradient = want == Want::Gradient;
        if gradient {
            ws.force.iter_mut().for_each(|f| *f = Vec3::zeros());
        }
        if let Some(m) = matrix.as_deref_mut() {
            m.clear();
        }
        // Inertia: ½ (x − x̂)ᵀ M (x − x̂) / τ².
        let mass = &model.mass.matrix;
        let mut phi = 0.0;
        // Σ |terms|: Φ's rounding error scale (inertia and elastic terms are non-negative).
        let (mut magnitude, mut linear) = (0.0, 0.0);
        let lumped = mass.kind == crate::mass::MassKind::Lumped;
        let (dynamic, load_scale) = match stage.statics {
            Some(s) => (false, s.load_scale),
            None => (true, 1.0),
        };
        for i in 0..x.len() {
            if !dynamic {
                if gradient {
                    ws.inertia[i] = Vec3::zeros();
                }
                continue;
            }
            let di = x[i] - stage.x_hat[i];
            let mdi: Vec3 = if lumped {
                di * mass.lumped[i]
            } else {
                (mass.row_start[i]..mass.row_start[i + 1]).map(|e| (x[mass.col[e]] - stage.x_hat[mass.col[e]]) * mass.val[e]).sum()
            };
            phi += 0.5 * di.dot(&mdi) / (tau * tau);
            if gradient {
                ws.inertia[i] = mdi;
            }
        }
        if let Some(m) = matrix.as_deref_mut() {
            let scale = match stage.statics {
                Some(s) => s.regularization,
                None => 1.0 / (tau * tau),
            };
            if lumped {
                for k in 0..m.free_vertices.len() {
                    let i = m.free_vertices[k];
                    m.add_diagonal(k as u32, Vec3::repeat(mass.lumped[i] * scale));
                }
            } else {
                for i in 0..x.len() {
                    for e in mass.row_start[i]..mass.row_start[i + 1] {
                        let offset = ws.mass_offsets[e];
                        if offset != u32::MAX {
                            let c = m.free_index[mass.col[e]];
                            m.add_block(c, offset, &Mat3::from_diagonal_element(mass.val[e] * scale));
                        }
                    }
                }
            }
        }
        // Elastic energy and viscosity, tet by tet.
        let sums = tet_loop(model, stage, ws, x, gradient, dynamic, matrix.as_deref_mut())?;
        phi += sums.phi;
        magnitude += sums.magnitude;
        let rayleigh_viscous = sums.rayleigh;
        // Gravity and lagged forces: linear in x.
        for (i, xi) in x.iter().enumerate() {
            let f = (model.gravity.vertex_force[i] + stage.lagged[i]) * load_scale;
            phi -= f.dot(xi);
            magnitude += f.dot(xi).abs();
            linear += f.dot(xi);
            if gradient {
                ws.force[i] += f;
            }
        }
        let mut rayleigh_drag = 0.0;
        let loads = &model.loads;
        if loads.drag.linear > 0.0 && dynamic {
            let c = loads.drag.linear;
            for (i, &xi) in x.iter().enumerate() {
                let m_i = mass.lumped[i];
                let rel = stage.velocity(i, xi) - loads.drag.wind;
                let r = 0.5 * c * m_i * rel.norm_squared();
                rayleigh_drag += r;
                phi += tau * r;
                if gradient {
                    ws.force[i] -= rel * (c * m_i);
                }
                if let Some(m) = matrix.as_deref_mut() {
                    let k = m.free_index[i];
                    if k != u32::MAX {
                        m.add_diagonal(k, Vec3::repeat(c * m_i / tau));
                    }
                }
            }
        }
        for pf in &loads.point_forces {
            let f = pf.force.at(stage.t, stage.t_ref).value * load_scale;
            for &i in &pf.vertices {
                phi -= f.dot(&x[i]);
                if gradient {
                    ws.force[i] += f;
                }
            }
        }
        for s in &loads.springs {
            let p = s.anchor.at(stage.t, stage.t_ref);
            let i = s.vertex;
            let stretch = x[i] - p.value;
            let (slip, damping) = if dynamic { (stage.velocity(i, x[i]) - p.rate, s.damping) } else { (Vec3::zeros(), 0.0) };
            phi += 0.5 * s.stiffness * stretch.norm_squared() + tau * 0.5 * damping * slip.norm_squared();
            if gradient {
                ws.force[i] -= stretch * s.stiffness + slip * damping;
            }
            if let Some(m) = matrix.as_deref_mut() {
                let k = m.free_index[i];
                if k != u32::MAX {
                    m.add_diagonal(k, Vec3::repeat(s.stiffness + damping / tau));
                }
            }
        }
        // Barrier against the planes.
        let d_hat = ws.barrier_distance;
        for (&(i, _), &kappa) in model.collision.vertices.iter().zip(&ws.barrier_stiffness) {
            for plane in &model.collision.planes {
                let d = plane.gap(x[i]);
                if d.is_nan() || d <= 0.0 {
                    return Err(StageFailure::Penetrated { vertex: i });
                }
                if d >= d_hat {
                    continue;
                }
                let (b, db, ddb) = barrier(d, d_hat);
                phi += kappa * b;
                if gradient {
                    ws.force[i] -= plane.normal * (kappa * db);
                }
                if let Some(m) = matrix.as_deref_mut() {
                    let k = m.free_index[i];
                    if k != u32::MAX {
                        let offset = m.block_offset(k, k).expect("diagonal block");
                        m.add_block(k, offset, &(plane.normal * plane.normal.transpose() * (kappa * ddb)));
                    }
                }
            }
        }
        // Barrier against the obstacles: the distance to each one's nearest face (a face, edge or
        // corner of its mesh), its Gauss–Newton Hessian κ b'' n nᵀ (the dropped κ b' ∇²d is
        // negative semi-definite).
        for (&(i, _), &kappa) in model.collision.vertices.iter().zip(&ws.barrier_stiffness) {
            for obstacle in &model.collision.obstacles {
                let Some((d, n)) = obstacle_gap(obstacle, x[i], d_hat) else { continue };
                if d <= 0.0 {
                    return Err(StageFailure::Penetrated { vertex: i });
                }
                let (b, db, ddb) = barrier(d, d_hat);
                phi += kappa * b;
                if gradient {
                    ws.force[i] -= n * (kappa * db);
                }
                if let Some(m) = matrix.as_deref_mut() {
                    let k = m.free_index[i];
                    if k != u32::MAX {
                        let offset = m.block_offset(k, k).expect("diagonal block");
                        m.add_block(k, offset, &(n * n.transpose() * (kappa * ddb)));
                    }
                }
            }
        }
        // Barrier between surfaces (bodies, self, obstacles' features).
        if let Some(surface) = ws.surface.as_mut() {
            phi += if gradient {
                surface.evaluate(&model.collision, x, &mut ws.force, matrix.as_deref_mut())?
            } else {
                surface.energy(&model.collision, x)?
            };
        }
        // Constraints: hard rows by the augmented Lagrangian, compliant ones as springs. The
        // Hessian keeps the Gauss–Newton part (ρ or 1/α times JᵀJ): positive semi-definite.
        let set = &model.constraints;
        if !set.is_empty() {
            set.evaluate_rows(x, x, &mut ws.rows);
            for (c, w) in set.constraints.iter().zip(set.row_start.windows(2)) {
                for r in w[0]..w[1] {
                    let row = &ws.rows[r];
                    let h = row.h;
                    let (slope, curvature) = if c.compliance > 0.0 {
                        phi += 0.5 * h * h / c.compliance;
                        (h / c.compliance, 1.0 / c.compliance)
                    } else {
                        phi += ws.multipliers[r] * h + 0.5 * ws.penalties[r] * h * h;
                        (ws.multipliers[r] + ws.penalties[r] * h, ws.penalties[r])
                    };
                    if gradient {
                        for (i, coeff) in row.terms() {
                            ws.force[*i] -= coeff * slope;
                        }
                    }
                    if let Some(m) = matrix.as_deref_mut() {
                        for (i, ci) in row.terms() {
                            for (j, cj) in row.terms() {
                                let (fi, fj) = (m.free_index[*i], m.free_index[*j]);
                                if fi == u32::MAX || fj == u32::MAX {
                                    continue;
                                }
                                let offset = m.block_offset(fi, fj).expect("constraints are in the pattern");
                                m.add_block(fj, offset, &(ci * cj.transpose() * curvature));
                            }
                        }
                    }
                }
            }
        }
        // Friction and damping of the contacts lagged at the stage's start: D = τ (μλ f₀(|u_T|) +
        // ½ η u_n²) on each contact's relative velocity u (a vertex's against a plane or obstacle;
        // Σ w_k v_k between two surfaces' closest points). Newton's matrix: see `slip_curvature`.
        let mut friction_power = 0.0;
        if dynamic {
            for (index, fc) in stage.friction.iter().enumerate() {
                let i = fc.vertex;
                let v = stage.velocity(i, x[i]);
                let d = Dissipation::at(v, fc.normal, fc.bound, fc.damping);
                phi += tau * d.potential;
                friction_power += d.force.dot(&v);
                if gradient {
                    ws.force[i] += d.force;
                }
                if let Some(m) = matrix.as_deref_mut() {
                    let k = m.free_index[i];
                    if k != u32::MAX {
                        let block = d.block(fc.normal, fc.bound, fc.damping, tau, ws.plane_slip.weight(index, d.slip));
                        let offset = m.block_offset(k, k).expect("diagonal block");
                        m.add_block(k, offset, &block);
                    }
                }
            }
            let n = x.len();
            for (index, pf) in stage.pair_friction.iter().enumerate() {
                let v_of = |i: usize| if i < n { stage.velocity(i, x[i]) } else { Vec3::zeros() };
                let rel: Vec3 = (0..4).map(|k| v_of(pf.vertices[k]) * pf.weights[k]).sum();
                let d = Dissipation::at(rel, pf.normal, pf.bound, pf.damping);
                phi += tau * d.potential;
                friction_power += d.force.dot(&rel);
                if gradient {
                    for k in 0..4 {
                        if pf.vertices[k] < n {
                            ws.force[pf.vertices[k]] += d.force * pf.weights[k];
                        }
                    }
                }
                if let Some(m) = matrix.as_deref_mut() {
                    let block = d.block(pf.normal, pf.bound, pf.damping, tau, ws.pair_slip.weight(index, d.slip));
                    add_pair_blocks(m, &pf.vertices, n, |a, b| block * (pf.weights[a] * pf.weights[b]));
                }
            }
        }
        ws.friction_power = friction_power;
        if !phi.is_finite() {
            return Err(StageFailure::NonFinite { vertex: None });
        }
        // The other terms (inertia, elastic, dissipation, barrier) are non-negative.
        ws.magnitude = magnitude + (phi + linear).abs();
        Ok((phi, rayleigh_viscous, rayleigh_drag))
    }

    /// Grows Newton's pattern for the surface pairs (and the stage's friction pairs) at `x`,
    /// and the workspace's offsets with it.
    fn extend_pattern(&mut self, x: &[Vec3], matrix: &mut NewtonMatrix) -> Result<(), StageFailure> {
        let Some(surface) = self.ws.surface.as_mut() else { return Ok(()) };
        surface.extend_pattern(&self.model.collision, x, matrix)?;
        let n = x.len();
        let friction = self.stage.pair_friction.iter().flat_map(|pf| {
            let v = pf.vertices;
            (0..4).flat_map(move |a| (0..4).map(move |b| (v[a], v[b]))).filter(move |&(a, b)| a < n && b < n)
        });
        matrix.extend(friction).map_err(|_| StageFailure::LinearSolve)?;
        self.ws.follow(self.model, matrix);
        Ok(())
    }

    /// ∇Φ = M(x − x̂)/τ² − f over the free vertices (Newton's layout), from the last evaluation.
    fn gather_gradient(&self, free_vertices: &[usize], gradient: &mut [f64]) {
        let tau2 = self.stage.tau * self.stage.tau;
        for (k, &i) in free_vertices.iter().enumerate() {
            let g = self.ws.inertia[i] / tau2 - self.ws.force[i];
            gradient[3 * k..3 * k + 3].copy_from_slice(g.as_slice());
        }
    }

    /// The powers at a converged state `x` (for the audit): viscous dissipation 2R, the drag's
    /// and the other loads' power, and the prescribed motion's, from the reactions
    /// `R_p = (M(x − x̂))_p/τ² − f_p` at eliminated vertices. Leaves the forces in `ws.force`.
    pub fn powers(&mut self, x: &[Vec3]) -> Result<Powers, StageFailure> {
        let (_, viscous, drag) = self.evaluate(x, Want::Gradient, None)?;
        let (model, stage) = (self.model, self.stage);
        let mut p = Powers { viscous_dissipation: 2.0 * viscous, drag: -2.0 * drag, contact: self.ws.friction_power, ..Default::default() };
        let v = |i: usize| stage.velocity(i, x[i]);
        p.drag += stage.lagged_power.0;
        let loads = &model.loads;
        for pf in &loads.point_forces {
            let f = pf.force.at(stage.t, stage.t_ref).value;
            p.external += pf.vertices.iter().map(|&i| f.dot(&v(i))).sum::<f64>();
        }
        for s in &loads.springs {
            let a = s.anchor.at(stage.t, stage.t_ref);
            let i = s.vertex;
            p.external -= ((x[i] - a.value) * s.stiffness + (v(i) - a.rate) * s.damping).dot(&v(i));
        }
        // The callbacks are lagged: their power at the stage's velocity.
        p.external += stage.lagged_power.1;
        let tau2 = stage.tau * stage.tau;
        model.for_each_prescribed(stage.t, stage.t_ref, |i, k| {
            let reaction = self.ws.inertia[i] / tau2 - self.ws.force[i];
            p.prescribed += reaction.dot(&k.v);
        });
        Ok(p)
    }
}

/// What the tets add to Φ: the energy (with τR), the magnitude of its terms, and R.
#[derive(Debug, Clone, Copy, Default)]
struct TetSums {
    phi: f64,
    magnitude: f64,
    rayleigh: f64,
}

impl TetSums {
    fn merge(a: Result<TetSums, StageFailure>, b: Result<TetSums, StageFailure>) -> Result<TetSums, StageFailure> {
        match (a, b) {
            (Ok(a), Ok(b)) => Ok(TetSums { phi: a.phi + b.phi, magnitude: a.magnitude + b.magnitude, rayleigh: a.rayleigh + b.rayleigh }),
            // The lowest-numbered failing tet, whatever the order the threads ran in.
            (Err(StageFailure::Inverted { tet: a }), Err(StageFailure::Inverted { tet: b })) => {
                Err(StageFailure::Inverted { tet: a.min(b) })
            }
            (Err(e), _) | (_, Err(e)) => Err(e),
        }
    }
}

/// Where a tet's terms go: the vertex forces and Newton's matrix.
trait TetSink {
    fn force(&mut self, vertex: usize, f: Vec3);
    fn block(&mut self, column: u32, offset: u32, block: &Mat3);
}

/// A sink behind a trait object (the lane kernel's, see [`LaneRange`]).
impl TetSink for &mut dyn TetSink {
    #[inline]
    fn force(&mut self, vertex: usize, f: Vec3) {
        (**self).force(vertex, f);
    }
    #[inline]
    fn block(&mut self, column: u32, offset: u32, block: &Mat3) {
        (**self).block(column, offset, block);
    }
}

/// One thread's sink: straight into the arrays.
struct Direct<'a, 'b> {
    force: &'a mut [Vec3],
    blocks: Option<&'a mut Blocks<'b>>,
}

impl TetSink for Direct<'_, '_> {
    #[inline]
    fn force(&mut self, vertex: usize, f: Vec3) {
        self.force[vertex] += f;
    }
    #[inline]
    fn block(&mut self, column: u32, offset: u32, block: &Mat3) {
        if let Some(b) = self.blocks.as_deref_mut() {
            b.add_block(column, offset, block);
        }
    }
}

/// The sink of one colour's threads: the blocks of a colour share no vertex, so no two threads
/// write the same force or matrix block.
#[derive(Clone, Copy)]
struct Shared<'a> {
    force: *mut Vec3,
    blocks: Option<SharedBlocks<'a>>,
}
// SAFETY: used only within one colour (see the type's doc); the arrays outlive the loop.
unsafe impl Send for Shared<'_> {}
unsafe impl Sync for Shared<'_> {}

impl TetSink for Shared<'_> {
    #[inline]
    fn force(&mut self, vertex: usize, f: Vec3) {
        // SAFETY: see the type's doc; vertex < vertex_count (the mesh was validated).
        unsafe { *self.force.add(vertex) += f }
    }
    #[inline]
    fn block(&mut self, column: u32, offset: u32, block: &Mat3) {
        if let Some(b) = &self.blocks {
            // SAFETY: see the type's doc.
            unsafe { b.add_block(column, offset, block) }
        }
    }
}

/// One tet's energy, forces (into `sink`, when `gradient`) and matrix blocks (when `hessian`).
#[allow(clippy::too_many_arguments)] // the kernel's inputs, read once per tet
#[inline]
fn tet_terms(
    t: &ForceTet,
    offsets: &[u32; 16],
    model: &Model,
    stage: &Stage,
    ws: &PotentialWorkspace,
    x: &[Vec3],
    (gradient, hessian, dynamic): (bool, bool, bool),
    free_index: &[u32],
    sink: &mut impl TetSink,
) -> Result<TetSums, StageFailure> {
    let material: &Material = &model.elastic.materials[t.material as usize];
    let rest = &t.rest;
    let c = edges(x, t) * rest.inverse_edges;
    let cof = cofactor(&c);
    let det = c.column(0).dot(&cof.column(0));
    if !material.elastic.allows_inversion() && (det.is_nan() || det <= 0.0) {
        return Err(StageFailure::Inverted { tet: t.tet as usize });
    }
    let mut sums = TetSums {
        phi: rest.volume * material.elastic.energy_density(&c),
        magnitude: rest.volume * ws.material_scale[t.material as usize] * c.norm_squared(),
        rayleigh: 0.0,
    };
    let mut dedc = if gradient { material.elastic.stress_with_cofactor(&c, &cof, det) * rest.volume } else { Mat3::zeros() };
    let mut a9 = hessian.then(|| material.elastic.projected_stress_derivative(&c) * rest.volume);
    if material.is_viscous() && dynamic {
        let tau = stage.tau;
        let c_lag = edges(&stage.x_start, t) * rest.inverse_edges;
        let Some(c_lag_inv) = c_lag.try_inverse() else { return Err(StageFailure::Inverted { tet: t.tet as usize }) };
        let [i0, i1, i2, i3] = t.vertices.map(|i| i as usize);
        let vel = |i: usize| stage.velocity(i, x[i]);
        let v0 = vel(i0);
        let c_dot = Mat3::from_columns(&[vel(i1) - v0, vel(i2) - v0, vel(i3) - v0]) * rest.inverse_edges;
        let visc = crate::force::viscous_stress(&(c_dot * c_lag_inv), material.shear_viscosity, material.bulk_viscosity);
        let volume = rest.volume * c_lag.determinant();
        // R = ½ power: the power S : d is 2R.
        let r = 0.5 * volume * visc.power_density;
        sums.rayleigh = r;
        sums.phi += tau * r;
        if gradient {
            dedc += visc.stress * c_lag_inv.transpose() * volume;
        }
        if let Some(a) = a9.as_mut() {
            let w: Mat9 = viscous_derivative(&c_lag, rest.volume, material.shear_viscosity, material.bulk_viscosity)
                .ok_or(StageFailure::Inverted { tet: t.tet as usize })?;
            *a += w / tau;
        }
    }
    if gradient {
        let g = corner_gradient(&(dedc * rest.inverse_edges.transpose()));
        for (a, &i) in t.vertices.iter().enumerate() {
            sink.force(i as usize, -g[a]);
        }
    }
    if let Some(a) = a9.as_ref() {
        let blocks = corner_blocks(rest, a);
        for ka in 0..4 {
            for kb in 0..4 {
                let offset = offsets[4 * ka + kb];
                if offset != u32::MAX {
                    sink.block(free_index[t.vertices[kb] as usize], offset, &blocks[ka][kb]);
                }
            }
        }
    }
    Ok(sums)
}

/// What every tet's terms read in one evaluation.
#[derive(Clone, Copy)]
struct TetInputs<'a> {
    model: &'a Model,
    stage: &'a Stage,
    ws: &'a PotentialWorkspace,
    /// Positions [m], shape (vertex_count, 3).
    x: &'a [Vec3],
    /// (gradient, hessian, dynamic), as [`tet_terms`] takes them.
    flags: (bool, bool, bool),
    free_index: &'a [u32],
}

/// The terms of the colouring's tets `range`, in order, into `sink`: with the matrix wanted and
/// the model's kernel in SIMD lanes, the matrix blocks in lanes ([`LaneRange`]).
fn tet_range(inputs: TetInputs<'_>, range: Range<usize>, sink: &mut impl TetSink) -> Result<TetSums, StageFailure> {
    match inputs.model.elastic.kernel {
        ForceKernel::Lanes(arch) if inputs.flags.1 => arch.dispatch(LaneRange { inputs, range, sink }),
        _ => per_tet_range(inputs, range, sink),
    }
}

/// [`tet_range`] one tet at a time; stops at the first failure.
#[inline(always)]
fn per_tet_range(inputs: TetInputs<'_>, range: Range<usize>, sink: &mut impl TetSink) -> Result<TetSums, StageFailure> {
    let TetInputs { model, stage, ws, x, flags, free_index } = inputs;
    let mut sums = Ok(TetSums::default());
    for k in range {
        sums = TetSums::merge(
            sums,
            tet_terms(&model.elastic.coloring.tets[k], &ws.tet_offsets[k], model, stage, ws, x, flags, free_index, sink),
        );
        if sums.is_err() {
            break;
        }
    }
    sums
}

/// [`tet_range`] with the matrix blocks in lanes: runs of up to a register's width of tets with
/// one material (in the colouring's order) have their energies, forces and checks computed per
/// tet, then their blocks at once (`force::tet_blocks_lanes`), added lane after lane — so each
/// matrix entry receives its tets' terms in the per-tet order. Fixed corotated (no lane form)
/// stays per tet. The sink is a trait object: one copy of this kernel per instruction set, not
/// one per sink too (the blocks' adds are a small part of its time).
struct LaneRange<'a, 'b> {
    inputs: TetInputs<'a>,
    range: Range<usize>,
    sink: &'b mut dyn TetSink,
}

impl WithSimd for LaneRange<'_, '_> {
    type Output = Result<TetSums, StageFailure>;

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> Self::Output {
        let LaneRange { inputs, range, mut sink } = self;
        let TetInputs { model, stage, ws, x, flags: (gradient, _, dynamic), free_index } = inputs;
        let tets = &model.elastic.coloring.tets;
        let mut blocks = LaneBlocks::default();
        let mut sums = Ok(TetSums::default());
        let mut start = range.start;
        while start < range.end {
            let material_index = tets[start].material;
            let mut end = start + 1;
            while end < range.end && end - start < S::F64_LANES && tets[end].material == material_index {
                end += 1;
            }
            let run = start..end;
            start = end;
            let material = &model.elastic.materials[material_index as usize];
            let in_lanes = has_lane_blocks(&material.elastic);
            // The tets' sums merge one by one, as in `per_tet_range`: Φ has the same bits on
            // both paths (line searches compare values from either).
            let flags = (gradient, !in_lanes, dynamic);
            for k in run.clone() {
                sums =
                    Ok(TetSums::merge(sums, tet_terms(&tets[k], &ws.tet_offsets[k], model, stage, ws, x, flags, free_index, &mut sink))?);
            }
            if !in_lanes {
                continue;
            }
            let viscosity = (material.is_viscous() && dynamic).then_some(LaggedViscosity {
                x_lag: &stage.x_start,
                eta: material.shear_viscosity,
                zeta: material.bulk_viscosity,
                inv_tau: 1.0 / stage.tau,
            });
            tet_blocks_lanes(simd, &material.elastic, &tets[run.clone()], x, viscosity, &mut blocks);
            for (lane, k) in run.enumerate() {
                let (t, offsets) = (&tets[k], &ws.tet_offsets[k]);
                for ka in 0..4 {
                    for kb in 0..4 {
                        let offset = offsets[4 * ka + kb];
                        if offset != u32::MAX {
                            sink.block(free_index[t.vertices[kb] as usize], offset, &blocks.block(lane, ka, kb));
                        }
                    }
                }
            }
        }
        sums
    }
}

/// Every tet's terms: in one pass on the calling thread for small models, colour by colour on
/// rayon's threads for large ones (the force loop's colouring).
fn tet_loop(
    model: &Model,
    stage: &Stage,
    ws: &mut PotentialWorkspace,
    x: &[Vec3],
    gradient: bool,
    dynamic: bool,
    matrix: Option<&mut NewtonMatrix>,
) -> Result<TetSums, StageFailure> {
    let coloring = &model.elastic.coloring;
    let flags = (gradient, matrix.is_some(), dynamic);
    let (free_index, mut blocks) = match matrix {
        Some(m) => {
            let (free_index, blocks) = m.split();
            (free_index, Some(blocks))
        }
        None => (&[][..], None),
    };
    let mut force = std::mem::take(&mut ws.force);
    let inputs = TetInputs { model, stage, ws, x, flags, free_index };
    let result = if coloring.block_start.len() == 2 {
        let mut sink = Direct { force: &mut force, blocks: blocks.as_mut() };
        tet_range(inputs, 0..coloring.tets.len(), &mut sink)
    } else {
        let shared = Shared { force: force.as_mut_ptr(), blocks: blocks.as_mut().map(|b| b.shared()) };
        let mut total = Ok(TetSums::default());
        for c in 0..coloring.color_count() {
            // One block per leaf: a fixed reduction tree, deterministic for any thread count.
            let part = (coloring.color_start[c]..coloring.color_start[c + 1])
                .into_par_iter()
                .with_max_len(1)
                .map(|b| {
                    let mut sink = shared;
                    tet_range(inputs, coloring.block_start[b]..coloring.block_start[b + 1], &mut sink)
                })
                .reduce(|| Ok(TetSums::default()), TetSums::merge);
            total = TetSums::merge(total, part);
            if total.is_err() {
                break;
            }
        }
        total
    };
    ws.force = force;
    result
}

impl IncrementalPotential for StagePotential<'_> {
    fn value(&mut self, x: &[Vec3]) -> Result<f64, StageFailure> {
        self.evaluate(x, Want::Value, None).map(|r| r.0)
    }

    fn gradient_hessian(&mut self, x: &[Vec3], gradient: &mut [f64], matrix: &mut NewtonMatrix) -> Result<f64, StageFailure> {
        self.extend_pattern(x, matrix)?;
        let (phi, _, _) = self.evaluate(x, Want::Gradient, Some(matrix))?;
        self.gather_gradient(&matrix.free_vertices, gradient);
        Ok(phi)
    }

    fn gradient(&mut self, x: &[Vec3], gradient: &mut [f64], matrix: &NewtonMatrix) -> Result<f64, StageFailure> {
        let (phi, _, _) = self.evaluate(x, Want::Gradient, None)?;
        self.gather_gradient(&matrix.free_vertices, gradient);
        Ok(phi)
    }

    fn magnitude(&self) -> f64 {
        self.ws.magnitude
    }

    fn step_bound(&mut self, x: &[Vec3], dx: &[Vec3]) -> f64 {
        // A plane is crossed along a straight line exactly where the gap reaches zero; an
        // obstacle face, where continuous detection (conservative) says the vertex reaches it.
        let mut bound: f64 = 1.0;
        let collision = &self.model.collision;
        for &(i, _) in &collision.vertices {
            for plane in &collision.planes {
                let closing = -plane.normal.dot(&dx[i]);
                if closing > 0.0 {
                    bound = bound.min(plane.gap(x[i]) / closing);
                }
            }
            if collision.obstacles.is_empty() || dx[i] == Vec3::zeros() {
                continue;
            }
            let (start, end) = (x[i], x[i] + dx[i]);
            let swept = Aabb::around(&[start, end], 0.0);
            for obstacle in &collision.obstacles {
                obstacle.for_each_near(&swept, |face| {
                    let [a, b, c] = obstacle.corners(face);
                    let hit = ccd(PairKind::VertexFace, &[start, a, b, c], &[end, a, b, c], &CcdOptions::default());
                    if let Some(toi) = hit {
                        bound = bound.min(toi);
                    }
                });
            }
        }
        if let Some(surface) = self.ws.surface.as_mut() {
            bound = bound.min(surface.step_bound(collision, x, dx));
        }
        bound
    }
}

impl Persist for FrictionContact {
    fn persist(&mut self, ar: &mut Archive<'_>) -> crate::error::Result<()> {
        ar.item(&mut self.vertex)?;
        ar.item(&mut self.normal)?;
        ar.item(&mut self.bound)?;
        ar.item(&mut self.damping)
    }
}

impl Default for FrictionContact {
    /// A placeholder that a checkpoint's load overwrites.
    fn default() -> Self {
        FrictionContact { vertex: 0, normal: Vec3::zeros(), bound: 0.0, damping: 0.0 }
    }
}

impl Persist for SlipHistory {
    fn persist(&mut self, ar: &mut Archive<'_>) -> crate::error::Result<()> {
        ar.item(&mut self.slip)
    }
}

impl Persist for Statics {
    fn persist(&mut self, ar: &mut Archive<'_>) -> crate::error::Result<()> {
        ar.item(&mut self.load_scale)?;
        ar.item(&mut self.regularization)
    }
}

impl Default for Statics {
    /// A placeholder that a checkpoint's load overwrites.
    fn default() -> Self {
        Statics { load_scale: 0.0, regularization: 0.0 }
    }
}

impl Persist for Stage {
    fn persist(&mut self, ar: &mut Archive<'_>) -> crate::error::Result<()> {
        ar.item(&mut self.t)?;
        ar.item(&mut self.t_ref)?;
        ar.item(&mut self.tau)?;
        for v in [&mut self.x_hat, &mut self.x_base, &mut self.v_offset, &mut self.x_start, &mut self.v_start, &mut self.lagged] {
            ar.fixed(v)?;
        }
        ar.item(&mut self.lagged_power)?;
        ar.item(&mut self.friction)?;
        ar.item(&mut self.pair_friction)?;
        ar.item(&mut self.statics)
    }
}

/// κ and its adaptation, the surfaces' barrier, the slips, the constraint multipliers (each
/// stage's warm start) and the last evaluation's values; the offsets into Newton's pattern are
/// found again on load (they are a function of the pattern, which travels with the matrix).
impl Persist for PotentialWorkspace {
    fn persist(&mut self, ar: &mut Archive<'_>) -> crate::error::Result<()> {
        ar.fixed(&mut self.force)?;
        ar.fixed(&mut self.inertia)?;
        ar.fixed(&mut self.barrier_stiffness)?;
        ar.item(&mut self.stiffness_scale)?;
        let mut surfaces = self.surface.is_some();
        ar.item(&mut surfaces)?;
        match (&mut self.surface, surfaces) {
            (Some(s), true) => ar.item(s)?,
            (None, false) => {}
            _ => {
                return Err(crate::error::GelatinaError::Checkpoint(
                    "the checkpoint is of a model whose surfaces collide differently".into(),
                ))
            }
        }
        if ar.is_loading() {
            // No pattern has this generation: the next assembly finds the offsets again.
            self.generation = u64::MAX;
        }
        ar.item(&mut self.plane_slip)?;
        ar.item(&mut self.pair_slip)?;
        ar.item(&mut self.magnitude)?;
        ar.item(&mut self.friction_power)?;
        ar.fixed(&mut self.rows)?;
        ar.fixed(&mut self.multipliers)?;
        ar.fixed(&mut self.penalties)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn barrier_derivatives_match_central_differences_and_vanish_at_the_band() {
        let d_hat = 1e-3;
        for d in [1e-6, 1e-5, 1e-4, 5e-4, 9e-4] {
            let (_, db, ddb) = barrier(d, d_hat);
            let h = 1e-4 * d;
            let fd1 = (barrier(d + h, d_hat).0 - barrier(d - h, d_hat).0) / (2.0 * h);
            let fd2 = (barrier(d + h, d_hat).1 - barrier(d - h, d_hat).1) / (2.0 * h);
            assert!((db - fd1).abs() < 1e-6 * db.abs(), "{d}: {db} vs {fd1}");
            assert!((ddb - fd2).abs() < 1e-6 * ddb.abs(), "{d}: {ddb} vs {fd2}");
            assert!(db < 0.0 && ddb > 0.0);
        }
        // C¹ at d̂: value and slope vanish there.
        let (b, db, _) = barrier(d_hat * (1.0 - 1e-9), d_hat);
        assert!(b.abs() < 1e-20 && db.abs() < 1e-10);
    }
}
