//! The per-tet force loop: elastic and viscous forces on the four corners of every tet, added
//! into the vertex forces.
//!
//! The kernel is [`ForceKernel`]'s choice: packets of tets in SIMD lanes (`lane_kernel.rs`, what
//! runs use) or one tet at a time (`corner_forces` below, the reference).
//!
//! Small models run in one sequential pass. Large ones run colour by colour (see
//! [`super::TetColoring`]): the blocks of a colour share no vertex, so threads add into the
//! vertex forces directly, with no per-tet buffer and no gather pass. Nothing is allocated.

use rayon::prelude::*;

use super::coloring::{material_of, ForceTet};
use super::lane_kernel::{ForceKernel, PacketEnergy, PacketForces};
use super::packets::TetPackets;
use super::viscosity::{edge_matrix, viscous_stress};
use crate::material::{cofactor, Hyperelastic, Material};
use crate::{Mat3, Vec3};

/// Below this many tets the loop runs on the calling thread: forking costs more than it saves.
pub const PARALLEL_MIN_TETS: usize = 4096;

/// The tets as the force loop reads them: their materials, and the tets packed with their rest
/// data and coloured for parallel accumulation.
#[derive(Debug, Clone)]
pub struct ElasticTets {
    /// Distinct materials.
    pub materials: Vec<Material>,
    /// Index into `materials` of each tet, length tet_count.
    pub tet_material: Vec<u32>,
    /// The tets packed and coloured for the force loop.
    pub coloring: super::TetColoring,
    /// The same tets in packets for the lane kernel, block by block.
    pub packets: TetPackets,
    /// The kernel `tet_forces` runs: lanes on the widest instruction set found at build.
    pub kernel: ForceKernel,
}

impl ElasticTets {
    /// The tets of `coloring` with their materials, run by the native lane kernel.
    pub fn new(materials: Vec<Material>, tet_material: Vec<u32>, coloring: super::TetColoring) -> Self {
        let packets = TetPackets::new(&coloring);
        ElasticTets { materials, tet_material, coloring, packets, kernel: ForceKernel::native() }
    }
}

/// What the loop found besides the forces.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoopSummary {
    /// Power dissipated by internal viscosity [W].
    pub dissipated_power: f64,
    /// The lowest-index tet whose volume is zero or negative, if any, among tets whose
    /// material does not allow inversion ([`crate::material::ElasticModel::allows_inversion`]).
    pub inverted_tet: Option<usize>,
}

impl LoopSummary {
    pub(super) fn merge(self, other: LoopSummary) -> LoopSummary {
        LoopSummary {
            dissipated_power: self.dissipated_power + other.dissipated_power,
            inverted_tet: match (self.inverted_tet, other.inverted_tet) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            },
        }
    }
}

/// Corner forces [N] of one tet, its dissipated power [W], and whether it is inverted although
/// its material forbids it.
#[inline]
fn corner_forces(t: &ForceTet, material: &Material, x: &[Vec3], v: &[Vec3]) -> ([Vec3; 4], f64, bool) {
    let [i0, i1, i2, i3] = t.vertices.map(|i| i as usize);
    let rest = &t.rest;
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
    let forbidden = !material.elastic.allows_inversion() && (det.is_nan() || det <= 0.0);
    ([h0 + h1 + h2, -h0, -h1, -h2], power, forbidden)
}

/// Vertex forces shared between the threads of one colour.
#[derive(Clone, Copy)]
struct SharedForces(*mut Vec3);
// SAFETY: used only within one colour, whose blocks share no vertex, so no two threads ever touch
// the same element; the slice outlives the parallel loop that uses the pointer.
unsafe impl Send for SharedForces {}
unsafe impl Sync for SharedForces {}

/// The per-tet kernel over `tets`, adding corner forces through `add(vertex, force)`.
pub(super) fn accumulate(
    tets: &[ForceTet],
    materials: &[Material],
    x: &[Vec3],
    v: &[Vec3],
    mut add: impl FnMut(usize, Vec3),
) -> LoopSummary {
    let mut summary = LoopSummary::default();
    for t in tets {
        let (f, power, inverted) = corner_forces(t, material_of(materials, t), x, v);
        for (k, &i) in t.vertices.iter().enumerate() {
            add(i as usize, f[k]);
        }
        summary.dissipated_power += power;
        if inverted {
            summary = summary.merge(LoopSummary { dissipated_power: 0.0, inverted_tet: Some(t.tet as usize) });
        }
    }
    summary
}

/// The forces of block `b` by `kernel`, added through `add(vertex, force)`.
fn block_forces(elastic: &ElasticTets, kernel: ForceKernel, b: usize, x: &[Vec3], v: &[Vec3], add: impl FnMut(usize, Vec3)) -> LoopSummary {
    let (tets, materials) = (elastic.coloring.block(b), &elastic.materials);
    match kernel {
        ForceKernel::PerTet => accumulate(tets, materials, x, v, add),
        ForceKernel::Lanes(arch) => arch.dispatch(PacketForces { packets: elastic.packets.block(b), tets, materials, x, v, add }),
    }
}

/// Elastic + viscous forces [N] on every vertex, shape (vertex_count, 3), overwriting `force`;
/// `x` [m] and `v` [m/s] have shape (vertex_count, 3).
pub fn tet_forces(elastic: &ElasticTets, x: &[Vec3], v: &[Vec3], force: &mut [Vec3]) -> LoopSummary {
    tet_forces_with(elastic, elastic.kernel, x, v, force)
}

/// [`tet_forces`] by the given kernel (to compare kernels and time them).
pub fn tet_forces_with(elastic: &ElasticTets, kernel: ForceKernel, x: &[Vec3], v: &[Vec3], force: &mut [Vec3]) -> LoopSummary {
    force.iter_mut().for_each(|f| *f = Vec3::zeros());
    let coloring = &elastic.coloring;
    if coloring.block_start.len() == 2 {
        return block_forces(elastic, kernel, 0, x, v, |i, f| force[i] += f);
    }
    let shared = SharedForces(force.as_mut_ptr());
    let mut summary = LoopSummary::default();
    for c in 0..coloring.color_count() {
        // One block per leaf (`with_max_len(1)`): rayon then splits at midpoints down to single
        // blocks whatever the number of threads or who steals what, so the sums below add in
        // one fixed tree and the result is the same bit for bit (docs/ARCHITECTURE.md).
        let part = (coloring.color_start[c]..coloring.color_start[c + 1])
            .into_par_iter()
            .with_max_len(1)
            .map(|b| {
                let out = shared;
                block_forces(elastic, kernel, b, x, v, |i, f| {
                    // SAFETY: see `SharedForces`; i < vertex_count because the mesh was validated.
                    unsafe { *out.0.add(i) += f }
                })
            })
            .reduce(LoopSummary::default, LoopSummary::merge);
        summary = summary.merge(part);
    }
    summary
}

/// Number of tets whose volume is zero or negative at positions `x` (shape (vertex_count, 3)),
/// whatever their material.
pub fn inverted_tet_count(elastic: &ElasticTets, x: &[Vec3]) -> usize {
    elastic
        .coloring
        .tets
        .iter()
        .filter(|t| {
            let [i0, i1, i2, i3] = t.vertices.map(|i| i as usize);
            let det = (edge_matrix(x[i0], x[i1], x[i2], x[i3]) * t.rest.inverse_edges).determinant();
            det.is_nan() || det <= 0.0
        })
        .count()
}

/// Elastic energy V0 ψ(C) [J] of tet `t` at positions `x`, by the per-tet kernel.
pub(super) fn tet_energy(t: &ForceTet, materials: &[Material], x: &[Vec3]) -> f64 {
    let [i0, i1, i2, i3] = t.vertices.map(|i| i as usize);
    let c = edge_matrix(x[i0], x[i1], x[i2], x[i3]) * t.rest.inverse_edges;
    t.rest.volume * material_of(materials, t).elastic.energy_density(&c)
}

/// Total elastic energy Σ V0 ψ(C) [J] at positions `x` (shape (vertex_count, 3)).
pub fn elastic_energy(elastic: &ElasticTets, x: &[Vec3]) -> f64 {
    elastic_energy_with(elastic, elastic.kernel, x)
}

/// [`elastic_energy`] by the given kernel. Tets are summed in the force loop's order, block by
/// block; the blocks' sums add in one fixed tree (one block per leaf), whatever the number of
/// threads.
pub fn elastic_energy_with(elastic: &ElasticTets, kernel: ForceKernel, x: &[Vec3]) -> f64 {
    let coloring = &elastic.coloring;
    let block = |b: usize| {
        let (tets, materials) = (coloring.block(b), &elastic.materials);
        match kernel {
            ForceKernel::PerTet => tets.iter().map(|t| tet_energy(t, materials, x)).sum::<f64>(),
            ForceKernel::Lanes(arch) => arch.dispatch(PacketEnergy { packets: elastic.packets.block(b), tets, materials, x }),
        }
    };
    let blocks = coloring.block_start.len() - 1;
    if blocks == 1 {
        block(0)
    } else {
        (0..blocks).into_par_iter().with_max_len(1).map(block).sum()
    }
}
