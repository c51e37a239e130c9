//! The force loop's per-tet kernel on packets of tets in SIMD lanes (docs/physics.md §2–5):
//! what the per-tet kernel of `tet_loop.rs` computes — elastic stress, viscous stress, corner
//! forces, dissipated power, the inversion check, the energy — one tet per lane, in the form of
//! physics §2 that works on the current edges Ds and the rest metric W = B Bᵀ without forming
//! C (fewer operations and 80 rest bytes a tet instead of 104).
//!
//! [`pulp::Arch`] picks the instruction set at run time (AVX-512: 8 lanes, AVX2: 4, otherwise 1),
//! and the kernel is compiled once for each. A lane does the same IEEE operations in the same
//! order on every one, and a packet's corner forces are added into the vertices lane after
//! lane, in the per-tet loop's order: the forces are the same bits whatever the machine.
//!
//! Packets whose tets have different materials, and models without a lane form (fixed
//! corotated: its polar decomposition is iterative), run through the per-tet kernel.

use pulp::{Simd, WithSimd};

use super::coloring::ForceTet;
use super::packets::{TetPacket, METRIC_ENTRIES, MIXED_MATERIALS, PACKET_TETS};
use super::tet_loop::{accumulate, tet_energy, LoopSummary};
use super::viscosity::viscous_stress_lanes;
use crate::lanes::{LaneHyperelastic, LaneMat3, Lanes, MAX_LANES};
use crate::material::{ElasticModel, LiesenfeldStolfi, Material, NeoHookean, StVenantKirchhoff, StableNeoHookean};
use crate::Vec3;

/// Which kernel the force loop runs.
#[derive(Debug, Clone, Copy)]
pub enum ForceKernel {
    /// One tet at a time with nalgebra's 3×3 matrices: the reference the lanes are tested against.
    PerTet,
    /// Packets of tets in the lanes of the given instruction set.
    Lanes(pulp::Arch),
}

impl ForceKernel {
    /// Lanes on the widest instruction set this processor has.
    pub fn native() -> Self {
        ForceKernel::Lanes(pulp::Arch::new())
    }

    /// Lanes without SIMD instructions (one lane): what any processor runs.
    pub fn portable() -> Self {
        ForceKernel::Lanes(pulp::Arch::Scalar)
    }

    /// Tets computed at once: 1 for the per-tet kernel and the portable lanes, 4 on AVX2, 8 on
    /// AVX-512.
    pub fn lanes(&self) -> usize {
        struct LaneCount;
        impl WithSimd for LaneCount {
            type Output = usize;
            fn with_simd<S: Simd>(self, _: S) -> usize {
                S::F64_LANES
            }
        }
        match self {
            ForceKernel::PerTet => 1,
            ForceKernel::Lanes(arch) => arch.dispatch(LaneCount),
        }
    }
}

/// The forces of one block's packets, added through `add(vertex, force)`.
pub(super) struct PacketForces<'a, A: FnMut(usize, Vec3)> {
    /// The block's packets.
    pub packets: &'a [TetPacket],
    /// The same tets one by one (`TetColoring::block`), for packets the lanes do not take.
    pub tets: &'a [ForceTet],
    pub materials: &'a [Material],
    /// Positions [m] and velocities [m/s], shape (vertex_count, 3).
    pub x: &'a [Vec3],
    pub v: &'a [Vec3],
    pub add: A,
}

impl<A: FnMut(usize, Vec3)> WithSimd for PacketForces<'_, A> {
    type Output = LoopSummary;

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> LoopSummary {
        let (packets, tets, materials) = (self.packets, self.tets, self.materials);
        let mut visit = ForcesVisit { forces: self, summary: LoopSummary::default() };
        for_each_packet(simd, packets, tets, materials, &mut visit);
        visit.summary
    }
}

/// What [`PacketForces`] does with each packet.
struct ForcesVisit<'a, A: FnMut(usize, Vec3)> {
    forces: PacketForces<'a, A>,
    summary: LoopSummary,
}

impl<A: FnMut(usize, Vec3)> PacketVisit for ForcesVisit<'_, A> {
    #[inline(always)]
    fn lanes<S: Simd>(&mut self, simd: S, model: LaneModel, material: &Material, packet: &TetPacket, tets: &[ForceTet]) {
        let f = &mut self.forces;
        self.summary = self.summary.merge(model.forces(simd, material, packet, tets, f.x, f.v, &mut f.add));
    }

    #[inline(always)]
    fn per_tet(&mut self, tets: &[ForceTet]) {
        let f = &mut self.forces;
        self.summary = self.summary.merge(accumulate(tets, f.materials, f.x, f.v, &mut f.add));
    }
}

/// The elastic energy Σ V0 ψ [J] of one block's packets, summed tet after tet in the per-tet
/// order.
pub(super) struct PacketEnergy<'a> {
    /// The block's packets.
    pub packets: &'a [TetPacket],
    /// The same tets one by one, for packets the lanes do not take.
    pub tets: &'a [ForceTet],
    pub materials: &'a [Material],
    /// Positions [m], shape (vertex_count, 3).
    pub x: &'a [Vec3],
}

impl WithSimd for PacketEnergy<'_> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> f64 {
        let mut visit = EnergyVisit { materials: self.materials, x: self.x, sum: 0.0 };
        for_each_packet(simd, self.packets, self.tets, self.materials, &mut visit);
        visit.sum
    }
}

/// What [`PacketEnergy`] does with each packet.
struct EnergyVisit<'a> {
    materials: &'a [Material],
    x: &'a [Vec3],
    sum: f64,
}

impl PacketVisit for EnergyVisit<'_> {
    #[inline(always)]
    fn lanes<S: Simd>(&mut self, simd: S, model: LaneModel, _: &Material, packet: &TetPacket, _: &[ForceTet]) {
        model.energy(simd, packet, self.x, &mut self.sum);
    }

    #[inline(always)]
    fn per_tet(&mut self, tets: &[ForceTet]) {
        for t in tets {
            self.sum += tet_energy(t, self.materials, self.x);
        }
    }
}

/// What runs on each packet of a block: the lanes for a packet of one material with a lane
/// form, the per-tet kernel otherwise. A trait, not a closure, so that the lane arithmetic is
/// compiled inside the dispatched function (see `crate::lanes`).
trait PacketVisit {
    fn lanes<S: Simd>(&mut self, simd: S, model: LaneModel, material: &Material, packet: &TetPacket, tets: &[ForceTet]);
    fn per_tet(&mut self, tets: &[ForceTet]);
}

/// Visits a block's packets in order, the packets two ahead prefetched; `tets` are the same
/// tets one by one.
#[inline(always)]
fn for_each_packet<S: Simd>(simd: S, packets: &[TetPacket], tets: &[ForceTet], materials: &[Material], visit: &mut impl PacketVisit) {
    for (p, packet) in packets.iter().enumerate() {
        if let Some(ahead) = packets.get(p + PREFETCH_PACKETS) {
            prefetch(ahead);
        }
        let tets = &tets[p * PACKET_TETS..p * PACKET_TETS + packet.len as usize];
        let material = (packet.material != MIXED_MATERIALS).then(|| &materials[packet.material as usize]);
        match material.and_then(|m| LaneModel::of(&m.elastic).map(|model| (model, m))) {
            Some((model, m)) => visit.lanes(simd, model, m, packet, tets),
            None => visit.per_tet(tets),
        }
    }
}

/// A packet's elastic model, where it has a lane form.
#[derive(Clone, Copy)]
enum LaneModel {
    LiesenfeldStolfi(LiesenfeldStolfi),
    StableNeoHookean(StableNeoHookean),
    NeoHookean(NeoHookean),
    StVenantKirchhoff(StVenantKirchhoff),
}

/// `$body` with `$m` bound to the model inside whichever variant `$self` is: one copy of the
/// kernel per model, each with its formulas inlined.
macro_rules! each_lane_model {
    ($self:expr, $m:ident => $body:expr) => {
        match $self {
            LaneModel::LiesenfeldStolfi($m) => $body,
            LaneModel::StableNeoHookean($m) => $body,
            LaneModel::NeoHookean($m) => $body,
            LaneModel::StVenantKirchhoff($m) => $body,
        }
    };
}

impl LaneModel {
    /// The lane form of `elastic`, if it has one (fixed corotated does not: its polar
    /// decomposition is iterative).
    fn of(elastic: &ElasticModel) -> Option<LaneModel> {
        match *elastic {
            ElasticModel::LiesenfeldStolfi(e) => Some(LaneModel::LiesenfeldStolfi(e)),
            ElasticModel::StableNeoHookean(e) => Some(LaneModel::StableNeoHookean(e)),
            ElasticModel::NeoHookean(e) => Some(LaneModel::NeoHookean(e)),
            ElasticModel::StVenantKirchhoff(e) => Some(LaneModel::StVenantKirchhoff(e)),
            ElasticModel::FixedCorotated(_) => None,
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn forces<S: Simd>(
        self,
        simd: S,
        material: &Material,
        packet: &TetPacket,
        tets: &[ForceTet],
        x: &[Vec3],
        v: &[Vec3],
        add: &mut impl FnMut(usize, Vec3),
    ) -> LoopSummary {
        each_lane_model!(self, m => packet_forces(simd, &m, material, packet, tets, x, v, add))
    }

    #[inline(always)]
    fn energy<S: Simd>(self, simd: S, packet: &TetPacket, x: &[Vec3], sum: &mut f64) {
        each_lane_model!(self, m => packet_energy(simd, &m, packet, x, sum))
    }
}

/// Adds the energies V0 ψ [J] of one packet's tets to `sum`, lane after lane.
#[inline(always)]
fn packet_energy<S: Simd, M: LaneHyperelastic>(simd: S, model: &M, packet: &TetPacket, x: &[Vec3], sum: &mut f64) {
    let len = packet.len as usize;
    for first in (0..len).step_by(S::F64_LANES) {
        let ds = gather_edges(simd, x, packet, first);
        let det = ds.det_with_cofactor(&ds.cofactor()) * Lanes::load(simd, &packet.det_inverse_edges[first..]);
        let b = ds.mul(&rest_metric(simd, packet, first)).mul_tr_symmetric(&ds);
        let energy = (model.energy_lanes(&b, det) * Lanes::load(simd, &packet.volume[first..])).to_array();
        for e in &energy[..S::F64_LANES.min(len - first)] {
            *sum += e;
        }
    }
}

/// `W = B Bᵀ` in lanes `first..` of `packet`.
#[inline(always)]
fn rest_metric<S: Simd>(simd: S, packet: &TetPacket, first: usize) -> LaneMat3<S> {
    let mut w = LaneMat3::zeros(simd);
    for (&(i, j), entries) in METRIC_ENTRIES.iter().zip(&packet.rest_metric) {
        w.0[j][i] = Lanes::load(simd, &entries[first..]);
        w.0[i][j] = w.0[j][i];
    }
    w
}

/// Packets ahead of the one computed whose memory is requested: the kernel consumes a packet
/// faster than the hardware prefetcher fetches the stream on its own (measured at 1M tets: a
/// third of the time waited on the packets' first lines).
const PREFETCH_PACKETS: usize = 2;

/// Asks for `packet`'s cache lines without waiting for them.
#[inline(always)]
fn prefetch(packet: &TetPacket) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        const LINE: usize = 64;
        let start = (packet as *const TetPacket).cast::<i8>();
        for offset in (0..size_of::<TetPacket>()).step_by(LINE) {
            // SAFETY: a prefetch never faults, and the address lies within `packet`.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(start.add(offset)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = packet;
}

/// The edge matrix of the corners' `values` in lanes `first..`: lane `l` of corner k is
/// `values[packet.vertices[k][first + l]]`. (Loops, not closures: see `crate::lanes`.)
#[inline(always)]
fn gather_edges<S: Simd>(simd: S, values: &[Vec3], packet: &TetPacket, first: usize) -> LaneMat3<S> {
    let mut corners = [[Lanes::splat(simd, 0.0); 3]; 4];
    for (k, corner) in corners.iter_mut().enumerate() {
        let mut buf = [[0.0; MAX_LANES]; 3];
        for l in 0..S::F64_LANES {
            let p = values[packet.vertices[k][first + l] as usize];
            (buf[0][l], buf[1][l], buf[2][l]) = (p.x, p.y, p.z);
        }
        for d in 0..3 {
            corner[d] = Lanes::load(simd, &buf[d]);
        }
    }
    LaneMat3::edges(&corners)
}

/// Forces of one packet of one material with elastic model `model`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn packet_forces<S: Simd, M: LaneHyperelastic>(
    simd: S,
    model: &M,
    material: &Material,
    packet: &TetPacket,
    tets: &[ForceTet],
    x: &[Vec3],
    v: &[Vec3],
    add: &mut impl FnMut(usize, Vec3),
) -> LoopSummary {
    let mut summary = LoopSummary::default();
    let forbid_inversion = !material.elastic.allows_inversion();
    let len = packet.len as usize;
    for first in (0..len).step_by(S::F64_LANES) {
        // In terms of Ds (docs/physics.md §2, `SpatialStress`): T = Ds W = C Bᵀ, b = T Dsᵀ = C Cᵀ,
        // det C = det Ds det B, and H = V0 (K + k I) T + σ cof(Ds) / 6.
        let ds = gather_edges(simd, x, packet, first);
        let cof = ds.cofactor();
        let det_ds = ds.det_with_cofactor(&cof);
        let det = det_ds * Lanes::load(simd, &packet.det_inverse_edges[first..]);
        let t = ds.mul(&rest_metric(simd, packet, first));
        let volume = Lanes::load(simd, &packet.volume[first..]);
        let stress = model.stress_lanes(&t.mul_tr_symmetric(&ds), det);
        let sixth = Lanes::splat(simd, 1.0 / 6.0);
        let mut h = match stress.k {
            Some(k) => k.add_diagonal(stress.k_iso).mul(&t).scale(volume),
            None => t.scale(stress.k_iso * volume),
        };
        h = h.add(&cof.scale(stress.sigma * sixth));
        let mut power = None;
        if material.is_viscous() {
            // L = Ċ C⁻¹ = Ḋs Ds⁻¹; the viscous H = V0 det C S C⁻ᵀ Bᵀ = S cof(Ds) / 6.
            let l = gather_edges(simd, v, packet, first).mul_tr(&cof).scale(Lanes::splat(simd, 1.0) / det_ds);
            let (stress, power_density) = viscous_stress_lanes(&l, material.shear_viscosity, material.bulk_viscosity);
            power = Some((power_density * volume * det).to_array());
            h = h.add(&stress.mul(&cof).scale(sixth));
        }
        // Corner k ≥ 1 gets −H column k−1, corner 0 the sum of the columns.
        let mut f = [[[0.0; MAX_LANES]; 3]; 4];
        for (i, axis) in f[0].iter_mut().enumerate() {
            *axis = (h.0[0][i] + h.0[1][i] + h.0[2][i]).to_array();
        }
        for (k, corner) in f.iter_mut().enumerate().skip(1) {
            for (i, axis) in corner.iter_mut().enumerate() {
                *axis = (-h.0[k - 1][i]).to_array();
            }
        }
        let det = det.to_array();
        for l in 0..S::F64_LANES.min(len - first) {
            for (k, fk) in f.iter().enumerate() {
                add(packet.vertices[k][first + l] as usize, Vec3::new(fk[0][l], fk[1][l], fk[2][l]));
            }
            if let Some(power) = &power {
                summary.dissipated_power += power[l];
            }
            if forbid_inversion && (det[l].is_nan() || det[l] <= 0.0) {
                summary = summary.merge(LoopSummary { dissipated_power: 0.0, inverted_tet: Some(tets[first + l].tet as usize) });
            }
        }
    }
    summary
}
