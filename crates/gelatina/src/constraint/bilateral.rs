//! Constraints `h(x) = 0` held by Lagrange multipliers (docs/physics.md §7): each kind gives its rows'
//! values h, Jacobian terms and the velocity term `J̇ v` of `ḧ = J a + J̇ v`.

use crate::Vec3;

/// Most vertices one constraint row involves (an attachment: the vertex and four tet corners).
pub const MAX_ROW_TERMS: usize = 5;

/// The kinds of constraint; vertex indices are global.
#[derive(Debug, Clone, PartialEq)]
pub enum ConstraintKind {
    /// `x_a = x_b` (three rows).
    Joint {
        /// Vertex of the first body.
        a: usize,
        /// Vertex of the second body.
        b: usize,
    },
    /// `x_v = Σ w_i x_{host_i}`: a vertex held at barycentric coordinates inside a tet (three rows).
    Attach {
        /// The attached vertex.
        vertex: usize,
        /// The host tet's corners.
        host: [usize; 4],
        /// Barycentric coordinates in the host tet (sum 1).
        weights: [f64; 4],
    },
    /// `n·(x_v − p) = 0`: a vertex on a plane (one row).
    Plane {
        /// The vertex.
        vertex: usize,
        /// A point of the plane [m].
        point: Vec3,
        /// Unit normal.
        normal: Vec3,
    },
    /// `n_k·(x_v − p) = 0` for two unit normals of the line's direction (two rows).
    Line {
        /// The vertex.
        vertex: usize,
        /// A point of the line [m].
        point: Vec3,
        /// Two unit vectors orthogonal to the line and to each other.
        normals: [Vec3; 2],
    },
    /// `|x_a − x_b| − length = 0` (one row; its Jacobian changes with the configuration).
    Distance {
        /// First vertex.
        a: usize,
        /// Second vertex.
        b: usize,
        /// The distance kept [m].
        length: f64,
    },
}

/// One named constraint.
#[derive(Debug, Clone, PartialEq)]
pub struct Constraint {
    /// Name shown in messages and outputs ("joint 0", or the user's).
    pub name: String,
    /// What it holds.
    pub kind: ConstraintKind,
    /// Compliance α [m/N]: zero for a hard constraint; positive makes it a stiff spring with force
    /// `−h/α` along the constraint gradient.
    pub compliance: f64,
}

/// One row of a constraint at a configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// (vertex, ∂h/∂x_vertex) pairs; the first `len` are used.
    pub terms: [(usize, Vec3); MAX_ROW_TERMS],
    /// Number of terms.
    pub len: usize,
    /// h [m].
    pub h: f64,
    /// `J̇ v` [m/s²].
    pub jdot_v: f64,
}

impl Default for Row {
    fn default() -> Self {
        Row { terms: [(0, Vec3::zeros()); MAX_ROW_TERMS], len: 0, h: 0.0, jdot_v: 0.0 }
    }
}

impl Row {
    fn new(terms: &[(usize, Vec3)], h: f64, jdot_v: f64) -> Row {
        let mut row = Row { len: terms.len(), h, jdot_v, ..Default::default() };
        row.terms[..terms.len()].copy_from_slice(terms);
        row
    }

    /// The terms in use.
    pub fn terms(&self) -> &[(usize, Vec3)] {
        &self.terms[..self.len]
    }

    /// `J v` for velocities `v`.
    pub fn apply(&self, v: &[Vec3]) -> f64 {
        self.terms().iter().map(|(i, c)| c.dot(&v[*i])).sum()
    }
}

const AXES: [Vec3; 3] = [Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, 0.0, 1.0)];

/// The unit vector along `d`, if `d` is finite and non-zero.
fn unit(d: Vec3) -> Option<Vec3> {
    let norm = d.norm();
    (norm.is_finite() && norm > 0.0).then(|| d / norm)
}

impl ConstraintKind {
    /// A vertex on the plane through `point` [m] with normal `normal` (any non-zero length);
    /// None when the normal is zero or not finite.
    pub fn plane(vertex: usize, point: Vec3, normal: Vec3) -> Option<ConstraintKind> {
        Some(ConstraintKind::Plane { vertex, point, normal: unit(normal)? })
    }

    /// A vertex on the line through `point` [m] along `direction` (any non-zero length); None
    /// when the direction is zero or not finite. The line's two normals come from crossing the
    /// direction with the coordinate axis least aligned with it (never nearly parallel).
    pub fn line(vertex: usize, point: Vec3, direction: Vec3) -> Option<ConstraintKind> {
        let d = unit(direction)?;
        let helper = if d.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
        let n0 = d.cross(&helper).normalize();
        Some(ConstraintKind::Line { vertex, point, normals: [n0, d.cross(&n0)] })
    }

    /// The kind's name, as the Python layer spells it.
    pub fn kind_name(&self) -> &'static str {
        match self {
            ConstraintKind::Joint { .. } => "joint",
            ConstraintKind::Attach { .. } => "attach",
            ConstraintKind::Plane { .. } => "plane",
            ConstraintKind::Line { .. } => "line",
            ConstraintKind::Distance { .. } => "distance",
        }
    }

    /// Number of scalar rows.
    pub fn row_count(&self) -> usize {
        match self {
            ConstraintKind::Joint { .. } | ConstraintKind::Attach { .. } => 3,
            ConstraintKind::Line { .. } => 2,
            ConstraintKind::Plane { .. } | ConstraintKind::Distance { .. } => 1,
        }
    }

    /// Whether the Jacobian is the same in every configuration.
    pub fn has_constant_jacobian(&self) -> bool {
        !matches!(self, ConstraintKind::Distance { .. })
    }

    /// The vertices it involves.
    pub fn vertices(&self) -> Vec<usize> {
        match self {
            ConstraintKind::Joint { a, b } | ConstraintKind::Distance { a, b, .. } => vec![*a, *b],
            ConstraintKind::Attach { vertex, host, .. } => [[*vertex].as_slice(), host.as_slice()].concat(),
            ConstraintKind::Plane { vertex, .. } | ConstraintKind::Line { vertex, .. } => vec![*vertex],
        }
    }

    /// The vertex the reported constraint force acts on (the first named).
    pub fn primary_vertex(&self) -> usize {
        self.vertices()[0]
    }

    /// Writes its rows at positions `x` and velocities `v` into `out` (length `row_count()`).
    pub fn rows(&self, x: &[Vec3], v: &[Vec3], out: &mut [Row]) {
        match *self {
            ConstraintKind::Joint { a, b } => {
                let d = x[a] - x[b];
                for (k, e) in AXES.iter().enumerate() {
                    out[k] = Row::new(&[(a, *e), (b, -e)], d[k], 0.0);
                }
            }
            ConstraintKind::Attach { vertex, host, weights } => {
                let target: Vec3 = host.iter().zip(&weights).map(|(&i, &w)| x[i] * w).sum();
                let d = x[vertex] - target;
                for (k, e) in AXES.iter().enumerate() {
                    let [w0, w1, w2, w3] = weights;
                    out[k] = Row::new(
                        &[(vertex, *e), (host[0], -e * w0), (host[1], -e * w1), (host[2], -e * w2), (host[3], -e * w3)],
                        d[k],
                        0.0,
                    );
                }
            }
            ConstraintKind::Plane { vertex, point, normal } => {
                out[0] = Row::new(&[(vertex, normal)], normal.dot(&(x[vertex] - point)), 0.0);
            }
            ConstraintKind::Line { vertex, point, normals } => {
                for (k, n) in normals.iter().enumerate() {
                    out[k] = Row::new(&[(vertex, *n)], n.dot(&(x[vertex] - point)), 0.0);
                }
            }
            ConstraintKind::Distance { a, b, length } => {
                let d = x[a] - x[b];
                let dist = d.norm();
                let n = d / dist;
                let dv = v[a] - v[b];
                // ḧ = n·(a_a − a_b) + (|ḋ|² − (n·ḋ)²)/|d|.
                let jdot_v = (dv.norm_squared() - n.dot(&dv).powi(2)) / dist;
                out[0] = Row::new(&[(a, n), (b, -n)], dist - length, jdot_v);
            }
        }
    }
}

impl crate::checkpoint::Persist for Row {
    fn persist(&mut self, ar: &mut crate::checkpoint::Archive<'_>) -> crate::error::Result<()> {
        ar.item(&mut self.terms)?;
        ar.item(&mut self.len)?;
        ar.item(&mut self.h)?;
        ar.item(&mut self.jdot_v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// h along a path x(t) = x0 + t v + t²/2 a: check ḣ = J v and ḧ = J a + J̇ v by differences.
    #[test]
    fn rows_match_differences_of_h() {
        let x0 = [
            Vec3::new(0.1, 0.2, 0.3),
            Vec3::new(1.0, -0.5, 0.2),
            Vec3::new(0.3, 0.9, -0.4),
            Vec3::new(-0.2, 0.1, 1.1),
            Vec3::new(0.5, 0.5, 0.5),
        ];
        let v = [
            Vec3::new(0.3, -0.1, 0.2),
            Vec3::new(-0.4, 0.2, 0.6),
            Vec3::new(0.1, 0.1, -0.3),
            Vec3::new(0.0, 0.5, 0.2),
            Vec3::new(-0.2, 0.3, 0.1),
        ];
        let acc = [
            Vec3::new(1.0, 0.0, -1.0),
            Vec3::new(0.5, 0.2, 0.1),
            Vec3::new(-0.3, 0.4, 0.0),
            Vec3::new(0.2, -0.6, 0.3),
            Vec3::new(0.0, 0.1, 0.2),
        ];
        let kinds = [
            ConstraintKind::Joint { a: 0, b: 1 },
            ConstraintKind::Attach { vertex: 0, host: [1, 2, 3, 4], weights: [0.1, 0.2, 0.3, 0.4] },
            ConstraintKind::Plane { vertex: 2, point: Vec3::new(0.0, 0.0, 1.0), normal: Vec3::new(0.0, 0.6, 0.8) },
            ConstraintKind::Line { vertex: 3, point: Vec3::zeros(), normals: [Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0)] },
            ConstraintKind::Distance { a: 0, b: 3, length: 0.7 },
        ];
        let at = |t: f64| -> (Vec<Vec3>, Vec<Vec3>) {
            ((0..5).map(|i| x0[i] + v[i] * t + acc[i] * (t * t / 2.0)).collect(), (0..5).map(|i| v[i] + acc[i] * t).collect())
        };
        let d = 1e-4;
        for kind in kinds {
            let m = kind.row_count();
            let eval = |t: f64| {
                let (x, vel) = at(t);
                let mut rows = vec![Row::default(); m];
                kind.rows(&x, &vel, &mut rows);
                rows
            };
            let (r0, rp, rm) = (eval(0.0), eval(d), eval(-d));
            for k in 0..m {
                let hdot = (rp[k].h - rm[k].h) / (2.0 * d);
                let hddot = (rp[k].h - 2.0 * r0[k].h + rm[k].h) / (d * d);
                assert!((hdot - r0[k].apply(&v)).abs() < 1e-7, "{kind:?} row {k}");
                assert!((hddot - (r0[k].apply(&acc) + r0[k].jdot_v)).abs() < 1e-5, "{kind:?} row {k}");
            }
        }
    }
}
