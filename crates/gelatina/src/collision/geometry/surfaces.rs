//! Body surfaces as collision primitives (docs/physics.md §9): each colliding body's boundary triangles,
//! their edges and vertices; and the broad phase that finds which vertex–face and edge–edge
//! pairs may touch, between bodies and within one (self-collision): each surface keeps a
//! bounding-volume hierarchy over its faces and one over its edges, refit to the current boxes;
//! every vertex is queried against the other surface's faces and every edge against its edges,
//! so each pair comes out once.

use std::collections::HashSet;

use super::bvh::{Aabb, Bvh};
use super::ccd::PairKind;
use crate::checkpoint::{Archive, Persist};
use crate::error::Result;
use crate::Vec3;

/// An obstacle's edge whose faces bend by less than this (the opposite vertex's height over the
/// other face's plane, relative to the edge's length) is flat.
pub const FLAT_EDGE: f64 = 1e-3;

/// The boundary of one colliding body, or a fixed obstacle's surface.
#[derive(Debug, Clone)]
pub struct CollisionSurface {
    /// The body's index (or the obstacle's, when `fixed`).
    pub body: usize,
    /// A fixed obstacle: its vertices (indices past the model's vertices) do not move, and only
    /// its vertices against body faces and its edges against body edges are searched here (body
    /// vertices against its faces are found by the obstacle's own hierarchy).
    pub fixed: bool,
    /// Boundary triangles, outward, global vertex indices.
    pub faces: Vec<[usize; 3]>,
    /// Edges `(lo, hi)` of the triangles, each once.
    pub edges: Vec<[usize; 2]>,
    /// The triangles' vertices, each once.
    pub vertices: Vec<usize>,
    /// The body's tets (sorted corners): within one body, a vertex and a face, or two edges, of
    /// one tet are not paired — the volume barrier keeps them apart (they meet only if the tet
    /// inverts), and a strongly squeezed tet would otherwise read as a self-contact.
    tets: HashSet<[usize; 4]>,
}

impl CollisionSurface {
    /// The surface of `body` from its boundary triangles.
    pub fn new(body: usize, faces: Vec<[usize; 3]>) -> CollisionSurface {
        let mut edges: Vec<[usize; 2]> =
            faces.iter().flat_map(|f| [0, 1, 2].map(|k| [f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3])])).collect();
        edges.sort_unstable();
        edges.dedup();
        let mut vertices: Vec<usize> = faces.iter().flatten().copied().collect();
        vertices.sort_unstable();
        vertices.dedup();
        CollisionSurface { body, fixed: false, faces, edges, vertices, tets: HashSet::new() }
    }

    /// The same surface, knowing its body's tets (global indices) for self-collision.
    pub fn with_tets(self, tets: impl Iterator<Item = [usize; 4]>) -> CollisionSurface {
        let tets = tets
            .map(|mut t| {
                t.sort_unstable();
                t
            })
            .collect();
        CollisionSurface { tets, ..self }
    }

    /// Adds `offset` to every vertex index (an obstacle's surface, built on its own points,
    /// numbered after the model's vertices).
    pub fn renumber(&mut self, offset: usize) {
        self.faces.iter_mut().flatten().for_each(|i| *i += offset);
        self.edges.iter_mut().flatten().for_each(|i| *i += offset);
        self.vertices.iter_mut().for_each(|i| *i += offset);
    }

    /// Whether the four vertices are the corners of one of the body's tets.
    fn one_tet(&self, mut v: [usize; 4]) -> bool {
        if self.tets.is_empty() {
            return false;
        }
        v.sort_unstable();
        self.tets.contains(&v)
    }

    /// The surface of obstacle `obstacle` (faces indexing `points`), keeping only its sharp features: edges on the boundary of the
    /// mesh or convex by more than `FLAT_EDGE` (a flat or concave edge cannot pierce a face that
    /// its own faces do not stop first), and their vertices.
    pub fn fixed(obstacle: usize, faces: Vec<[usize; 3]>, points: &[Vec3]) -> CollisionSurface {
        let mut sides: std::collections::HashMap<[usize; 2], Vec<usize>> = std::collections::HashMap::new();
        for (fi, f) in faces.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                sides.entry([a.min(b), a.max(b)]).or_default().push(fi);
            }
        }
        let convex = |e: &[usize; 2], f: usize, g: usize| {
            let [a, b, c] = faces[f].map(|i| points[i]);
            let normal = (b - a).cross(&(c - a)).normalize();
            let opposite = faces[g].iter().copied().find(|i| !e.contains(i)).expect("a face has a vertex off its edge");
            let length = (points[e[0]] - points[e[1]]).norm();
            normal.dot(&(points[opposite] - a)) < -FLAT_EDGE * length
        };
        let mut surface = CollisionSurface { fixed: true, ..CollisionSurface::new(obstacle, faces.clone()) };
        surface.edges.retain(|e| match sides[e].as_slice() {
            [f, g] => convex(e, *f, *g),
            _ => true,
        });
        let mut vertices: Vec<usize> = surface.edges.iter().flatten().copied().collect();
        vertices.sort_unstable();
        vertices.dedup();
        surface.vertices = vertices;
        surface
    }
}

/// The colliding surfaces of a model and which pairs of them are tested.
#[derive(Debug, Clone, Default)]
pub struct CollisionSurfaces {
    /// One per colliding body.
    pub surfaces: Vec<CollisionSurface>,
    /// Pairs (s, t), s ≤ t, of surfaces that collide; (s, s) is self-collision. Fixed
    /// surfaces come after the bodies', so in a pair with one it is t.
    pub pairs: Vec<(usize, usize)>,
    /// Positions [m] of the fixed surfaces' vertices: vertex index `n + k` (n the model's vertex
    /// count) is `fixed_points[k]`.
    pub fixed_points: Vec<Vec3>,
    /// The obstacle each fixed point belongs to.
    pub fixed_owner: Vec<usize>,
}

/// A primitive pair that may touch: a vertex and a face's corners, or two edges' ends (global
/// vertex indices, in the order of [`PairKind`]); ordered (by kind, then vertices) so sets of
/// them are saved sorted, and the default a placeholder a checkpoint's load overwrites.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Candidate {
    /// Vertex–face or edge–edge.
    pub kind: PairKind,
    /// The four vertices.
    pub vertices: [usize; 4],
}

/// A hierarchy with the boxes it was last refit to.
#[derive(Debug, Clone)]
struct Boxed {
    bvh: Bvh,
    boxes: Vec<Aabb>,
}

impl Boxed {
    fn new(boxes: Vec<Aabb>) -> Boxed {
        Boxed { bvh: Bvh::new(&boxes), boxes }
    }

    /// Refits to the boxes that `items` sweep from `x0` to `x1`, grown by `margin`.
    fn refit<const K: usize>(&mut self, items: &[[usize; K]], x0: &[Vec3], x1: &[Vec3], margin: f64) {
        for (b, item) in self.boxes.iter_mut().zip(items) {
            *b = swept(item, x0, x1, margin);
        }
        self.bvh.refit(&self.boxes);
    }
}

/// The box of `points` over the linear motion from `x0` to `x1`, grown by `margin`.
fn swept(points: &[usize], x0: &[Vec3], x1: &[Vec3], margin: f64) -> Aabb {
    let mut b = Aabb::EMPTY;
    for &i in points {
        b.lo = b.lo.inf(&x0[i]).inf(&x1[i]);
        b.hi = b.hi.sup(&x0[i]).sup(&x1[i]);
    }
    Aabb { lo: b.lo - Vec3::repeat(margin), hi: b.hi + Vec3::repeat(margin) }
}

/// The hierarchies of the surfaces and the scratch of the broad phase.
#[derive(Debug, Clone, Default)]
pub struct SurfaceWorkspace {
    faces: Vec<Boxed>,
    edges: Vec<Boxed>,
    /// The margin of the last search.
    margin: Option<f64>,
    /// The candidates of the last search.
    pub candidates: Vec<Candidate>,
}

impl SurfaceWorkspace {
    /// Hierarchies over the surfaces' faces and edges at positions `x`.
    pub fn new(surfaces: &CollisionSurfaces, x: &[Vec3]) -> SurfaceWorkspace {
        let faces = surfaces.surfaces.iter().map(|s| Boxed::new(s.faces.iter().map(|f| swept(f, x, x, 0.0)).collect())).collect();
        let edges = surfaces.surfaces.iter().map(|s| Boxed::new(s.edges.iter().map(|e| swept(e, x, x, 0.0)).collect())).collect();
        SurfaceWorkspace { faces, edges, margin: None, candidates: Vec::new() }
    }

    /// Finds every primitive pair of the tested surface pairs whose boxes over the motion from
    /// `x0` to `x1` (linear), grown by `margin`, overlap, into `candidates`, each once.
    /// Primitives that share a vertex are not paired (they touch by construction).
    pub fn find_candidates(&mut self, surfaces: &CollisionSurfaces, x0: &[Vec3], x1: &[Vec3], margin: f64) {
        for (k, surface) in surfaces.surfaces.iter().enumerate() {
            // A fixed surface's boxes only grow with the margin, once.
            if !surface.fixed || self.margin != Some(margin) {
                self.faces[k].refit(&surface.faces, x0, x1, margin);
                self.edges[k].refit(&surface.edges, x0, x1, margin);
            }
        }
        self.margin = Some(margin);
        self.candidates.clear();
        let out = &mut self.candidates;
        for &(s, t) in &surfaces.pairs {
            let (sa, sb) = (&surfaces.surfaces[s], &surfaces.surfaces[t]);
            // Vertices of each against the faces of the other (once within one surface).
            let directions: &[(&CollisionSurface, &CollisionSurface, &Boxed)] = if s == t {
                &[(sa, sa, &self.faces[s])]
            } else if sb.fixed {
                &[(sb, sa, &self.faces[s])]
            } else {
                &[(sa, sb, &self.faces[t]), (sb, sa, &self.faces[s])]
            };
            for &(from, to, faces) in directions {
                for &p in &from.vertices {
                    faces.bvh.for_each_overlapping(&swept(&[p], x0, x1, margin), &faces.boxes, |f| {
                        let face = to.faces[f];
                        let vertices = [p, face[0], face[1], face[2]];
                        let adjacent = face.contains(&p) || (s == t && from.one_tet(vertices));
                        if !adjacent {
                            out.push(Candidate { kind: PairKind::VertexFace, vertices });
                        }
                    });
                }
            }
            let (edges_a, edges_b) = (&self.edges[s], &self.edges[t]);
            for (ia, a) in sa.edges.iter().enumerate() {
                edges_b.bvh.for_each_overlapping(&edges_a.boxes[ia], &edges_b.boxes, |ib| {
                    let b = sb.edges[ib];
                    // Within one surface each unordered pair once.
                    let vertices = [a[0], a[1], b[0], b[1]];
                    if (s != t || (ib > ia && !sa.one_tet(vertices))) && !a.iter().any(|v| b.contains(v)) {
                        out.push(Candidate { kind: PairKind::EdgeEdge, vertices });
                    }
                });
            }
        }
    }
}

impl Persist for Candidate {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        let tag = ar.tag(self.kind as u64, 2, "a candidate pair's kind")?;
        self.kind = if tag == 0 { PairKind::VertexFace } else { PairKind::EdgeEdge };
        ar.item(&mut self.vertices)
    }
}

/// The leaves' boxes, the last margin and candidates; the hierarchies' own bounds are refit
/// from the boxes on load (their topology is the one built at the model's start).
impl Persist for SurfaceWorkspace {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        for boxed in self.faces.iter_mut().chain(&mut self.edges) {
            ar.fixed(&mut boxed.boxes)?;
            if ar.is_loading() {
                boxed.bvh.refit(&boxed.boxes);
            }
        }
        ar.item(&mut self.margin)?;
        ar.item(&mut self.candidates)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two unit squares (two triangles each), the second `offset` above the first.
    fn two_squares(offset: f64) -> (CollisionSurfaces, Vec<Vec3>) {
        let mut x = Vec::new();
        for z in [0.0, offset] {
            x.extend([Vec3::new(0.0, 0.0, z), Vec3::new(1.0, 0.0, z), Vec3::new(1.0, 1.0, z), Vec3::new(0.0, 1.0, z)]);
        }
        let square = |o: usize| vec![[o, o + 1, o + 2], [o, o + 2, o + 3]];
        let surfaces = CollisionSurfaces {
            surfaces: vec![CollisionSurface::new(0, square(0)), CollisionSurface::new(1, square(4))],
            pairs: vec![(0, 1), (0, 0), (1, 1)],
            ..Default::default()
        };
        (surfaces, x)
    }

    /// Every non-adjacent primitive pair of the tested surfaces whose boxes overlap, by brute force.
    fn brute_force(surfaces: &CollisionSurfaces, x: &[Vec3], margin: f64) -> HashSet<Candidate> {
        let bound = |points: &[usize]| Aabb::around(&points.iter().map(|&i| x[i]).collect::<Vec<_>>(), margin);
        let mut all = HashSet::new();
        for &(s, t) in &surfaces.pairs {
            let (sa, sb) = (&surfaces.surfaces[s], &surfaces.surfaces[t]);
            for (from, to) in [(sa, sb), (sb, sa)] {
                for &p in &from.vertices {
                    for f in &to.faces {
                        if !f.contains(&p) && bound(&[p]).overlaps(&bound(f)) {
                            all.insert(Candidate { kind: PairKind::VertexFace, vertices: [p, f[0], f[1], f[2]] });
                        }
                    }
                }
            }
            for &a in &sa.edges {
                for &b in &sb.edges {
                    let (a, b) = if s == t && b < a { (b, a) } else { (a, b) };
                    if a != b && !a.iter().any(|v| b.contains(v)) && bound(&a).overlaps(&bound(&b)) {
                        all.insert(Candidate { kind: PairKind::EdgeEdge, vertices: [a[0], a[1], b[0], b[1]] });
                    }
                }
            }
        }
        all
    }

    #[test]
    fn the_broad_phase_finds_what_brute_force_finds_once() {
        for offset in [0.01, 0.5, 1.0] {
            let (surfaces, x) = two_squares(offset);
            assert_eq!(surfaces.surfaces[0].edges.len(), 5);
            let mut ws = SurfaceWorkspace::new(&surfaces, &x);
            ws.find_candidates(&surfaces, &x, &x, 0.02);
            let found: HashSet<Candidate> = ws.candidates.iter().copied().collect();
            assert_eq!(found.len(), ws.candidates.len(), "a candidate came twice");
            let brute = brute_force(&surfaces, &x, 0.02);
            // A vertex–face or edge–edge pair is tested only if the faces holding its primitives
            // overlap, which is implied by (and so finds everything) the primitives' boxes overlapping.
            assert_eq!(found, brute, "offset {offset}");
            let between = found.iter().filter(|c| c.vertices.iter().any(|&v| v < 4) && c.vertices.iter().any(|&v| v >= 4)).count();
            assert_eq!(between > 0, offset < 0.04, "offset {offset}: {between} pairs between the squares");
        }
    }
}
