//! Body surfaces as collision primitives (docs/physics.md §9): each colliding body's boundary triangles,
//! their edges and vertices; and the broad phase that finds which vertex–face and edge–edge
//! pairs may touch, between bodies and within one (self-collision): each surface keeps a
//! bounding-volume hierarchy over its faces and one over its edges, refit to the current boxes;
//! every vertex is queried against the other surface's faces and every edge against its edges,
//! so each pair comes out once.

use std::collections::HashMap;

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
    /// Within one body, a vertex and a face, or two edges, of one tet are not paired — the
    /// volume barrier keeps them apart (they meet only if the tet inverts), and a strongly
    /// squeezed tet would otherwise read as a self-contact. A boundary face lies in exactly one
    /// tet, so its vertex in one tet with it is that tet's fourth corner: `face_apex[f]`
    /// (`NO_APEX` when the body's tets are not known).
    face_apex: Vec<usize>,
    /// Pairs `(i, j)`, i < j, of the surface's edges that are opposite edges of one tet, sorted
    /// (searched by bisection: a handful per tet on the surface, and asked only about edge pairs
    /// whose boxes overlap).
    opposite_edges: Vec<(usize, usize)>,
}

/// `face_apex` of a face whose tet is unknown (an obstacle's surface, or a body built without
/// its tets).
const NO_APEX: usize = usize::MAX;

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
        let face_apex = vec![NO_APEX; faces.len()];
        CollisionSurface { body, fixed: false, faces, edges, vertices, face_apex, opposite_edges: Vec::new() }
    }

    /// The same surface, knowing its body's tets (global indices) for self-collision.
    pub fn with_tets(mut self, tets: impl Iterator<Item = [usize; 4]>) -> CollisionSurface {
        let sorted = |mut f: [usize; 3]| {
            f.sort_unstable();
            f
        };
        let face_index: HashMap<[usize; 3], usize> = self.faces.iter().enumerate().map(|(k, &f)| (sorted(f), k)).collect();
        let edge_index: HashMap<[usize; 2], usize> = self.edges.iter().enumerate().map(|(k, &e)| (e, k)).collect();
        let edge = |a: usize, b: usize| edge_index.get(&[a.min(b), a.max(b)]).copied();
        for t in tets {
            for k in 0..4 {
                let face = [t[(k + 1) % 4], t[(k + 2) % 4], t[(k + 3) % 4]];
                if let Some(&f) = face_index.get(&sorted(face)) {
                    self.face_apex[f] = t[k];
                }
            }
            // The tet's three pairs of opposite edges.
            for [a, b, c, d] in [[t[0], t[1], t[2], t[3]], [t[0], t[2], t[1], t[3]], [t[0], t[3], t[1], t[2]]] {
                if let (Some(i), Some(j)) = (edge(a, b), edge(c, d)) {
                    self.opposite_edges.push((i.min(j), i.max(j)));
                }
            }
        }
        self.opposite_edges.sort_unstable();
        self.opposite_edges.dedup();
        self
    }

    /// Adds `offset` to every vertex index (an obstacle's surface, built on its own points,
    /// numbered after the model's vertices).
    pub fn renumber(&mut self, offset: usize) {
        self.faces.iter_mut().flatten().for_each(|i| *i += offset);
        self.edges.iter_mut().flatten().for_each(|i| *i += offset);
        self.vertices.iter_mut().for_each(|i| *i += offset);
    }

    /// Whether vertex `p` and face `f` are corners of one of the body's tets.
    fn vertex_face_in_one_tet(&self, p: usize, f: usize) -> bool {
        self.face_apex[f] == p
    }

    /// Whether edges `i` and `j` (i < j) are opposite edges of one of the body's tets.
    fn edges_in_one_tet(&self, i: usize, j: usize) -> bool {
        self.opposite_edges.binary_search(&(i, j)).is_ok()
    }

    /// The surface of obstacle `obstacle` (faces indexing `points`), keeping only its sharp features: edges on the boundary of the
    /// mesh or convex by more than `FLAT_EDGE` (a flat or concave edge cannot pierce a face that
    /// its own faces do not stop first), and their vertices.
    pub fn fixed(obstacle: usize, faces: Vec<[usize; 3]>, points: &[Vec3]) -> CollisionSurface {
        let mut sides: HashMap<[usize; 2], Vec<usize>> = HashMap::new();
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

    /// Refits to the boxes of the vertices `points` at `x`, grown by `margin`.
    fn refit_points(&mut self, points: &[usize], x: &[Vec3], margin: f64) {
        for (b, &i) in self.boxes.iter_mut().zip(points) {
            *b = Aabb { lo: x[i] - Vec3::repeat(margin), hi: x[i] + Vec3::repeat(margin) };
        }
        self.bvh.refit(&self.boxes);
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

/// Where a pair found by [`SurfaceWorkspace::search_pair_keyed`] comes in the order of
/// [`SurfaceWorkspace::search_pair`]: kind (vertex–face first), direction (which surface's
/// vertices), the first primitive (vertex or edge index), the second's visit rank.
pub type SearchKey = (u8, u8, usize, usize);

/// The hierarchies of the surfaces and the scratch of the broad phase.
#[derive(Debug, Clone, Default)]
pub struct SurfaceWorkspace {
    faces: Vec<Boxed>,
    edges: Vec<Boxed>,
    /// Hierarchies over each surface's vertices (for [`SurfaceWorkspace::search_pair_keyed`],
    /// which refits them).
    points: Vec<Boxed>,
    /// Each face's and edge's visit rank in its hierarchy (`Bvh::visit_rank`).
    face_rank: Vec<Vec<usize>>,
    edge_rank: Vec<Vec<usize>>,
    /// Scratch of the hierarchy-against-hierarchy traversal.
    stack: Vec<(usize, usize)>,
    /// The margin each surface's boxes were last grown by (a fixed surface's boxes change only
    /// with it).
    margins: Vec<Option<f64>>,
    /// The candidates of the last search.
    pub candidates: Vec<Candidate>,
}

impl SurfaceWorkspace {
    /// Hierarchies over the surfaces' faces and edges at positions `x`.
    pub fn new(surfaces: &CollisionSurfaces, x: &[Vec3]) -> SurfaceWorkspace {
        let faces: Vec<Boxed> =
            surfaces.surfaces.iter().map(|s| Boxed::new(s.faces.iter().map(|f| swept(f, x, x, 0.0)).collect())).collect();
        let edges: Vec<Boxed> =
            surfaces.surfaces.iter().map(|s| Boxed::new(s.edges.iter().map(|e| swept(e, x, x, 0.0)).collect())).collect();
        let points = surfaces.surfaces.iter().map(|s| Boxed::new(s.vertices.iter().map(|&v| swept(&[v], x, x, 0.0)).collect())).collect();
        let face_rank = faces.iter().map(|b: &Boxed| b.bvh.visit_rank()).collect();
        let edge_rank = edges.iter().map(|b| b.bvh.visit_rank()).collect();
        SurfaceWorkspace {
            faces,
            edges,
            points,
            face_rank,
            edge_rank,
            stack: Vec::new(),
            margins: vec![None; surfaces.surfaces.len()],
            candidates: Vec::new(),
        }
    }

    /// Finds every primitive pair of the tested surface pairs whose boxes over the motion from
    /// `x0` to `x1` (linear), grown by `margin`, overlap, into `candidates`, each once.
    /// Primitives that share a vertex are not paired (they touch by construction).
    pub fn find_candidates(&mut self, surfaces: &CollisionSurfaces, x0: &[Vec3], x1: &[Vec3], margin: f64) {
        for k in 0..surfaces.surfaces.len() {
            self.refit(surfaces, k, x0, x1, margin);
        }
        let mut out = std::mem::take(&mut self.candidates);
        out.clear();
        for &pair in &surfaces.pairs {
            self.search_pair(surfaces, pair, x0, x1, margin, &mut out);
        }
        self.candidates = out;
    }

    /// Refits surface `k`'s hierarchies to its primitives' boxes over the motion from `x0` to
    /// `x1`, grown by `margin`.
    pub fn refit(&mut self, surfaces: &CollisionSurfaces, k: usize, x0: &[Vec3], x1: &[Vec3], margin: f64) {
        let surface = &surfaces.surfaces[k];
        // A fixed surface's boxes only grow with the margin.
        if !surface.fixed || self.margins[k] != Some(margin) {
            self.faces[k].refit(&surface.faces, x0, x1, margin);
            self.edges[k].refit(&surface.edges, x0, x1, margin);
            self.margins[k] = Some(margin);
        }
    }

    /// The same pairs as [`SurfaceWorkspace::search_pair`] at positions `x` (not swept), each
    /// with its place in that search's order, found by traversing two hierarchies at once (a
    /// vertex hierarchy against a face hierarchy, edges against edges), which tests far fewer
    /// boxes than a query per primitive. Both surfaces' face and edge hierarchies must be refit
    /// at `x` with `margin`; this refits the vertex hierarchies.
    pub fn search_pair_keyed(
        &mut self,
        surfaces: &CollisionSurfaces,
        (s, t): (usize, usize),
        x: &[Vec3],
        margin: f64,
        out: &mut Vec<(SearchKey, Candidate)>,
    ) {
        if self.apart(s, t) {
            return;
        }
        for (direction, (from, to)) in directions(surfaces, s, t).enumerate() {
            let (vertices, to_surface) = (&surfaces.surfaces[from].vertices, &surfaces.surfaces[to]);
            self.points[from].refit_points(vertices, x, margin);
            let (points, face_boxes, rank) = (&self.points[from], &self.faces[to], &self.face_rank[to]);
            points.bvh.for_each_overlapping_pair(&points.boxes, &face_boxes.bvh, &face_boxes.boxes, false, &mut self.stack, |k, f| {
                let p = vertices[k];
                if let Some(c) = vertex_face(to_surface, s == t, p, f) {
                    out.push(((0, direction as u8, p, rank[f]), c));
                }
            });
        }
        let (sa, sb) = (&surfaces.surfaces[s], &surfaces.surfaces[t]);
        let (edges_a, edges_b, rank) = (&self.edges[s], &self.edges[t], &self.edge_rank[t]);
        edges_a.bvh.for_each_overlapping_pair(&edges_a.boxes, &edges_b.bvh, &edges_b.boxes, s == t, &mut self.stack, |ia, ib| {
            if let Some(c) = edge_edge(sa, sb, s == t, ia, ib) {
                out.push(((1, 0, ia, rank[ib]), c));
            }
        });
    }

    /// Appends to `out` the primitive pairs of surface pair `(s, t)` whose boxes overlap, both
    /// surfaces refit (by [`SurfaceWorkspace::refit`]) over the motion from `x0` to `x1` with
    /// `margin`: vertex–face pairs (by vertex, then faces in the hierarchy's order), then
    /// edge–edge pairs (by the first edge).
    pub fn search_pair(
        &self,
        surfaces: &CollisionSurfaces,
        (s, t): (usize, usize),
        x0: &[Vec3],
        x1: &[Vec3],
        margin: f64,
        out: &mut Vec<Candidate>,
    ) {
        if self.apart(s, t) {
            return;
        }
        for (from, to) in directions(surfaces, s, t) {
            let (to_surface, faces) = (&surfaces.surfaces[to], &self.faces[to]);
            for &p in &surfaces.surfaces[from].vertices {
                faces.bvh.for_each_overlapping(&swept(&[p], x0, x1, margin), &faces.boxes, |f| {
                    out.extend(vertex_face(to_surface, s == t, p, f));
                });
            }
        }
        let (sa, sb) = (&surfaces.surfaces[s], &surfaces.surfaces[t]);
        let (edges_a, edges_b) = (&self.edges[s], &self.edges[t]);
        for ia in 0..sa.edges.len() {
            edges_b.bvh.for_each_overlapping(&edges_a.boxes[ia], &edges_b.boxes, |ib| {
                // Within one surface each unordered pair once.
                if s != t || ib > ia {
                    out.extend(edge_edge(sa, sb, s == t, ia, ib));
                }
            });
        }
    }

    /// Whether two different surfaces' boxes are apart, so that they have no pair to search
    /// (every vertex and edge lies on a face, so the face hierarchy's box holds the surface).
    fn apart(&self, s: usize, t: usize) -> bool {
        let (bounds_s, bounds_t) = (self.faces[s].bvh.bounds(), self.faces[t].bvh.bounds());
        s != t && !bounds_s.zip(bounds_t).is_some_and(|(a, b)| a.overlaps(&b))
    }
}

/// The (from, to) surfaces of a surface pair's vertex–face searches: vertices of `from` against
/// faces of `to` — each surface against the other, once within one surface, and only the fixed
/// surface's vertices against a body (the body's vertices meet an obstacle's faces through the
/// obstacle's own hierarchy).
fn directions(surfaces: &CollisionSurfaces, s: usize, t: usize) -> impl Iterator<Item = (usize, usize)> {
    let (first, count) = if s == t {
        ((s, s), 1)
    } else if surfaces.surfaces[t].fixed {
        ((t, s), 1)
    } else {
        ((s, t), 2)
    };
    [first, (t, s)].into_iter().take(count)
}

/// The vertex–face candidate of vertex `p` and face `f` of surface `to`, unless they touch by
/// construction: `p` is a corner of the face, or (within one body) of its tet.
fn vertex_face(to: &CollisionSurface, same: bool, p: usize, f: usize) -> Option<Candidate> {
    let face = to.faces[f];
    let adjacent = face.contains(&p) || (same && to.vertex_face_in_one_tet(p, f));
    (!adjacent).then_some(Candidate { kind: PairKind::VertexFace, vertices: [p, face[0], face[1], face[2]] })
}

/// The edge–edge candidate of edge `ia` of `sa` and `ib` of `sb`, unless they share a vertex
/// (most of the overlapping boxes within one surface, so tested first) or (within one body) are
/// opposite edges of one tet.
fn edge_edge(sa: &CollisionSurface, sb: &CollisionSurface, same: bool, ia: usize, ib: usize) -> Option<Candidate> {
    let (a, b) = (sa.edges[ia], sb.edges[ib]);
    if a.iter().any(|v| b.contains(v)) || (same && sa.edges_in_one_tet(ia, ib)) {
        return None;
    }
    Some(Candidate { kind: PairKind::EdgeEdge, vertices: [a[0], a[1], b[0], b[1]] })
}

impl SurfaceWorkspace {}

impl Persist for Candidate {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        let tag = ar.tag(self.kind as u64, 2, "a candidate pair's kind")?;
        self.kind = if tag == 0 { PairKind::VertexFace } else { PairKind::EdgeEdge };
        ar.item(&mut self.vertices)
    }
}

/// The leaves' boxes, the last margins and candidates; the hierarchies' own bounds are refit
/// from the boxes on load (their topology is the one built at the model's start).
impl Persist for SurfaceWorkspace {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        for boxed in self.faces.iter_mut().chain(&mut self.edges) {
            ar.fixed(&mut boxed.boxes)?;
            if ar.is_loading() {
                boxed.bvh.refit(&boxed.boxes);
            }
        }
        ar.fixed(&mut self.margins)?;
        ar.item(&mut self.candidates)
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashSet;

    use super::*;
    use crate::mesh::{box_grid, BoxParams, Surface, TetsPerCube};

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

    /// Within one body, pairs of one tet are left out (`face_apex`, `opposite_edges`): the
    /// search on a slab one cell thick (every tet's corners on the surface) squeezed flat (so
    /// many such pairs overlap) finds brute force's pairs less exactly those whose four
    /// vertices are a tet.
    #[test]
    fn self_collision_leaves_out_exactly_the_pairs_of_one_tet() {
        for tets_per_cube in [TetsPerCube::Five, TetsPerCube::Six] {
            let mesh = box_grid(&BoxParams { size: [1.0, 1.0, 0.02], cells: [3, 3, 1], tets_per_cube }).unwrap();
            check_one_tet_pairs_left_out(&mesh, &mesh.vertex_x);
        }
    }

    fn check_one_tet_pairs_left_out(mesh: &crate::mesh::TetMesh, x: &[Vec3]) {
        let faces = Surface::of(mesh).face_vertices;
        let surfaces = CollisionSurfaces {
            surfaces: vec![CollisionSurface::new(0, faces).with_tets(mesh.tet_vertices.iter().copied())],
            pairs: vec![(0, 0)],
            ..Default::default()
        };
        let tets: HashSet<[usize; 4]> = mesh
            .tet_vertices
            .iter()
            .map(|t| {
                let mut t = *t;
                t.sort_unstable();
                t
            })
            .collect();
        let one_tet = |c: &Candidate| {
            let mut v = c.vertices;
            v.sort_unstable();
            tets.contains(&v)
        };
        let margin = 0.05;
        let mut ws = SurfaceWorkspace::new(&surfaces, x);
        ws.find_candidates(&surfaces, x, x, margin);
        let found: HashSet<Candidate> = ws.candidates.iter().copied().collect();
        assert_eq!(found.len(), ws.candidates.len(), "a candidate came twice");
        let brute = brute_force(&surfaces, x, margin);
        let left_out = brute.iter().filter(|c| one_tet(c)).count();
        assert!(left_out > 10, "the flattened torus has pairs of one tet within the margin ({left_out})");
        let expected: HashSet<Candidate> = brute.into_iter().filter(|c| !one_tet(c)).collect();
        assert_eq!(found, expected);
    }
}
