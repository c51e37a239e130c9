//! Barrier contact between surfaces in implicit stages (docs/physics.md §9.4; Li et al. 2020,
//! "Incremental Potential Contact"): between bodies, within one (self-contact) and against
//! obstacles' sharp features (their vertices against body faces, their convex edges against body
//! edges — body vertices against obstacle faces are the obstacle barrier's, in `potential.rs`).
//!
//! Every vertex–face and edge–edge pair closer than d̂ adds `κ_k e_k(x) b(d_k(x))` to the stage's
//! potential (`pair_distance.rs`: the distance's type, its derivatives by dual numbers, the
//! mollifier of nearly parallel edges), its Hessian projected to be positive semi-definite per
//! pair. Which pairs those are comes from the surfaces' hierarchies (`SurfaceWorkspace`) with a
//! margin of d̂, searched over a region of positions and kept while the iterate stays in it:
//!
//! - each Newton step's line search first searches the boxes swept by the step and clamps the
//!   step to the conservative time of impact of every pair found (the project's CCD, keeping at
//!   least a tenth of each pair's current distance), so no accepted state intersects;
//! - the pairs found then serve every evaluation on that segment; an evaluation elsewhere (the
//!   stage's first) searches around its own positions.
//!
//! A pair couples four vertices, perhaps of two bodies: Newton's pattern grows to hold them.
//! Friction between surfaces is IPC's lagged smooth Coulomb friction: at a stage's start each
//! touching pair's normal force, closest points and tangent plane are frozen, and the stage's
//! potential gets `τ μ λ f₀(|Tᵀ Σ w_k v_k|)`.

use crate::checkpoint::{Archive, Persist};
use crate::collision::{
    ccd, distance_type, edge_mollifier, point_triangle, project_psd12, segment_segment, BodyContact, Candidate, CcdOptions, CollisionModel,
    ContactMaterial, Mat12, PairBarrier, PairKind, SurfaceWorkspace, Vec12, EDGE_PARALLEL,
};
use crate::integrator::{NewtonMatrix, StageFailure};
use crate::{Mat3, Vec3};

/// A Newton step may close a pair's gap to this fraction of its distance at the step's start
/// (IPC's conservative-advancement scaling): far from contact the barrier stops the rest.
const CCD_KEEP_FRACTION: f64 = 0.1;

/// The hierarchies are searched with boxes grown by this many d̂: the pairs found then hold
/// every pair closer than d̂ while each vertex stays within (this − ½) d̂ of where the search
/// saw it, so the small steps of Newton's last iterations need no search of their own.
const SEARCH_MARGIN: f64 = 2.0;

/// Counters of the barrier contact's work, over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactStats {
    /// Searches of the hierarchies (static and swept).
    pub searches: u64,
    /// Candidate pairs those searches returned, summed.
    pub candidates: u64,
    /// CCD queries of the line searches.
    pub ccd_queries: u64,
    /// Pair Hessians assembled into Newton's matrix.
    pub hessians: u64,
    /// Seconds in the searches and CCD.
    pub search_seconds: f64,
    /// Seconds in the pairs' energy, gradients and Hessians.
    pub pair_seconds: f64,
    /// Stages solved again with the friction re-lagged at their solution.
    pub friction_passes: u64,
    /// The largest relative change of the friction bounds Σ μλ left by a stage's last pass.
    pub friction_residual: f64,
    /// The barrier stiffness's factor over its start (doubled where a step pressed a contact
    /// within 10 % of d̂).
    pub stiffness_scale: f64,
}

/// A pair touching at a stage's start, with its lagged friction.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PairFriction {
    /// Its four vertices (global: past the model's vertices, an obstacle's fixed points).
    pub vertices: [usize; 4],
    /// The closest points' relative motion is `Σ w_k x_k` (side one minus side two).
    pub weights: [f64; 4],
    /// The unit normal, from the second primitive's closest point to the first's.
    pub normal: Vec3,
    /// μ λ [N].
    pub bound: f64,
    /// η [N·s/m]: the damping of the closest points' normal relative velocity.
    pub damping: f64,
}

/// The surfaces' barrier: hierarchies, the pairs near the current iterate, scratch.
pub(crate) struct SurfaceContact {
    /// Positions of every surface vertex (the model's, then the obstacles' fixed points) at the
    /// search's start, and at its end (a swept search).
    start: Vec<Vec3>,
    end: Vec<Vec3>,
    hierarchies: SurfaceWorkspace,
    /// Each candidate, with its barrier stiffness κ_k [J/m²] and (edge–edge) mollifier ε_x [m⁴].
    pairs: Vec<(Candidate, f64, Option<f64>)>,
    /// The region where `pairs` holds every pair closer than d̂: per model vertex, a box.
    cover: Vec<(Vec3, Vec3)>,
    /// Whether `pairs` and `cover` belong together (false before the first search).
    covered: bool,
    /// d̂ [m].
    pub d_hat: f64,
    /// Barrier stiffness of each model vertex [J/m²] (a pair takes its vertices' largest).
    vertex_stiffness: Vec<f64>,
    /// Rest positions of every surface vertex (for the mollifier's ε_x).
    rest: Vec<Vec3>,
    /// Contact material between each pair of owners (bodies, then obstacles), row-major.
    materials: Vec<ContactMaterial>,
    owners: usize,
    /// Scratch: the vertex pairs the active pairs couple.
    couplings: Vec<(usize, usize)>,
    /// Work counters.
    pub stats: ContactStats,
}

impl SurfaceContact {
    /// The barrier of `collision`'s surface pairs, None when it has none. `rest` are the model's
    /// rest positions, `vertex_stiffness` each model vertex's κ.
    pub fn new(collision: &CollisionModel, rest: &[Vec3], d_hat: f64, vertex_stiffness: Vec<f64>) -> Option<SurfaceContact> {
        let surfaces = &collision.surfaces;
        if surfaces.pairs.is_empty() {
            return None;
        }
        let mut all: Vec<Vec3> = rest.to_vec();
        all.extend_from_slice(&surfaces.fixed_points);
        let hierarchies = SurfaceWorkspace::new(surfaces, &all);
        let (bodies, obstacles) = (collision.bodies.len(), collision.obstacles.len());
        let owners = bodies + obstacles;
        let none = ContactMaterial { static_friction: 0.0, kinetic_friction: 0.0, restitution: 0.0 };
        let mut materials = vec![none; owners * owners];
        for a in 0..owners {
            for b in 0..owners {
                materials[a * owners + b] = match (a < bodies, b < bodies) {
                    (true, true) => BodyContact::between(collision.bodies[a].contact, collision.bodies[b].contact),
                    (true, false) => collision.obstacles[b - bodies].material.combine(collision.bodies[a].contact),
                    (false, true) => collision.obstacles[a - bodies].material.combine(collision.bodies[b].contact),
                    (false, false) => none,
                };
            }
        }
        Some(SurfaceContact {
            end: all.clone(),
            start: all.clone(),
            rest: all,
            hierarchies,
            pairs: Vec::new(),
            cover: vec![(Vec3::zeros(), Vec3::zeros()); rest.len()],
            covered: false,
            d_hat,
            vertex_stiffness,
            materials,
            owners,
            couplings: Vec::new(),
            stats: ContactStats::default(),
        })
    }

    /// The owner (body, or obstacle after the bodies) of global vertex `i`.
    fn owner(collision: &CollisionModel, i: usize) -> usize {
        let n = collision.vertex_count();
        if i < n {
            collision.body_of_vertex(i)
        } else {
            collision.bodies.len() + collision.surfaces.fixed_owner[i - n]
        }
    }

    /// Searches the pairs closer than d̂ anywhere on the segments from `start` to `end` (the
    /// fixed points stay), and makes that region the cover.
    fn search(&mut self, collision: &CollisionModel) {
        let started = std::time::Instant::now();
        let n = self.cover.len();
        let surfaces = &collision.surfaces;
        self.hierarchies.find_candidates(surfaces, &self.start, &self.end, SEARCH_MARGIN * self.d_hat);
        self.pairs.clear();
        // A pair of boxes that overlap may still be far apart (neighbours on one surface): keep
        // only those that can come within d̂ anywhere in the cover, where each vertex moves at
        // most its displacement plus √3 · slack from its start.
        let slack = (SEARCH_MARGIN - 0.5) * self.d_hat;
        for c in &self.hierarchies.candidates {
            let (p0, p1) = (c.vertices.map(|i| self.start[i]), c.vertices.map(|i| self.end[i]));
            let travel = relative_travel(&p0, &p1) + 3f64.sqrt() * slack;
            if box_gap(c.kind, &p0) - 2.0 * travel >= self.d_hat || distance_type(c.kind, &p0).0.sqrt() - 2.0 * travel >= self.d_hat {
                continue;
            }
            let kappa = c.vertices.iter().filter(|&&i| i < n).map(|&i| self.vertex_stiffness[i]).fold(0.0, f64::max);
            let mollifier = (c.kind == PairKind::EdgeEdge).then(|| {
                let [a0, a1, b0, b1] = c.vertices.map(|i| self.rest[i]);
                EDGE_PARALLEL * (a1 - a0).norm_squared() * (b1 - b0).norm_squared()
            });
            self.pairs.push((*c, kappa, mollifier));
        }
        // Two primitives within d̂ have boxes within d̂: each box grown by m = SEARCH_MARGIN d̂
        // still overlaps the other's while every vertex stays within m − d̂/2 of its swept box.
        let slack = Vec3::repeat(slack);
        for (c, (a, b)) in self.cover.iter_mut().zip(self.start.iter().zip(&self.end)) {
            *c = (a.inf(b) - slack, a.sup(b) + slack);
        }
        self.covered = true;
        self.stats.searches += 1;
        self.stats.candidates += self.pairs.len() as u64;
        self.stats.search_seconds += started.elapsed().as_secs_f64();
    }

    /// Makes sure the pairs hold every pair closer than d̂ at `x`, and puts `x` in `start`.
    fn cover(&mut self, collision: &CollisionModel, x: &[Vec3]) {
        let inside = self.covered && x.iter().zip(&self.cover).all(|(p, (lo, hi))| (0..3).all(|k| lo[k] <= p[k] && p[k] <= hi[k]));
        self.start[..x.len()].copy_from_slice(x);
        if !inside {
            self.end[..x.len()].copy_from_slice(x);
            self.search(collision);
        }
    }

    /// The four points of a candidate in `start`.
    fn points(&self, c: &Candidate) -> [Vec3; 4] {
        c.vertices.map(|i| self.start[i])
    }

    /// The barrier of a pair at `p` if closer than d̂; a failure if its primitives touch.
    fn active(&self, c: &Candidate, mollifier: Option<f64>, p: &[Vec3; 4]) -> Result<Option<PairBarrier>, StageFailure> {
        if box_gap(c.kind, p) >= self.d_hat {
            return Ok(None);
        }
        let (d2, distance) = distance_type(c.kind, p);
        if d2 >= self.d_hat * self.d_hat {
            return Ok(None);
        }
        if d2.is_nan() || d2 <= 0.0 {
            return Err(StageFailure::Penetrated { vertex: c.vertices[0] });
        }
        Ok(Some(PairBarrier { distance, mollifier, d_hat: self.d_hat }))
    }

    /// Σ κ_k e_k b(d_k) at `x` [J].
    pub fn energy(&mut self, collision: &CollisionModel, x: &[Vec3]) -> Result<f64, StageFailure> {
        self.cover(collision, x);
        let started = std::time::Instant::now();
        let mut e = 0.0;
        for (c, kappa, mollifier) in &self.pairs {
            let p = self.points(c);
            if let Some(pair) = self.active(c, *mollifier, &p)? {
                e += kappa * pair.value(&p);
            }
        }
        self.stats.pair_seconds += started.elapsed().as_secs_f64();
        Ok(e)
    }

    /// Grows `matrix`'s pattern to hold the couplings of the pairs closer than d̂ at `x`;
    /// returns whether it changed.
    pub fn extend_pattern(&mut self, collision: &CollisionModel, x: &[Vec3], matrix: &mut NewtonMatrix) -> Result<bool, StageFailure> {
        self.cover(collision, x);
        let n = x.len();
        let mut couplings = std::mem::take(&mut self.couplings);
        couplings.clear();
        for (c, _, mollifier) in &self.pairs {
            let p = self.points(c);
            if self.active(c, *mollifier, &p)?.is_some() {
                for &a in &c.vertices {
                    for &b in &c.vertices {
                        if a < n && b < n && a < b {
                            couplings.push((a, b));
                        }
                    }
                }
            }
        }
        let grew = matrix.extend(couplings.iter().copied()).map_err(|_| StageFailure::LinearSolve);
        self.couplings = couplings;
        grew
    }

    /// Σ κ_k e_k b(d_k) at `x` [J], its forces added to `force` (model vertices) and its
    /// projected Hessian to `matrix` (whose pattern [`SurfaceContact::extend_pattern`] grew).
    pub fn evaluate(
        &mut self,
        collision: &CollisionModel,
        x: &[Vec3],
        force: &mut [Vec3],
        mut matrix: Option<&mut NewtonMatrix>,
    ) -> Result<f64, StageFailure> {
        self.cover(collision, x);
        let started = std::time::Instant::now();
        let n = x.len();
        let mut e = 0.0;
        for (c, kappa, mollifier) in &self.pairs {
            let p = self.points(c);
            let Some(pair) = self.active(c, *mollifier, &p)? else { continue };
            let (value, gradient, hessian): (f64, Vec12, Option<Mat12>) = match matrix {
                Some(_) => {
                    let (v, g, h) = pair.hessian(&p);
                    (v, g, Some(project_psd12(&h)))
                }
                None => {
                    let (v, g) = pair.gradient(&p);
                    (v, g, None)
                }
            };
            e += kappa * value;
            for (k, &i) in c.vertices.iter().enumerate() {
                if i < n {
                    force[i] -= Vec3::new(gradient[3 * k], gradient[3 * k + 1], gradient[3 * k + 2]) * *kappa;
                }
            }
            if let (Some(m), Some(h)) = (matrix.as_deref_mut(), hessian) {
                self.stats.hessians += 1;
                add_pair_blocks(m, &c.vertices, n, |a, b| h.fixed_view::<3, 3>(3 * a, 3 * b).into_owned() * *kappa);
            }
        }
        self.stats.pair_seconds += started.elapsed().as_secs_f64();
        Ok(e)
    }

    /// Multiplies every pair's barrier stiffness by `factor` (the adaptation of κ).
    pub fn scale_stiffness(&mut self, factor: f64) {
        self.vertex_stiffness.iter_mut().for_each(|k| *k *= factor);
        self.pairs.iter_mut().for_each(|p| p.1 *= factor);
    }

    /// The smallest distance of a pair closer than d̂ at `x` [m] (∞ when none is).
    pub fn closest(&mut self, collision: &CollisionModel, x: &[Vec3]) -> f64 {
        self.cover(collision, x);
        let mut closest = f64::INFINITY;
        for (c, _, _) in &self.pairs {
            let p = self.points(c);
            if box_gap(c.kind, &p) < self.d_hat {
                closest = closest.min(distance_type(c.kind, &p).0.sqrt());
            }
        }
        closest
    }

    /// The largest α ≤ 1 such that moving from `x` by `α dx` closes no pair's gap below
    /// `CCD_KEEP_FRACTION` of its distance; the pairs found serve the evaluations on the way.
    pub fn step_bound(&mut self, collision: &CollisionModel, x: &[Vec3], dx: &[Vec3]) -> f64 {
        // A step within the cover needs no search: the pairs already hold every one that comes
        // within d̂ along it.
        let covered = self.covered
            && x.iter().zip(dx).zip(&self.cover).all(|((p, d), (lo, hi))| {
                let q = p + d;
                (0..3).all(|k| lo[k] <= p[k].min(q[k]) && p[k].max(q[k]) <= hi[k])
            });
        self.start[..x.len()].copy_from_slice(x);
        for ((e, a), d) in self.end.iter_mut().zip(x).zip(dx) {
            *e = a + d;
        }
        if !covered {
            self.search(collision);
        }
        let started = std::time::Instant::now();
        let mut bound: f64 = 1.0;
        for (c, _, _) in &self.pairs {
            let (p0, p1) = (c.vertices.map(|i| self.start[i]), c.vertices.map(|i| self.end[i]));
            let travel = relative_travel(&p0, &p1);
            // The gap closes by at most twice the largest displacement: pairs it cannot close
            // to a tenth of d̂ need no query.
            if box_gap(c.kind, &p0) - 2.0 * travel > CCD_KEEP_FRACTION * self.d_hat {
                continue;
            }
            let (d2, _) = distance_type(c.kind, &p0);
            let options = CcdOptions { min_distance: CCD_KEEP_FRACTION * d2.sqrt().min(self.d_hat) };
            if d2.sqrt() - 2.0 * travel > options.min_distance {
                continue;
            }
            self.stats.ccd_queries += 1;
            if let Some(toi) = ccd(c.kind, &p0, &p1, &options) {
                bound = bound.min(toi);
            }
        }
        self.stats.search_seconds += started.elapsed().as_secs_f64();
        bound
    }

    /// The pairs touching at `x`, into `out`: their closest points, normal,
    /// Coulomb bound μ κ |∂(e b)/∂d| and damping (`mass`: the model vertices' lumped masses
    /// [kg]; `eliminated`: those moved by no contact).
    pub fn friction(
        &mut self,
        collision: &CollisionModel,
        x: &[Vec3],
        mass: &[f64],
        eliminated: &[bool],
        out: &mut Vec<PairFriction>,
    ) -> Result<(), StageFailure> {
        out.clear();
        self.cover(collision, x);
        let n = x.len();
        for (c, kappa, mollifier) in &self.pairs {
            let material = self.materials[Self::owner(collision, c.vertices[0]) * self.owners + Self::owner(collision, c.vertices[3])];
            let p = self.points(c);
            if self.active(c, *mollifier, &p)?.is_none() {
                continue;
            }
            let weights = closest_weights(c.kind, &p);
            let gap: Vec3 = (0..4).map(|k| p[k] * weights[k]).sum();
            let distance = gap.norm();
            if distance <= 0.0 {
                continue;
            }
            let (_, slope, curvature) = super::potential::barrier(distance, self.d_hat);
            let fade = mollifier.map_or(1.0, |eps| edge_mollifier(&p, eps));
            let bound = material.kinetic_friction * (-kappa * slope * fade).max(0.0);
            // The closest points' relative motion's inertia: 1/m = Σ w_k²/m_k over the vertices
            // contacts move.
            let inverse_mass: f64 =
                (0..4).filter(|&k| c.vertices[k] < n && !eliminated[c.vertices[k]]).map(|k| weights[k].powi(2) / mass[c.vertices[k]]).sum();
            let damping = if inverse_mass > 0.0 {
                super::potential::contact_damping(material.restitution, kappa * curvature * fade, 1.0 / inverse_mass)
            } else {
                0.0
            };
            if bound <= 0.0 && damping <= 0.0 {
                continue;
            }
            out.push(PairFriction { vertices: c.vertices, weights, normal: gap / distance, bound, damping });
        }
        Ok(())
    }
}

/// The barrier keeps every pair above this fraction of d̂ at the start of a run: a pair
/// starting deeper in the band would release the barrier's energy there as a kick (at 0.9 d̂
/// about m g d̂ per vertex, nothing; at 0.5 d̂ as much as a fall of 170 d̂), while a contact
/// at rest sits at about 0.98 d̂, so a state an implicit run ended in starts another.
pub const START_GAP_FRACTION: f64 = 0.9;

/// Every surface vertex's position (the model's `x`, then the obstacles' fixed points) and the
/// candidate pairs of the colliding surfaces whose boxes at those positions come within
/// 2 `reach` of each other (a search outside a run: built, used once).
fn static_candidates(collision: &CollisionModel, x: &[Vec3], reach: f64) -> (Vec<Vec3>, Vec<Candidate>) {
    let surfaces = &collision.surfaces;
    let mut all = x.to_vec();
    all.extend_from_slice(&surfaces.fixed_points);
    let mut hierarchies = SurfaceWorkspace::new(surfaces, &all);
    hierarchies.find_candidates(surfaces, &all, &all, reach);
    (all, hierarchies.candidates)
}

/// The smallest distance below `reach` between two primitives of one body's surface (not
/// sharing a vertex or a tet) at positions `x`, None when there is none.
pub(crate) fn rest_self_gap(collision: &CollisionModel, x: &[Vec3], reach: f64) -> Option<f64> {
    let surfaces = &collision.surfaces;
    if !surfaces.pairs.iter().any(|&(s, t)| s == t) {
        return None;
    }
    let (all, candidates) = static_candidates(collision, x, reach);
    let n = x.len();
    let same_body =
        |c: &Candidate| c.vertices.iter().all(|&i| i < n && collision.body_of_vertex(i) == collision.body_of_vertex(c.vertices[0]));
    candidates
        .iter()
        .filter(|c| same_body(c))
        .map(|c| distance_type(c.kind, &c.vertices.map(|i| all[i])).0.sqrt())
        .filter(|&d| d < reach)
        .reduce(f64::min)
}

/// Why `x` cannot start an implicit run: a colliding vertex within `START_GAP_FRACTION` d̂ of
/// a plane or obstacle, or a pair of surface primitives as close; None when none is.
pub(crate) fn start_too_close(collision: &CollisionModel, names: &[String], x: &[Vec3], d_hat: f64) -> Option<String> {
    let reach = START_GAP_FRACTION * d_hat;
    let body = |i: usize| &names[collision.body_of_vertex(i)];
    for &(i, _) in &collision.vertices {
        for (k, plane) in collision.planes.iter().enumerate() {
            let gap = plane.gap(x[i]);
            if gap < reach {
                return Some(format!("body '{}' vertex {i} is {gap:.3e} m from plane {k}", body(i)));
            }
        }
        for (k, obstacle) in collision.obstacles.iter().enumerate() {
            if let Some((face, d2)) = obstacle.nearest_face(x[i], reach) {
                return Some(format!("body '{}' vertex {i} is {:.3e} m from face {face} of obstacle {k}", body(i), d2.sqrt()));
            }
        }
    }
    let surfaces = &collision.surfaces;
    if surfaces.pairs.is_empty() {
        return None;
    }
    let (all, candidates) = static_candidates(collision, x, reach);
    let n = x.len();
    let owner = |i: usize| if i < n { format!("body '{}'", body(i)) } else { format!("obstacle {}", surfaces.fixed_owner[i - n]) };
    for c in &candidates {
        let p = c.vertices.map(|i| all[i]);
        let (d2, _) = distance_type(c.kind, &p);
        if d2 < reach * reach {
            let [a, b, _, d] = c.vertices;
            let what = match c.kind {
                PairKind::VertexFace => format!("vertex {a} of {} is {:.3e} m from a face of {}", owner(a), d2.sqrt(), owner(d)),
                PairKind::EdgeEdge => format!("edge {a}–{b} of {} is {:.3e} m from an edge of {}", owner(a), d2.sqrt(), owner(d)),
            };
            return Some(what);
        }
    }
    None
}

/// Adds `block(a, b)` (3×3, for the pair's points a, b) at the free model vertices' blocks.
pub(crate) fn add_pair_blocks(m: &mut NewtonMatrix, vertices: &[usize; 4], n: usize, block: impl Fn(usize, usize) -> Mat3) {
    for (a, &va) in vertices.iter().enumerate() {
        for (b, &vb) in vertices.iter().enumerate() {
            if va >= n || vb >= n {
                continue;
            }
            let (fa, fb) = (m.free_index[va], m.free_index[vb]);
            if fa == u32::MAX || fb == u32::MAX {
                continue;
            }
            let offset = m.block_offset(fa, fb).expect("the pattern was extended for the pair");
            m.add_block(fb, offset, &block(a, b));
        }
    }
}

/// The largest displacement of a pair's points from `p0` to `p1` once their common translation
/// is removed [m]: a distance changes by at most twice it (a body falling whole moves its
/// neighbouring primitives together, and they stay as far apart).
#[inline]
fn relative_travel(p0: &[Vec3; 4], p1: &[Vec3; 4]) -> f64 {
    let d: [Vec3; 4] = std::array::from_fn(|k| p1[k] - p0[k]);
    let mean = (d[0] + d[1] + d[2] + d[3]) / 4.0;
    d.iter().map(|v| (v - mean).norm()).fold(0.0, f64::max)
}

/// A lower bound of a pair's distance: the gap between its two primitives' boxes [m].
#[inline]
fn box_gap(kind: PairKind, p: &[Vec3; 4]) -> f64 {
    let split = match kind {
        PairKind::VertexFace => 1,
        PairKind::EdgeEdge => 2,
    };
    let (a, b) = p.split_at(split);
    let bound = |q: &[Vec3]| q.iter().skip(1).fold((q[0], q[0]), |(lo, hi), v| (lo.inf(v), hi.sup(v)));
    let ((alo, ahi), (blo, bhi)) = (bound(a), bound(b));
    let gap = (blo - ahi).sup(&(alo - bhi)).sup(&Vec3::zeros());
    gap.norm()
}

/// The weights of a pair's closest points: `Σ w_k p_k` = point on the first primitive minus
/// point on the second.
fn closest_weights(kind: PairKind, p: &[Vec3; 4]) -> [f64; 4] {
    match kind {
        PairKind::VertexFace => {
            let (_, w) = point_triangle(p[0], p[1], p[2], p[3]);
            [1.0, -w[0], -w[1], -w[2]]
        }
        PairKind::EdgeEdge => {
            let (_, s, t) = segment_segment(p[0], p[1], p[2], p[3]);
            [1.0 - s, s, t - 1.0, -t]
        }
    }
}

impl Persist for PairFriction {
    fn persist(&mut self, ar: &mut Archive<'_>) -> crate::error::Result<()> {
        ar.item(&mut self.vertices)?;
        ar.item(&mut self.weights)?;
        ar.item(&mut self.normal)?;
        ar.item(&mut self.bound)?;
        ar.item(&mut self.damping)
    }
}

impl Default for PairFriction {
    /// A placeholder that a checkpoint's load overwrites.
    fn default() -> Self {
        PairFriction { vertices: [0; 4], weights: [0.0; 4], normal: Vec3::zeros(), bound: 0.0, damping: 0.0 }
    }
}

/// The counters, not the seconds (those belong to the process that measured them).
impl Persist for ContactStats {
    fn persist(&mut self, ar: &mut Archive<'_>) -> crate::error::Result<()> {
        for count in [&mut self.searches, &mut self.candidates, &mut self.ccd_queries, &mut self.hessians, &mut self.friction_passes] {
            ar.item(count)?;
        }
        ar.item(&mut self.friction_residual)?;
        ar.item(&mut self.stiffness_scale)
    }
}

/// The search's ends, hierarchies, pairs and cover, each vertex's κ and the counters; the rest
/// positions, materials and d̂ are the model's.
impl Persist for SurfaceContact {
    fn persist(&mut self, ar: &mut Archive<'_>) -> crate::error::Result<()> {
        ar.fixed(&mut self.start)?;
        ar.fixed(&mut self.end)?;
        ar.item(&mut self.hierarchies)?;
        ar.item(&mut self.pairs)?;
        ar.fixed(&mut self.cover)?;
        ar.item(&mut self.covered)?;
        ar.fixed(&mut self.vertex_stiffness)?;
        ar.item(&mut self.couplings)?;
        ar.item(&mut self.stats)
    }
}
