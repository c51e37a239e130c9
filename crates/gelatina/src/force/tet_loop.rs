//! The per-tet force loop: elastic and viscous forces on the four corners of every tet.
//!
//! Each tet writes its own four corner forces, so the loop runs in parallel without locks; the
//! corners are then summed per vertex through [`super::VertexIncidence`]. Nothing is allocated.

use rayon::prelude::*;

use super::viscosity::{edge_matrix, viscous_stress};
use crate::material::{cofactor, Hyperelastic};
use crate::model::Model;
use crate::{Mat3, Vec3};

/// Below this many tets the loop runs on the calling thread: forking costs more than it saves.
pub const PARALLEL_MIN_TETS: usize = 4096;
/// Tets per parallel task: large enough to amortize scheduling, small enough to balance.
const TETS_PER_TASK: usize = 2048;

/// What the loop found besides the forces.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoopSummary {
    /// Power dissipated by internal viscosity [W].
    pub dissipated_power: f64,
    /// The first tet (lowest index) whose volume is zero or negative, if any.
    pub inverted_tet: Option<usize>,
}

impl LoopSummary {
    fn merge(self, other: LoopSummary) -> LoopSummary {
        LoopSummary {
            dissipated_power: self.dissipated_power + other.dissipated_power,
            inverted_tet: match (self.inverted_tet, other.inverted_tet) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            },
        }
    }
}

#[inline]
fn corner_forces_of_tet(model: &Model, tet: usize, x: &[Vec3], v: &[Vec3], out: &mut [Vec3; 4]) -> (f64, bool) {
    let [i0, i1, i2, i3] = model.tet_vertices[tet].map(|i| i as usize);
    let rest = &model.tet_rest[tet];
    let material = &model.materials[model.tet_material[tet] as usize];
    let c = edge_matrix(x[i0], x[i1], x[i2], x[i3]) * rest.inverse_edges;
    let cof = cofactor(&c);
    let det = c.column(0).dot(&cof.column(0));
    // V0 P: the elastic part of ∂E/∂C.
    let mut dedc = material.elastic.stress_with_cofactor(&c, &cof, det) * rest.volume;
    let mut power = 0.0;
    if material.is_viscous() {
        let c_dot = edge_matrix(v[i0], v[i1], v[i2], v[i3]) * rest.inverse_edges;
        let c_inv = cof.transpose() / det;
        let visc = viscous_stress(&(c_dot * c_inv), material.shear_viscosity, material.bulk_viscosity);
        let volume = rest.volume * det;
        power = volume * visc.power_density;
        dedc += visc.stress * c_inv.transpose() * volume;
    }
    // H = ∂E/∂Ds = (∂E/∂C) Bᵀ; corner k ≥ 1 gets −H column k−1, corner 0 the sum of the columns.
    let h: Mat3 = dedc * rest.inverse_edges.transpose();
    let (h0, h1, h2) = (h.column(0).into_owned(), h.column(1).into_owned(), h.column(2).into_owned());
    *out = [h0 + h1 + h2, -h0, -h1, -h2];
    (power, det.is_nan() || det <= 0.0)
}

/// Computes elastic + viscous corner forces [N] of every tet into `corner_force`
/// (shape (tet_count, 4)); `x` [m] and `v` [m/s] have shape (vertex_count, 3).
pub fn tet_corner_forces(model: &Model, x: &[Vec3], v: &[Vec3], corner_force: &mut [[Vec3; 4]]) -> LoopSummary {
    let chunk = |(task, forces): (usize, &mut [[Vec3; 4]])| {
        let mut summary = LoopSummary::default();
        let first = task * TETS_PER_TASK;
        for (k, out) in forces.iter_mut().enumerate() {
            let (power, inverted) = corner_forces_of_tet(model, first + k, x, v, out);
            summary.dissipated_power += power;
            if inverted && summary.inverted_tet.is_none() {
                summary.inverted_tet = Some(first + k);
            }
        }
        summary
    };
    if model.tet_count() < PARALLEL_MIN_TETS {
        return corner_force.chunks_mut(TETS_PER_TASK).enumerate().map(chunk).fold(LoopSummary::default(), LoopSummary::merge);
    }
    corner_force.par_chunks_mut(TETS_PER_TASK).enumerate().map(chunk).reduce(LoopSummary::default, LoopSummary::merge)
}

/// Sums corner forces into vertex forces [N], shape (vertex_count, 3), overwriting `force`.
pub fn gather_vertex_forces(model: &Model, corner_force: &[[Vec3; 4]], force: &mut [Vec3]) {
    let inc = &model.incidence;
    let flat: &[Vec3] = corner_force.as_flattened();
    let gather = |(i, f): (usize, &mut Vec3)| {
        let range = inc.start[i] as usize..inc.start[i + 1] as usize;
        *f = inc.corner[range].iter().map(|&s| flat[s as usize]).sum();
    };
    if model.tet_count() < PARALLEL_MIN_TETS {
        force.iter_mut().enumerate().for_each(gather);
    } else {
        force.par_iter_mut().enumerate().for_each(gather);
    }
}

/// Total elastic energy Σ V0 ψ(C) [J] at positions `x` (shape (vertex_count, 3)).
pub fn elastic_energy(model: &Model, x: &[Vec3]) -> f64 {
    let energy = |tet: usize| {
        let [i0, i1, i2, i3] = model.tet_vertices[tet].map(|i| i as usize);
        let rest = &model.tet_rest[tet];
        let c = edge_matrix(x[i0], x[i1], x[i2], x[i3]) * rest.inverse_edges;
        rest.volume * model.materials[model.tet_material[tet] as usize].elastic.energy_density(&c)
    };
    if model.tet_count() < PARALLEL_MIN_TETS {
        (0..model.tet_count()).map(energy).sum()
    } else {
        (0..model.tet_count()).into_par_iter().map(energy).sum()
    }
}
