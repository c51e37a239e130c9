//! Checks that need more than one call's input: holds that conflict, constraints that do not
//! hold at the start, and bodies that start inside colliders or each other. Each error names
//! the body, vertex, constraint or triangle at fault and says what to change. (Checks of one
//! call's own input live in the builder's methods.)

use super::builder::ModelBuilder;
use super::extent;
use crate::collision::{intersecting_triangles, CollisionSurfaces, ContactMaterial};
use crate::constraint::{Constraint, ConstraintKind, Row};
use crate::error::{GelatinaError, Result};
use crate::limits;
use crate::Vec3;

/// Constraints whose initial violation |h| exceeds this fraction of the scene's size are
/// rejected: bodies must be placed so that their joints and slides hold at the start.
const INITIAL_GAP_RELATIVE: f64 = 1e-6;
/// At the start, a vertex is checked against the obstacle faces within this fraction of the
/// model's size (it is behind the nearest one: the body starts inside).
const INITIAL_SEARCH_RELATIVE: f64 = 0.1;
/// A vertex deeper than this fraction of the model's size inside a collider at the start is an
/// error (the scene is set up intersecting).
const INITIAL_PENETRATION_RELATIVE: f64 = 1e-6;
/// Barycentric coordinates must sum to 1 within this.
const BARYCENTRIC_SUM_TOLERANCE: f64 = 1e-9;

/// A contact material's coefficients against [`limits::FRICTION`] and [`limits::RESTITUTION`].
pub(super) fn check_material(m: &ContactMaterial, what: &str) -> Result<()> {
    let friction = limits::FRICTION.contains(m.static_friction) && limits::FRICTION.contains(m.kinetic_friction);
    if !(friction && limits::RESTITUTION.contains(m.restitution)) {
        return Err(GelatinaError::Model(format!(
            "{what}: friction {} (static {}) must be finite and ≥ 0, restitution {} between 0 and 1",
            m.kinetic_friction, m.static_friction, m.restitution
        )));
    }
    Ok(())
}

/// One constraint's own values: compliance, distinct vertices, and its kind's parameters.
pub(super) fn check_constraint(c: &Constraint) -> Result<()> {
    if !(c.compliance.is_finite() && c.compliance >= 0.0) {
        return Err(GelatinaError::Model(format!(
            "constraint '{}': compliance {} must be a finite number ≥ 0 (0 for a hard constraint)",
            c.name, c.compliance
        )));
    }
    let vertices = c.kind.vertices();
    let mut sorted = vertices.clone();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.len() != vertices.len() {
        return Err(GelatinaError::Model(format!("constraint '{}' names the same vertex twice", c.name)));
    }
    match &c.kind {
        ConstraintKind::Distance { length, .. } if !(length.is_finite() && *length > 0.0) => {
            Err(GelatinaError::Model(format!("constraint '{}': the two vertices must start apart (distance {length})", c.name)))
        }
        ConstraintKind::Attach { weights, .. }
            if weights.iter().any(|w| !w.is_finite()) || (weights.iter().sum::<f64>() - 1.0).abs() > BARYCENTRIC_SUM_TOLERANCE =>
        {
            Err(GelatinaError::Model(format!("constraint '{}': barycentric coordinates {weights:?} must be finite and sum to 1", c.name)))
        }
        ConstraintKind::Plane { point, normal, .. } if point.iter().chain(normal.iter()).any(|v| !v.is_finite()) => {
            Err(GelatinaError::Model(format!("constraint '{}': the plane must be finite", c.name)))
        }
        ConstraintKind::Line { point, normals, .. }
            if point.iter().chain(normals[0].iter()).chain(normals[1].iter()).any(|v| !v.is_finite()) =>
        {
            Err(GelatinaError::Model(format!("constraint '{}': the line must be finite", c.name)))
        }
        _ => Ok(()),
    }
}

impl ModelBuilder {
    /// No vertex is both pinned and prescribed, or prescribed twice.
    pub(super) fn validate_holds(&self, vertex_count: usize, pinned: &[bool]) -> Result<()> {
        let mut prescribed_by = vec![usize::MAX; vertex_count];
        for (k, p) in self.prescriptions.iter().enumerate() {
            for &i in &p.vertices {
                let (body, local) = self.locate(i);
                if pinned[i] {
                    return Err(GelatinaError::Model(format!(
                        "vertex {local} of body '{body}' is both pinned and prescribed (prescription {k}); a vertex can be held one way only"
                    )));
                }
                if prescribed_by[i] != usize::MAX {
                    return Err(GelatinaError::Model(format!(
                        "vertex {local} of body '{body}' is prescribed twice (prescriptions {} and {k})",
                        prescribed_by[i]
                    )));
                }
                prescribed_by[i] = k;
            }
        }
        Ok(())
    }

    /// Every constraint holds at the rest positions `x`, within a fraction of the scene's size
    /// (wholly held ones are reported by `ConstraintSet::new` with their names).
    pub(super) fn validate_initial_gaps(&self, x: &[Vec3], vertex_eliminated: &[bool]) -> Result<()> {
        let tolerance = INITIAL_GAP_RELATIVE * extent(x);
        let v0 = vec![Vec3::zeros(); x.len()];
        for c in &self.constraints {
            if c.compliance == 0.0 && c.kind.vertices().iter().all(|&i| vertex_eliminated[i]) {
                continue;
            }
            let mut rows = vec![Row::default(); c.kind.row_count()];
            c.kind.rows(x, &v0, &mut rows);
            let gap = rows.iter().map(|r| r.h * r.h).sum::<f64>().sqrt();
            if gap > tolerance {
                return Err(GelatinaError::Model(format!(
                    "constraint '{}' does not hold at the start: it is off by {gap:.3e} m (tolerance {tolerance:.1e} m); \
                     place the bodies so that it holds",
                    c.name
                )));
            }
        }
        Ok(())
    }

    /// No colliding vertex starts inside a plane or behind an obstacle face.
    pub(super) fn check_colliders_apart(&self, x: &[Vec3], collision_vertices: &[(usize, usize)], extent: f64) -> Result<()> {
        for (k, plane) in self.planes.iter().enumerate() {
            for &(g, _) in collision_vertices {
                let depth = -plane.gap(x[g]);
                if depth > INITIAL_PENETRATION_RELATIVE * extent {
                    let (body, local) = self.locate(g);
                    return Err(GelatinaError::Model(format!(
                        "body '{body}' starts intersecting plane {k}: its vertex {local} is {depth:.3e} m inside; \
                         move the body (or the plane) so that they start apart"
                    )));
                }
            }
        }
        for (k, obstacle) in self.obstacles.iter().enumerate() {
            for &(g, _) in collision_vertices {
                let Some((face, _)) = obstacle.nearest_face(x[g], INITIAL_SEARCH_RELATIVE * extent) else { continue };
                let [a, b, c] = obstacle.corners(face);
                let depth = -(b - a).cross(&(c - a)).normalize().dot(&(x[g] - a));
                if depth > INITIAL_PENETRATION_RELATIVE * extent {
                    let (body, local) = self.locate(g);
                    return Err(GelatinaError::Model(format!(
                        "body '{body}' starts intersecting obstacle {k}: its vertex {local} is {depth:.3e} m behind face {face}; \
                         move the body (or the obstacle) so that they start apart"
                    )));
                }
            }
        }
        Ok(())
    }

    /// Rejects surfaces that start intersecting each other (or themselves), naming the bodies
    /// and the triangles.
    pub(super) fn check_surfaces_apart(&self, surfaces: &CollisionSurfaces, x: &[Vec3]) -> Result<()> {
        if surfaces.pairs.iter().all(|&(_, t)| surfaces.surfaces[t].fixed) {
            return Ok(());
        }
        let (mut faces, mut group) = (Vec::new(), Vec::new());
        // Bodies against bodies (obstacles are checked vertex by vertex, above).
        for (s, surface) in surfaces.surfaces.iter().enumerate().filter(|(_, s)| !s.fixed) {
            faces.extend_from_slice(&surface.faces);
            group.extend(std::iter::repeat_n(s, surface.faces.len()));
        }
        let hits = intersecting_triangles(x, &faces, &group, |g, h| surfaces.pairs.contains(&(g, h)));
        let Some(&(i, j)) = hits.first() else { return Ok(()) };
        let describe = |k: usize| {
            let (body, _) = self.locate(faces[k][0]);
            let start = self.bodies[surfaces.surfaces[group[k]].body].0.vertex_start;
            (body, faces[k].map(|v| v - start))
        };
        let ((body_i, tri_i), (body_j, tri_j)) = (describe(i), describe(j));
        let what = if group[i] == group[j] {
            format!("body '{body_i}' starts intersecting itself")
        } else {
            format!("bodies '{body_i}' and '{body_j}' start intersecting")
        };
        Err(GelatinaError::Model(format!(
            "{what}: its surface triangle {tri_i:?} crosses {}triangle {tri_j:?} ({} intersecting triangle pairs in all); \
             move the bodies apart, or switch their collisions off",
            if group[i] == group[j] { String::new() } else { format!("'{body_j}' surface ") },
            hits.len()
        )))
    }
}
