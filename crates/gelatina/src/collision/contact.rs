//! A contact (docs/physics.md §9): a point of a body surface against a static collider (one vertex,
//! weight 1), or a vertex–face or edge–edge pair between two surfaces. Its relative position is
//! `u = Σ w_i x_i` (the vertex minus the face point at barycentrics (α, β, γ), or the points at
//! (s, t) of two edges: Σ w_i = 0, so contact forces conserve momentum) and its gap
//! `g = n·u − offset` along the normal n, both fixed for the step; a force f at the contact acts
//! as `w_i f` on each of its vertices. How contacts are solved is in `contact_solve.rs`.

use super::contact_material::ContactMaterial;
use crate::checkpoint::{Archive, Persist};
use crate::error::Result;
use crate::Vec3;

/// A contact between surfaces takes its new normal and weights when they moved by more than
/// this (a unit normal's change, a weight's change) since they were last set.
pub const GEOMETRY_REFRESH: f64 = 1e-6;
/// What a contact touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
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
    /// A surface vertex (first) against a surface face (the other three), between bodies or
    /// within one.
    VertexFace,
    /// Two surface edges (the first two vertices, then the other two).
    EdgeEdge,
}

/// When a contact touches (impacts and contact forces act on it) for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Touch {
    /// Touches whatever its gap, for the whole step: a static collider's contact that touched
    /// when the step started, or a contact that continuous detection found hitting.
    Held,
    /// Does not touch this step: a static collider's contact within reach but apart when the
    /// step started (continuous detection watches it).
    Apart,
    /// Touches while its gap is at most this [m]; between surfaces, the force fades from full at
    /// zero gap to none there (see [`Contact::share`]).
    Within(f64),
}

impl Touch {
    /// The largest gap [m] at which it touches: +∞ held, −∞ apart.
    #[inline]
    pub fn limit(self) -> f64 {
        match self {
            Touch::Held => f64::INFINITY,
            Touch::Apart => f64::NEG_INFINITY,
            Touch::Within(gap) => gap,
        }
    }

    /// Whether a contact with gap `gap` [m] touches.
    #[inline]
    pub fn touches(self, gap: f64) -> bool {
        gap <= self.limit()
    }
}

/// A contact, with its normal and weights fixed for the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Global vertex indices (a static collider's contact repeats its one vertex).
    pub vertices: [usize; 4],
    /// Weight of each vertex in the relative position (zero for the repeats).
    pub weights: [f64; 4],
    /// Unit normal, pointing to where the first primitive may go.
    pub normal: Vec3,
    /// The gap is `normal·u − offset` [m].
    pub offset: f64,
    /// When the contact touches: impacts and contact forces act on it then; otherwise (within
    /// reach, not touching yet) nothing does and continuous detection watches it. Against static
    /// colliders the detector decides at each step's start and holds it over the step.
    pub touch: Touch,
    /// A touching contact approaching faster than this [m/s] takes an impulse at a step's start.
    pub approach: f64,
    /// The combined contact material.
    pub material: ContactMaterial,
    /// What it touches.
    pub source: ContactSource,
}

impl Contact {
    /// A vertex against a static collider's tangent plane (through `point`, unit `normal`).
    pub fn static_collider(
        vertex: usize,
        point: Vec3,
        normal: Vec3,
        touch: Touch,
        approach: f64,
        material: ContactMaterial,
        source: ContactSource,
    ) -> Contact {
        Contact {
            vertices: [vertex; 4],
            weights: [1.0, 0.0, 0.0, 0.0],
            normal,
            offset: normal.dot(&point),
            touch,
            approach,
            material,
            source,
        }
    }

    /// Whether the contact touches at positions `x` and approaches at velocities `v` faster
    /// than its `approach` speed: an impact is due.
    pub fn impacting(&self, x: &[Vec3], v: &[Vec3]) -> bool {
        self.touch.touches(self.gap(x)) && self.normal.dot(&self.relative(v)) < -self.approach
    }

    /// The share of its force a touching contact takes at positions `x`: 1 at zero gap and
    /// below, fading to 0 at the touching gap along the cubic `(1 − s)²(1 + 2s)`, s = gap/touch
    /// (flat at both ends), so the force never jumps inside a step as a stage's gap crosses the
    /// touching distance (a jump there makes the error estimate reject steps over and over:
    /// docs/benchmarks.md, session 11). Static colliders (touching held or apart for the step)
    /// take all or nothing.
    #[inline]
    pub fn share(&self, x: &[Vec3]) -> f64 {
        let gap = self.gap(x);
        if !self.touch.touches(gap) {
            return 0.0;
        }
        match self.touch {
            Touch::Within(touch) if gap > 0.0 => {
                let s = gap / touch;
                (1.0 - s) * (1.0 - s) * (1.0 + 2.0 * s)
            }
            _ => 1.0,
        }
    }

    /// What identifies the contact's pair across steps: its vertices and what it touches.
    pub fn pair(&self) -> ([usize; 4], ContactSource) {
        (self.vertices, self.source)
    }

    /// Whether two contacts are the same pair.
    pub fn same_pair(&self, other: &Contact) -> bool {
        self.pair() == other.pair()
    }

    /// Whether `other` (the same pair) has a normal and weights close enough to this one's that
    /// the contact may keep them for another step.
    pub fn nearly_same_geometry(&self, other: &Contact) -> bool {
        (self.normal - other.normal).norm() <= GEOMETRY_REFRESH
            && self.weights.iter().zip(&other.weights).all(|(a, b)| (a - b).abs() <= GEOMETRY_REFRESH)
    }

    /// `Σ w_i values_i`: the relative position (or velocity, acceleration).
    #[inline]
    pub fn relative(&self, values: &[Vec3]) -> Vec3 {
        let mut u = Vec3::zeros();
        for (&i, &w) in self.vertices.iter().zip(&self.weights) {
            if w != 0.0 {
                u += values[i] * w;
            }
        }
        u
    }

    /// Signed gap [m] at positions `x`.
    #[inline]
    pub fn gap(&self, x: &[Vec3]) -> f64 {
        self.normal.dot(&self.relative(x)) - self.offset
    }

    /// The vertices with non-zero weight, with their weights.
    pub fn terms(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.vertices.iter().zip(&self.weights).filter(|(_, &w)| w != 0.0).map(|(&i, &w)| (i, w))
    }
}

impl Persist for ContactSource {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        let tag = match self {
            ContactSource::Plane(_) => 0,
            ContactSource::Obstacle { .. } => 1,
            ContactSource::VertexFace => 2,
            ContactSource::EdgeEdge => 3,
        };
        let (mut a, mut b) = match *self {
            ContactSource::Plane(p) => (p, 0),
            ContactSource::Obstacle { obstacle, face } => (obstacle, face),
            _ => (0, 0),
        };
        let tag = ar.tag(tag, 4, "a contact's source")?;
        if matches!(tag, 0 | 1) {
            ar.item(&mut a)?;
        }
        if tag == 1 {
            ar.item(&mut b)?;
        }
        *self = match tag {
            0 => ContactSource::Plane(a),
            1 => ContactSource::Obstacle { obstacle: a, face: b },
            2 => ContactSource::VertexFace,
            _ => ContactSource::EdgeEdge,
        };
        Ok(())
    }
}

impl Persist for Touch {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        let (tag, mut gap) = match *self {
            Touch::Held => (0, 0.0),
            Touch::Apart => (1, 0.0),
            Touch::Within(gap) => (2, gap),
        };
        let tag = ar.tag(tag, 3, "a contact's touch")?;
        if tag == 2 {
            ar.item(&mut gap)?;
        }
        *self = [Touch::Held, Touch::Apart, Touch::Within(gap)][tag as usize];
        Ok(())
    }
}

impl Persist for Contact {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        ar.item(&mut self.vertices)?;
        ar.item(&mut self.weights)?;
        ar.item(&mut self.normal)?;
        ar.item(&mut self.offset)?;
        ar.item(&mut self.touch)?;
        ar.item(&mut self.approach)?;
        ar.item(&mut self.material)?;
        ar.item(&mut self.source)
    }
}

impl Default for Contact {
    /// A placeholder that a checkpoint's load overwrites.
    fn default() -> Self {
        Contact {
            vertices: [0; 4],
            weights: [0.0; 4],
            normal: Vec3::zeros(),
            offset: 0.0,
            touch: Touch::Apart,
            approach: 0.0,
            material: ContactMaterial::default(),
            source: ContactSource::VertexFace,
        }
    }
}
