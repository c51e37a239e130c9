//! Which contacts a model has at an instant, and the earliest new one over a step (docs/physics.md §9):
//! surface vertices against planes and obstacle faces, and vertex–face and edge–edge pairs
//! between body surfaces (and within one), by proximity at the start of a step and by
//! continuous detection over it.

use super::contact::{Contact, ContactSource, Touch};
use super::contact_material::BodyContact;
use super::geometry::ccd::{ccd, CcdOptions, PairKind, ROUNDING_FLOOR};
use super::geometry::distance::{point_triangle, segment_segment};
use super::geometry::kept_pairs::KeptPairs;
use super::geometry::surfaces::Candidate;
use super::Aabb;
use super::CollisionModel;
use crate::checkpoint::{Archive, Persist};
use crate::error::Result;
use crate::Vec3;

/// Surface pairs closer than this many thicknesses at the start of a step are contacts (their
/// gaps are held at one thickness, so resting pairs stay in the set).
const PAIR_REACH_THICKNESSES: f64 = 2.0;
/// Continuous detection between surfaces uses this many thicknesses as its minimum separation
/// (it stops motion between this and twice this distance).
const PAIR_CCD_THICKNESSES: f64 = 0.5;
/// A surface pair whose gap (past one thickness) is at most this many thicknesses touches:
/// impacts act on it (continuous detection stops motion at a gap of −½ to 0 thickness).
const PAIR_TOUCH_THICKNESSES: f64 = 0.5;
/// Below this fraction of the thickness, the direction between the closest points is not
/// trusted and the primitives' own normal is used.
const NORMAL_FROM_POINTS: f64 = 1e-3;

/// Whether vertex i does not move by the equations of motion: pinned, prescribed, or an
/// obstacle's (an index past the model's vertices).
fn eliminated(model: &CollisionModel, i: usize) -> bool {
    model.vertex_eliminated.get(i).is_none_or(|&e| e)
}

/// The contact that ended the last step (it must be in the next step's set whatever its gap).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Flag {
    /// A vertex against a plane or obstacle face.
    Collider(usize, ContactSource),
    /// A pair of surface primitives.
    Pair(Candidate),
}

/// State of contact detection across steps.
#[derive(Debug, Clone)]
pub struct Detector {
    /// The surface pairs that can come near, kept over steps.
    kept: KeptPairs,
    vertex_body: Vec<usize>,
    /// Vertices touching a static collider at the step's start: continuous detection leaves
    /// them out (those within reach but not touching stay watched).
    in_contact: Vec<bool>,
    /// Surface pairs touching at the step's start (contacts, or represented by contacts),
    /// sorted: continuous detection leaves them out. Pairs within reach but not touching stay
    /// watched. (A sorted vector: every candidate of a step is looked up, and hashing each cost
    /// more than the continuous detection it saved.)
    current: Vec<Candidate>,
    /// The contact that cut the last step short.
    pub flagged: Option<Flag>,
    /// Positions of the model's vertices then the obstacles' (fixed) ones, at a step's start
    /// and end [m].
    points: [Vec<Vec3>; 2],
}

impl Detector {
    /// Detection for `model`, its hierarchies built at positions `x`.
    pub fn new(model: &CollisionModel, x: &[Vec3]) -> Detector {
        let mut vertex_body = vec![0; model.vertex_count()];
        for (bi, b) in model.bodies.iter().enumerate() {
            vertex_body[b.vertices.clone()].fill(bi);
        }
        let mut points = [Vec::new(), Vec::new()];
        for p in &mut points {
            p.extend_from_slice(x);
            p.extend_from_slice(&model.surfaces.fixed_points);
        }
        Detector {
            kept: KeptPairs::new(&model.surfaces, &points[0]),
            points,
            vertex_body,
            in_contact: vec![false; model.vertex_count()],
            current: Vec::new(),
            flagged: None,
        }
    }

    /// Surface pair searches run so far (each surface pair searched counts once), and the
    /// candidates they kept, summed.
    pub fn pair_searches(&self) -> (u64, u64) {
        (self.kept.searches, self.kept.kept)
    }

    /// The distance within which detection needs every surface pair over the motion from
    /// `p0` to `p1` (the model's vertices, then the fixed points): the contacts' reach, and the
    /// closest approach continuous detection reports — twice its minimum separation, which
    /// never falls below the rounding floor of the coordinates' size (`ccd`).
    fn pair_distance_needed(&self, model: &CollisionModel, p0: &[Vec3], p1: &[Vec3]) -> f64 {
        let mut scale = 0.0_f64;
        for surface in &model.surfaces.surfaces {
            for &i in &surface.vertices {
                scale = scale.max(p0[i].amax()).max(p1[i].amax());
            }
        }
        let delta = (PAIR_CCD_THICKNESSES * model.thickness).max(ROUNDING_FLOOR * scale);
        (PAIR_REACH_THICKNESSES * model.thickness).max(2.0 * delta)
    }

    /// The contacts at positions `x` (the start of a step), into `out`: surface vertices within
    /// a thickness of a plane (or inside it) or of an obstacle face (or behind it within the
    /// capture depth), surface pairs within reach, and the flagged contact. Only those touching
    /// (within the contact gap, half a thickness between surfaces, or flagged) take impacts and
    /// leave the watch of continuous detection.
    pub fn contacts(&mut self, model: &CollisionModel, x: &[Vec3], out: &mut Vec<Contact>) {
        out.clear();
        let flagged = self.flagged.take();
        // Vertices within a thickness of a collider are contacts; within half of it, or
        // detected crossing, they touch: impacts and contact forces act on them.
        let reach = model.thickness.max(model.contact_gap);
        let touching = (PAIR_TOUCH_THICKNESSES * model.thickness).max(model.contact_gap);
        for &(vertex, body) in &model.vertices {
            self.in_contact[vertex] = false;
            for (plane, p) in model.planes.iter().enumerate() {
                let source = ContactSource::Plane(plane);
                let is_flagged = flagged == Some(Flag::Collider(vertex, source));
                let gap = p.gap(x[vertex]);
                if gap <= reach || is_flagged {
                    let material = p.material.combine(model.bodies[body].contact);
                    let touch = if is_flagged { Touch::Held } else { Touch::Within(touching) };
                    self.in_contact[vertex] |= touch.touches(gap);
                    out.push(Contact::static_collider(vertex, p.point, p.normal, touch, model.response.approach_speed, material, source));
                }
            }
            for (k, obstacle) in model.obstacles.iter().enumerate() {
                let flagged_face = match flagged {
                    Some(Flag::Collider(v, ContactSource::Obstacle { obstacle: o, face })) if v == vertex && o == k => Some(face),
                    _ => None,
                };
                let Some(face) = flagged_face.or_else(|| obstacle.nearest_face(x[vertex], reach.max(model.capture_depth)).map(|(f, _)| f))
                else {
                    continue;
                };
                // The face's plane is the tangent plane for the step. A vertex in front of it is a
                // contact within the contact gap; one behind it (it went in between contact
                // events) within the capture depth, to be pushed back out.
                let [a, b, c] = obstacle.corners(face);
                let normal = (b - a).cross(&(c - a)).normalize();
                let gap = normal.dot(&(x[vertex] - a));
                if flagged_face.is_none() && !(gap <= reach && gap >= -model.capture_depth) {
                    continue;
                }
                let material = obstacle.material.combine(model.bodies[body].contact);
                let touch = if flagged_face.is_some() { Touch::Held } else { Touch::Within(touching) };
                self.in_contact[vertex] |= touch.touches(gap);
                let source = ContactSource::Obstacle { obstacle: k, face };
                out.push(Contact::static_collider(vertex, a, normal, touch, model.response.approach_speed, material, source));
            }
        }
        if model.surfaces.pairs.is_empty() {
            return;
        }
        let reach = PAIR_REACH_THICKNESSES * model.thickness;
        self.points[0][..x.len()].copy_from_slice(x);
        let points = std::mem::take(&mut self.points[0]);
        let needed = self.pair_distance_needed(model, &points, &points);
        self.kept.find(&model.surfaces, &points, &points, needed);
        let flagged_pair = match flagged {
            Some(Flag::Pair(c)) => Some(c),
            _ => None,
        };
        // Closest points on a primitive's boundary (a vertex nearest to a face's edge, edges
        // nearest at an end) describe one contact several times over: a vertex keeps its face
        // contacts with interior closest points, or else the nearest face; edge pairs are kept
        // only when both closest points are interior (the rest are vertex–face contacts). Fewer
        // redundant rows make the complementarity problem smaller and better conditioned.
        let mut found_flagged = false;
        self.current.clear();
        let candidates = std::mem::take(&mut self.kept.candidates);
        let mut k = 0;
        while k < candidates.len() {
            let first = candidates[k];
            let group = if first.kind == PairKind::VertexFace {
                candidates[k..].iter().take_while(|c| c.kind == PairKind::VertexFace && c.vertices[0] == first.vertices[0]).count()
            } else {
                1
            };
            let mut nearest_boundary: Option<Contact> = None;
            let mut interior = false;
            for &candidate in &candidates[k..k + group] {
                let is_flagged = flagged_pair == Some(candidate);
                let Some((mut contact, on_boundary)) =
                    self.pair_contact(model, candidate, &points, if is_flagged { f64::INFINITY } else { reach })
                else {
                    continue;
                };
                if is_flagged {
                    // Detected hitting: it touches for this step whatever its gap now.
                    contact.touch = Touch::Held;
                }
                if contact.touch.touches(contact.gap(x)) {
                    self.current.push(candidate);
                }
                found_flagged |= is_flagged;
                if is_flagged || !on_boundary {
                    interior |= candidate.kind == PairKind::VertexFace;
                    out.push(contact);
                } else if candidate.kind == PairKind::VertexFace && nearest_boundary.is_none_or(|b| contact.gap(x) < b.gap(x)) {
                    nearest_boundary = Some(contact);
                }
            }
            if let (Some(contact), false) = (nearest_boundary, interior) {
                out.push(contact);
            }
            k += group;
        }
        self.kept.candidates = candidates;
        if let (Some(candidate), false) = (flagged_pair, found_flagged) {
            self.current.push(candidate);
            out.extend(self.pair_contact(model, candidate, &points, f64::INFINITY).map(|(c, _)| Contact { touch: Touch::Held, ..c }));
        }
        self.current.sort_unstable();
        self.current.dedup();
        self.points[0] = points;
        // Whether a contact with a static collider touches is decided here, at the step's
        // start, and held over the step: a contact force that switched on or off inside a step,
        // as a stage's gap crossed the touching distance, would make the derivative jump there,
        // and the error estimate reject the step over and over until it shrank onto the switch.
        // Surface pairs keep the test per stage, but their force fades to nothing at the
        // touching distance (`Contact::share`), so it does not jump there either (held per step,
        // a rising pair would be held up across the band, and contacts would pump energy in).
        // Measurements: docs/benchmarks.md, "contact switching inside steps".
        for c in out.iter_mut().filter(|c| matches!(c.source, ContactSource::Plane(_) | ContactSource::Obstacle { .. })) {
            c.touch = if c.touch.touches(c.gap(x)) { Touch::Held } else { Touch::Apart };
        }
    }

    /// The contact of a surface pair at positions `x` if its primitives are within `reach`:
    /// normal along the closest points (from the second primitive to the first), weights from
    /// their parameters, gap measured past one thickness; and whether a closest point lies on
    /// a primitive's boundary (a face's edge or corner, an edge's end).
    fn pair_contact(&self, model: &CollisionModel, candidate: Candidate, points: &[Vec3], reach: f64) -> Option<(Contact, bool)> {
        let n = model.vertex_count();
        let mut v = candidate.vertices;
        if v.iter().all(|&i| eliminated(model, i)) {
            return None;
        }
        let p = v.map(|i| points[i]);
        let (d2, mut weights, own_normal, source, on_boundary) = match candidate.kind {
            PairKind::VertexFace => {
                let (d2, w) = point_triangle(p[0], p[1], p[2], p[3]);
                let on_boundary = w.contains(&0.0);
                (d2, [1.0, -w[0], -w[1], -w[2]], (p[2] - p[1]).cross(&(p[3] - p[1])), ContactSource::VertexFace, on_boundary)
            }
            PairKind::EdgeEdge => {
                let (d2, s, t) = segment_segment(p[0], p[1], p[2], p[3]);
                let n = (p[1] - p[0]).cross(&(p[3] - p[2]));
                // Pointing from the second edge towards the first.
                let toward = (p[0] + p[1] - p[2] - p[3]).dot(&n);
                let on_boundary = s == 0.0 || s == 1.0 || t == 0.0 || t == 1.0;
                (d2, [1.0 - s, s, -(1.0 - t), -t], if toward < 0.0 { -n } else { n }, ContactSource::EdgeEdge, on_boundary)
            }
        };
        if d2 > reach * reach {
            return None;
        }
        let u: Vec3 = (0..4).map(|k| p[k] * weights[k]).sum();
        let d = d2.sqrt();
        let normal = if d > NORMAL_FROM_POINTS * model.thickness { u / d } else { own_normal.try_normalize(0.0)? };
        // An obstacle's vertices do not move: their part of the relative position is a constant
        // of the gap. The contact keeps the body's vertices only.
        let mut offset = model.thickness;
        let body_vertex = *v.iter().find(|&&i| i < n).expect("a surface pair has a body vertex");
        let mut obstacle = None;
        for k in 0..4 {
            if v[k] >= n {
                offset -= weights[k] * normal.dot(&points[v[k]]);
                obstacle = Some(model.surfaces.fixed_owner[v[k] - n]);
                weights[k] = 0.0;
                v[k] = body_vertex;
            }
        }
        let material = match obstacle {
            Some(o) => model.obstacles[o].material.combine(model.bodies[self.vertex_body[body_vertex]].contact),
            None => BodyContact::between(model.bodies[self.vertex_body[v[0]]].contact, model.bodies[self.vertex_body[v[3]]].contact),
        };
        let touch = Touch::Within(PAIR_TOUCH_THICKNESSES * model.thickness);
        let approach = model.response.pair_approach_speed(model.thickness);
        Some((Contact { vertices: v, weights, normal, offset, touch, approach, material, source }, on_boundary))
    }

    /// The earliest contact that is not in the current set and starts over the step from `x0`
    /// to `x1` (vertices moving linearly): a vertex crossing a plane, or continuous detection
    /// against obstacle faces and between surfaces. Returns the fraction of the step at which
    /// it happens and the contact.
    pub fn earliest_new_contact(&mut self, model: &CollisionModel, x0: &[Vec3], x1: &[Vec3]) -> Option<(f64, Flag)> {
        let mut earliest: Option<(f64, Flag)> = None;
        let mut consider = |s: f64, flag: Flag| {
            if earliest.is_none_or(|(e, _)| s < e) {
                earliest = Some((s, flag));
            }
        };
        for &(vertex, _) in &model.vertices {
            if self.in_contact[vertex] {
                continue;
            }
            for (plane, p) in model.planes.iter().enumerate() {
                let (g0, g1) = (p.gap(x0[vertex]), p.gap(x1[vertex]));
                if g1 < 0.0 && g0 > 0.0 {
                    consider(g0 / (g0 - g1), Flag::Collider(vertex, ContactSource::Plane(plane)));
                }
            }
            // Obstacle faces near the vertex's path, approached from the front.
            let path = Aabb::around(&[x0[vertex], x1[vertex]], model.contact_gap);
            for (k, obstacle) in model.obstacles.iter().enumerate() {
                obstacle.for_each_near(&path, |face| {
                    let [a, b, c] = obstacle.corners(face);
                    if (b - a).cross(&(c - a)).dot(&(x0[vertex] - a)) <= 0.0 {
                        return;
                    }
                    if let Some(s) = ccd(PairKind::VertexFace, &[x0[vertex], a, b, c], &[x1[vertex], a, b, c], &CcdOptions::default()) {
                        consider(s, Flag::Collider(vertex, ContactSource::Obstacle { obstacle: k, face }));
                    }
                });
            }
        }
        if !model.surfaces.pairs.is_empty() {
            let options = CcdOptions { min_distance: PAIR_CCD_THICKNESSES * model.thickness };
            let [mut p0, mut p1] = std::mem::take(&mut self.points);
            p0[..x0.len()].copy_from_slice(x0);
            p1[..x1.len()].copy_from_slice(x1);
            // The same distance as the proximity search asks for, so one list serves both.
            let needed = self.pair_distance_needed(model, &p0, &p1);
            self.kept.find(&model.surfaces, &p0, &p1, needed);
            for candidate in &self.kept.candidates {
                if self.current.binary_search(candidate).is_ok() || candidate.vertices.iter().all(|&i| eliminated(model, i)) {
                    continue;
                }
                let v = candidate.vertices;
                if let Some(s) = ccd(candidate.kind, &v.map(|i| p0[i]), &v.map(|i| p1[i]), &options) {
                    consider(s, Flag::Pair(*candidate));
                }
            }
            self.points = [p0, p1];
        }
        earliest
    }
}

impl Persist for Flag {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        let (tag, mut vertex, mut source, mut pair) = match *self {
            Flag::Collider(v, s) => (0, v, s, Candidate::default()),
            Flag::Pair(c) => (1, 0, ContactSource::VertexFace, c),
        };
        if ar.tag(tag, 2, "a flagged contact")? == 0 {
            ar.item(&mut vertex)?;
            ar.item(&mut source)?;
            *self = Flag::Collider(vertex, source);
        } else {
            ar.item(&mut pair)?;
            *self = Flag::Pair(pair);
        }
        Ok(())
    }
}

impl Default for Flag {
    /// A placeholder that a checkpoint's load overwrites.
    fn default() -> Self {
        Flag::Pair(Candidate::default())
    }
}

/// The watched sets and the flagged contact travel; the kept pairs do not (what a query gives
/// does not depend on them), and a load forgets them.
impl Persist for Detector {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        if ar.is_loading() {
            self.kept.forget();
        }
        ar.fixed(&mut self.in_contact)?;
        // Saved as the sorted list a set was saved as.
        ar.item(&mut self.current)?;
        ar.item(&mut self.flagged)?;
        ar.fixed(&mut self.points[0])?;
        ar.fixed(&mut self.points[1])
    }
}
