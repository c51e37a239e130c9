//! Candidate pairs kept over steps (docs/physics.md §9, "Kept pairs"): the explicit path asks,
//! twice a step, for every primitive pair of the colliding surfaces that can come within a
//! distance d of each other (the contacts' reach, or continuous detection's minimum separation)
//! during the step. Searching the hierarchies each time costs far more than the force loop on a
//! surface that touches nothing, so a search keeps the pairs within d + s at the positions it
//! ran at (s, the slack, a fraction of the mean edge length), and its list holds for as long as
//! no vertex has moved by more than half the slack since (a Verlet list, in molecular dynamics'
//! terms):
//!
//! - a pair's distance shrinks by at most the largest displacement of a vertex of each of its
//!   primitives (every point of a primitive is an average of its corners), so a pair further
//!   apart than d + s at the search stays further than d while the displacements of the two
//!   surfaces add up to at most s;
//! - within one surface (self-collision) distance does not change under a rigid motion, so
//!   displacement is measured after the surface's rigid motion since the search is taken out
//!   (the rotation fitted to its vertices each query, by nalgebra's `Rotation3::from_matrix_eps`
//!   from the last one): a swinging, falling body keeps its list for as long as it deforms little;
//! - between surfaces displacement is measured in the world, from a reference each surface
//!   keeps (retaken, with its pairs searched again, once a vertex is half its slack away).
//!
//! Positions move linearly over a step and the displacements are convex in time, so checking
//! them at the step's two ends covers the whole step. A list holds every pair the hierarchies
//! would find within d, in the hierarchies' order (a search filters the same traversal), so the
//! contacts and impacts found from it are the ones a search every step would find.
//!
//! The same bound, vertex by vertex, thins what a query hands on: a kept pair at distance D at
//! the search is still further than d when D less the largest displacement of a corner of each
//! primitive exceeds d, and then it gives no contact and no impact. So each kept pair keeps its
//! distance at the search, each query measures every vertex's displacement, and only the pairs
//! that can come within d go on to the narrow phase (continuous detection, contact geometry).

use nalgebra::{Matrix3, Rotation3};

use super::ccd::PairKind;
use super::distance::{point_triangle_sq, segment_segment_sq};
use super::surfaces::{Candidate, CollisionSurfaces, SearchKey, SurfaceWorkspace};
use crate::Vec3;

/// A surface's slack as a fraction of its mean edge length: pairs up to this much further
/// apart than asked are kept. Non-adjacent primitives of a surface are most of an edge apart,
/// so a quarter of one keeps few of them, and lets vertices move an eighth of an edge before a
/// search.
pub const SLACK_EDGES: f64 = 0.25;
/// When a step moves a surface further than its slack allows, the search after it keeps this
/// many times that displacement, so the next steps (of about the same size) keep the list.
const SLACK_GROWTH: f64 = 2.0;
/// Angular tolerance [rad] and iteration cap of the rotation fit (started from the last
/// fitted rotation, it converges in one or two): the fit only needs to be close, since the
/// displacement that decides is measured after it, whatever rotation it found.
const ROTATION_FIT_TOLERANCE: f64 = 1e-9;
const ROTATION_FIT_ITERATIONS: usize = 16;

/// Where the world displacement of a surface's vertices (for its pairs with other surfaces) is
/// measured from.
#[derive(Debug, Clone, Default)]
struct Reference {
    /// Positions of the surface's vertices, in the order of `CollisionSurface::vertices` [m];
    /// empty until the first query.
    x: Vec<Vec3>,
    /// Raised whenever `x` is retaken: pairs searched against an older reference search again.
    epoch: u64,
    /// The largest distance of a vertex from `x` at the current query's start, and over its
    /// whole motion [m].
    at_start: f64,
    drift: f64,
    /// Each vertex's distance from `x` over the current query's motion (the larger of its
    /// ends) [m].
    drifts: Vec<f64>,
}

/// A surface pair's kept candidates and what they hold for.
#[derive(Debug, Clone, Default)]
struct PairList {
    /// Whether a search has filled `candidates` (not before the first query, nor after a
    /// checkpoint's load).
    searched: bool,
    /// The distance the search was for, and the slack kept beyond it [m].
    needed: f64,
    slack: f64,
    /// Between two surfaces: each one's reference epoch at the search and its displacement from
    /// that reference at the search [m] (zero for a fixed surface).
    epochs: [u64; 2],
    base: [f64; 2],
    /// Within one surface: its vertices at the search less their centroid [m], and the
    /// rotation fitted at the last query (the next fit's guess).
    frame: Vec<Vec3>,
    rotation: Rotation3<f64>,
    /// The pairs within `needed + slack` at the search, in the hierarchies' order, and their
    /// distances then [m].
    candidates: Vec<Candidate>,
    distances: Vec<f64>,
    /// Within one surface: each vertex's distance from where the fitted rigid motion puts it,
    /// at the query's start or end, the larger [m] (in the order of `CollisionSurface::vertices`).
    residuals: Vec<f64>,
}

/// The kept candidate pairs of a model's colliding surfaces.
#[derive(Debug, Clone)]
pub struct KeptPairs {
    workspace: SurfaceWorkspace,
    /// Each surface's slack (`SLACK_EDGES` of its mean edge length at the start; zero for a
    /// fixed surface, which does not move) [m].
    slack: Vec<f64>,
    /// Whether each surface is in a pair with another (only then is its reference kept).
    paired: Vec<bool>,
    references: Vec<Reference>,
    lists: Vec<PairList>,
    /// Scratch of a search: the pairs the hierarchies give, and those within reach with their
    /// places in the per-primitive order and their distances [m].
    pairs_found: Vec<(SearchKey, Candidate)>,
    found: Vec<(SearchKey, Candidate, f64)>,
    /// Scratch of a query: how far each point (the model's vertices, then the fixed points) may
    /// be from where the search of the list being read saw it [m].
    moved: Vec<f64>,
    /// The candidates of the last query.
    pub candidates: Vec<Candidate>,
    /// Searches run (one per surface pair searched), for the statistics.
    pub searches: u64,
    /// The candidates those searches kept, summed.
    pub kept: u64,
}

impl KeptPairs {
    /// Kept pairs of `surfaces`, with hierarchies built at positions `x` (the model's vertices,
    /// then the fixed points).
    pub fn new(surfaces: &CollisionSurfaces, x: &[Vec3]) -> KeptPairs {
        let slack = surfaces
            .surfaces
            .iter()
            .map(|s| {
                let total: f64 = s.edges.iter().map(|&[a, b]| (x[a] - x[b]).norm()).sum();
                if s.fixed || s.edges.is_empty() {
                    0.0
                } else {
                    SLACK_EDGES * total / s.edges.len() as f64
                }
            })
            .collect();
        let mut paired = vec![false; surfaces.surfaces.len()];
        for &(s, t) in surfaces.pairs.iter().filter(|(s, t)| s != t) {
            paired[s] = true;
            paired[t] = true;
        }
        KeptPairs {
            workspace: SurfaceWorkspace::new(surfaces, x),
            slack,
            paired,
            references: vec![Reference::default(); surfaces.surfaces.len()],
            lists: vec![PairList { rotation: Rotation3::identity(), ..Default::default() }; surfaces.pairs.len()],
            pairs_found: Vec::new(),
            found: Vec::new(),
            moved: vec![0.0; x.len()],
            candidates: Vec::new(),
            searches: 0,
            kept: 0,
        }
    }

    /// Forgets every list (after a checkpoint's load): the next query searches. The lists are
    /// not saved, since the pairs a query gives do not depend on them.
    pub fn forget(&mut self) {
        self.lists.iter_mut().for_each(|l| l.searched = false);
        self.references.iter_mut().for_each(|r| r.x.clear());
    }

    /// Puts in `candidates` every primitive pair of the tested surface pairs that can come
    /// within `needed` of each other on the linear motion from `x0` to `x1` (and some others
    /// further), each once: surface pairs in the model's order, each in the order of
    /// [`SurfaceWorkspace::search_pair`].
    pub fn find(&mut self, surfaces: &CollisionSurfaces, x0: &[Vec3], x1: &[Vec3], needed: f64) {
        for (k, surface) in surfaces.surfaces.iter().enumerate() {
            if self.paired[k] && !surface.fixed {
                self.references[k].update(&surface.vertices, x0, x1, 0.5 * self.slack[k]);
            }
        }
        self.candidates.clear();
        for (p, &(s, t)) in surfaces.pairs.iter().enumerate() {
            let holds = if s == t { self.self_pair_holds(surfaces, p, x0, x1, needed) } else { self.pair_holds(surfaces, p, needed) };
            if let Err(slack) = holds {
                self.search(surfaces, p, x0, needed, slack);
            }
            self.hand_on(surfaces, p, needed);
        }
    }

    /// Appends to `candidates` the kept pairs of pair `p` that can come within `needed` on this
    /// query's motion: distance at the search less the largest displacement since of a corner
    /// of each primitive (every point of a primitive is an average of its corners).
    fn hand_on(&mut self, surfaces: &CollisionSurfaces, p: usize, needed: f64) {
        let (s, t) = surfaces.pairs[p];
        let list = &self.lists[p];
        let moved = &mut self.moved;
        if s == t {
            for (&i, &r) in surfaces.surfaces[s].vertices.iter().zip(&list.residuals) {
                moved[i] = r;
            }
        } else {
            // A vertex is within its drift of the reference, which was within `base` of where
            // the search saw it. A fixed surface's entries stay at the zero they start with (it is
            // in no self pair, and only moving surfaces are written here).
            for (k, base) in [(s, list.base[0]), (t, list.base[1])] {
                if !surfaces.surfaces[k].fixed {
                    for (&i, &d) in surfaces.surfaces[k].vertices.iter().zip(&self.references[k].drifts) {
                        moved[i] = base + d;
                    }
                }
            }
        }
        let largest = |v: &[usize]| v.iter().map(|&i| moved[i]).fold(0.0, f64::max);
        for (c, &distance) in list.candidates.iter().zip(&list.distances) {
            let (a, b) = match c.kind {
                PairKind::VertexFace => (largest(&c.vertices[..1]), largest(&c.vertices[1..])),
                PairKind::EdgeEdge => (largest(&c.vertices[..2]), largest(&c.vertices[2..])),
            };
            if distance - a - b <= needed {
                self.candidates.push(*c);
            }
        }
    }

    /// Surface `k`'s reference epoch and its displacement from the reference at the query's
    /// start and over its motion (zeros for a fixed surface).
    fn motion(&self, surfaces: &CollisionSurfaces, k: usize) -> (u64, f64, f64) {
        if surfaces.surfaces[k].fixed {
            return (0, 0.0, 0.0);
        }
        let r = &self.references[k];
        (r.epoch, r.at_start, r.drift)
    }

    /// Whether the list of pair `p` (two surfaces) holds for this query; if not, the slack its
    /// search should keep.
    fn pair_holds(&self, surfaces: &CollisionSurfaces, p: usize, needed: f64) -> Result<(), f64> {
        let (s, t) = surfaces.pairs[p];
        let list = &self.lists[p];
        let ((epoch_s, start_s, drift_s), (epoch_t, start_t, drift_t)) = (self.motion(surfaces, s), self.motion(surfaces, t));
        // Each vertex is within base + drift of where the search saw it.
        let moved = list.base[0] + drift_s + list.base[1] + drift_t;
        if list.searched && needed <= list.needed && list.epochs == [epoch_s, epoch_t] && moved <= list.slack {
            return Ok(());
        }
        // A search at the step's start: each vertex then moves at most its drift plus its
        // distance from the reference there.
        let this_step = start_s + drift_s + start_t + drift_t;
        Err((self.slack[s] + self.slack[t]).max(SLACK_GROWTH * this_step))
    }

    /// Whether the list of self pair `p` holds for this query (fitting the surface's rigid
    /// motion since the search); if not, the slack its search should keep.
    fn self_pair_holds(&mut self, surfaces: &CollisionSurfaces, p: usize, x0: &[Vec3], x1: &[Vec3], needed: f64) -> Result<(), f64> {
        let (s, _) = surfaces.pairs[p];
        let vertices = &surfaces.surfaces[s].vertices;
        let list = &mut self.lists[p];
        if list.searched && needed <= list.needed && list.frame.len() == vertices.len() {
            // Both primitives of a pair move by at most the residual.
            let residual = list.fit_frame(vertices, x0, x1);
            if 2.0 * residual <= list.slack {
                return Ok(());
            }
        }
        // A search at the step's start: the frame is the surface there, and the slack must
        // hold this step's motion in it.
        list.set_frame(vertices, x0);
        let residual = list.fit_frame(vertices, x0, x1);
        Err(self.slack[s].max(SLACK_GROWTH * 2.0 * residual))
    }

    /// Searches pair `p` at positions `x0`, keeping the pairs within `needed + slack`.
    fn search(&mut self, surfaces: &CollisionSurfaces, p: usize, x0: &[Vec3], needed: f64, slack: f64) {
        let (s, t) = surfaces.pairs[p];
        let keep = needed + slack;
        // Primitives within `keep` have boxes within `keep` of each other in every axis.
        let margin = 0.5 * keep;
        self.workspace.refit(surfaces, s, x0, x0, margin);
        if t != s {
            self.workspace.refit(surfaces, t, x0, x0, margin);
        }
        self.pairs_found.clear();
        self.workspace.search_pair_keyed(surfaces, (s, t), x0, margin, &mut self.pairs_found);
        self.found.clear();
        self.found.extend(self.pairs_found.iter().filter_map(|&(key, c)| {
            let v = c.vertices.map(|i| x0[i]);
            let d2 = match c.kind {
                PairKind::VertexFace => point_triangle_sq(v[0], v[1], v[2], v[3]),
                PairKind::EdgeEdge => segment_segment_sq(v[0], v[1], v[2], v[3]),
            };
            (d2 <= keep * keep).then(|| (key, c, d2.sqrt()))
        }));
        // In the order of a query per primitive (`SurfaceWorkspace::search_pair`): contacts and
        // the earliest impact among equals come out as a search every step would give them.
        self.found.sort_unstable_by_key(|(key, _, _)| *key);
        let list = &mut self.lists[p];
        list.candidates.clear();
        list.candidates.extend(self.found.iter().map(|(_, c, _)| *c));
        list.distances.clear();
        list.distances.extend(self.found.iter().map(|(_, _, d)| *d));
        list.searched = true;
        list.needed = needed;
        list.slack = slack;
        // (A self pair's frame was set at `x0` by `self_pair_holds`.)
        if s != t {
            let ((epoch_s, start_s, _), (epoch_t, start_t, _)) = (self.motion(surfaces, s), self.motion(surfaces, t));
            let list = &mut self.lists[p];
            list.epochs = [epoch_s, epoch_t];
            list.base = [start_s, start_t];
        }
        self.searches += 1;
        self.kept += self.lists[p].candidates.len() as u64;
    }
}

impl PairList {
    /// Makes the surface's `vertices` at `x` the frame's reference.
    fn set_frame(&mut self, vertices: &[usize], x: &[Vec3]) {
        let centroid = vertices.iter().map(|&i| x[i]).sum::<Vec3>() / vertices.len() as f64;
        self.frame.clear();
        self.frame.extend(vertices.iter().map(|&i| x[i] - centroid));
        self.rotation = Rotation3::identity();
    }

    /// Fits the rigid motion from the frame's reference to the `vertices` at `x1` (a rotation
    /// about the centroids), puts each vertex's distance, at `x0` or `x1`, from its reference
    /// position so moved in `residuals`, and returns the largest [m].
    fn fit_frame(&mut self, vertices: &[usize], x0: &[Vec3], x1: &[Vec3]) -> f64 {
        let centroid = vertices.iter().map(|&i| x1[i]).sum::<Vec3>() / vertices.len() as f64;
        let covariance: Matrix3<f64> = vertices.iter().zip(&self.frame).map(|(&i, y)| (x1[i] - centroid) * y.transpose()).sum();
        self.rotation = Rotation3::from_matrix_eps(&covariance, ROTATION_FIT_TOLERANCE, ROTATION_FIT_ITERATIONS, self.rotation);
        // x ≈ R·y + centroid.
        self.residuals.clear();
        let mut residual = 0.0_f64;
        for (&i, y) in vertices.iter().zip(&self.frame) {
            let placed = self.rotation * y + centroid;
            let r = (x0[i] - placed).norm().max((x1[i] - placed).norm());
            self.residuals.push(r);
            residual = residual.max(r);
        }
        residual
    }
}

impl Reference {
    /// Measures the displacement of the surface's `vertices` from the reference over the
    /// motion from `x0` to `x1`; retakes the reference at `x0` when it exceeds `limit`.
    fn update(&mut self, vertices: &[usize], x0: &[Vec3], x1: &[Vec3], limit: f64) {
        if self.x.len() != vertices.len() {
            self.retake(vertices, x0);
        }
        self.measure(vertices, x0, x1);
        // (A NaN displacement retakes too.)
        if self.drift.is_nan() || self.drift > limit {
            self.retake(vertices, x0);
            self.measure(vertices, x0, x1);
        }
    }

    fn retake(&mut self, vertices: &[usize], x: &[Vec3]) {
        self.x.clear();
        self.x.extend(vertices.iter().map(|&i| x[i]));
        self.epoch += 1;
    }

    fn measure(&mut self, vertices: &[usize], x0: &[Vec3], x1: &[Vec3]) {
        let (mut at_start, mut drift) = (0.0_f64, 0.0_f64);
        self.drifts.clear();
        for (&i, r) in vertices.iter().zip(&self.x) {
            let d0 = (x0[i] - r).norm();
            let d = d0.max((x1[i] - r).norm());
            self.drifts.push(d);
            at_start = at_start.max(d0);
            drift = drift.max(d);
        }
        (self.at_start, self.drift) = (at_start, drift);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::CollisionSurface;
    use crate::mesh::{box_grid, BoxParams, Surface, TetsPerCube};

    /// Uniform numbers in [0, 1) from a fixed seed.
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Two slabs of 4×4×1 cells side by side (self-collision on each, and between them) and a
    /// fixed one below, numbered as a model's vertices then fixed points.
    fn three_slabs() -> (CollisionSurfaces, Vec<Vec3>) {
        let mesh = box_grid(&BoxParams { size: [1.0, 1.0, 0.25], cells: [4, 4, 1], tets_per_cube: TetsPerCube::Six }).unwrap();
        let faces = Surface::of(&mesh).face_vertices;
        let n = mesh.vertex_x.len();
        let mut x = Vec::new();
        let mut surfaces = Vec::new();
        for (k, offset) in [Vec3::new(0.0, 0.0, 0.3), Vec3::new(1.05, 0.0, 0.3), Vec3::new(0.5, 0.0, -0.2)].into_iter().enumerate() {
            x.extend(mesh.vertex_x.iter().map(|p| p + offset));
            let shift = |f: &[usize; 3]| f.map(|i| i + k * n);
            let mut surface = CollisionSurface::new(k, faces.iter().map(shift).collect());
            if k < 2 {
                surface = surface.with_tets(mesh.tet_vertices.iter().map(|t| t.map(|i| i + k * n)));
            } else {
                surface.fixed = true;
            }
            surfaces.push(surface);
        }
        let fixed_points = x[2 * n..].to_vec();
        let surfaces =
            CollisionSurfaces { surfaces, pairs: vec![(0, 0), (0, 1), (1, 1), (0, 2), (1, 2)], fixed_points, fixed_owner: vec![0; n] };
        (surfaces, x)
    }

    fn distance(c: &Candidate, x: &[Vec3]) -> f64 {
        let v = c.vertices.map(|i| x[i]);
        match c.kind {
            PairKind::VertexFace => point_triangle_sq(v[0], v[1], v[2], v[3]),
            PairKind::EdgeEdge => segment_segment_sq(v[0], v[1], v[2], v[3]),
        }
        .sqrt()
    }

    /// Over 300 steps of a motion that swings, falls, squeezes and shakes the two free slabs
    /// (each step moving vertices by up to a tenth of an edge, so lists are kept and searched
    /// again), every pair that comes within the distance asked for — at either end of a step or
    /// at three times inside it — is among the kept candidates, in the order of a search of
    /// every pair; lists are kept across most steps; and queries hand on fewer pairs than the
    /// lists keep (the pairs further than the distance asked plus what their corners moved).
    #[test]
    fn kept_candidates_hold_every_near_pair_in_search_order() {
        let (surfaces, rest) = three_slabs();
        let n = rest.len() - surfaces.fixed_points.len();
        let mut kept = KeptPairs::new(&surfaces, &rest);
        let mut reference = SurfaceWorkspace::new(&surfaces, &rest);
        let mut next = uniform(7);
        let noise: Vec<Vec3> = (0..rest.len()).map(|_| Vec3::new(next() - 0.5, next() - 0.5, next() - 0.5)).collect();
        let place = |k: usize| -> Vec<Vec3> {
            let t = k as f64 * 0.01;
            let turn = Rotation3::from_axis_angle(&Vec3::y_axis(), 0.6 * t) * Rotation3::from_axis_angle(&Vec3::z_axis(), 0.3 * t);
            rest.iter()
                .enumerate()
                .map(|(i, p)| {
                    if i >= n {
                        return *p;
                    }
                    // Squeezed towards the fixed slab and the other one, shaken, falling.
                    let squeeze = Vec3::new(1.0 - 0.04 * t * (1.0 + (i % 3) as f64), 1.0, 1.0 - 0.15 * t);
                    let shaken = p.component_mul(&squeeze) + 0.02 * (5.0 * t).sin() * noise[i];
                    let centre = if i < n / 2 { Vec3::new(0.5, 0.5, 0.42) } else { Vec3::new(1.55, 0.5, 0.42) };
                    turn * (shaken - centre) + centre - Vec3::new(0.0, 0.0, 0.1 * t * t)
                })
                .collect()
        };
        let needed = 0.02;
        let mut near_pairs_seen = 0;
        let (mut listed, mut handed_on) = (0, 0);
        for step in 0..300 {
            let (x0, x1) = (place(step), place(step + 1));
            kept.find(&surfaces, &x0, &x1, needed);
            let found: std::collections::HashSet<Candidate> = kept.candidates.iter().copied().collect();
            assert_eq!(found.len(), kept.candidates.len(), "step {step}: a candidate came twice");
            // Every pair near at a sampled time, from a search every step (swept boxes grown by
            // more than half the distance asked for), in that search's order.
            reference.find_candidates(&surfaces, &x0, &x1, 0.05);
            let sampled: Vec<Vec<Vec3>> =
                [0.0, 0.25, 0.5, 0.75, 1.0].iter().map(|&tau| x0.iter().zip(&x1).map(|(a, b)| a + (b - a) * tau).collect()).collect();
            let near = |c: &Candidate| sampled.iter().any(|x| distance(c, x) <= needed);
            let expected: Vec<Candidate> = reference.candidates.iter().filter(|c| near(c)).copied().collect();
            let kept_near: Vec<Candidate> = kept.candidates.iter().filter(|c| near(c)).copied().collect();
            assert_eq!(kept_near, expected, "step {step}");
            near_pairs_seen += expected.len();
            listed += kept.lists.iter().map(|l| l.candidates.len()).sum::<usize>();
            handed_on += kept.candidates.len();
        }
        assert!(near_pairs_seen > 100, "the motion brings pairs near ({near_pairs_seen})");
        let pairs = surfaces.pairs.len() as u64;
        assert!(kept.searches < 300 * pairs / 3, "{} searches of {} pairs over 300 steps", kept.searches, pairs);
        assert!(kept.searches > pairs, "the motion makes lists expire ({} searches)", kept.searches);
        // Lists keep pairs up to a quarter of an edge beyond the distance asked, and a step moves
        // vertices by at most a tenth of one: most kept pairs stay out of reach.
        assert!(2 * handed_on < listed, "{handed_on} pairs handed on of {listed} kept");
    }
}
