//! The tets of the force loop in packets of [`PACKET_TETS`], structure of arrays: each rest
//! quantity of a packet's tets is contiguous, so the SIMD kernel loads it into lanes directly
//! (80 bytes a tet: the six entries of `W = B Bᵀ`, det B, V0 and the four corners).
//!
//! Packets follow the blocks of [`TetColoring`] (a packet never spans two blocks), in the same
//! order as `TetColoring::tets`, so a packet's forces add into the vertices in the order the
//! per-tet loop adds them.

use super::coloring::TetColoring;

/// Tets per packet: the lanes of an AVX-512 register of doubles; AVX2 runs a packet as two
/// halves of 4, the portable fallback as 8 single lanes.
pub const PACKET_TETS: usize = crate::lanes::MAX_LANES;

/// `TetPacket::material` of a packet whose tets have different materials: its tets run through
/// the per-tet kernel.
pub const MIXED_MATERIALS: u32 = u32::MAX;

/// The entries (i, j) of the symmetric `W = B Bᵀ` a packet stores, in `TetPacket::rest_metric`'s
/// order; the other three mirror them.
pub const METRIC_ENTRIES: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

/// Up to [`PACKET_TETS`] tets, by quantity: what the lane kernel reads of them (docs/physics.md
/// §2: with `W = B Bᵀ` and det B, the kernel never needs B itself). Lanes past `len` repeat the
/// first tet with zero volume: they are computed (their corners are valid vertices) and their
/// results dropped.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub struct TetPacket {
    /// `W = B Bᵀ` [1/m²] (`B = Dm⁻¹`): `rest_metric[e][lane]` is entry `METRIC_ENTRIES[e]`.
    pub rest_metric: [[f64; PACKET_TETS]; 6],
    /// det B [1/m³] (= 1 / (6 V0)).
    pub det_inverse_edges: [f64; PACKET_TETS],
    /// Rest volume V0 [m³].
    pub volume: [f64; PACKET_TETS],
    /// Global vertex index of corner k: `vertices[k][lane]`.
    pub vertices: [[u32; PACKET_TETS]; 4],
    /// The material shared by the packet's tets (index into `ElasticTets::materials`), or
    /// [`MIXED_MATERIALS`].
    pub material: u32,
    /// Number of real tets, 1 to [`PACKET_TETS`].
    pub len: u32,
}

/// The packets of every block.
#[derive(Debug, Clone, Default)]
pub struct TetPackets {
    /// Packets in the order of `TetColoring::tets`.
    pub packets: Vec<TetPacket>,
    /// Block `b`'s packets are `packets[block_start[b]..block_start[b + 1]]`.
    pub block_start: Vec<usize>,
}

impl TetPackets {
    /// Packs the tets of each block of `coloring`.
    pub fn new(coloring: &TetColoring) -> Self {
        let mut packets = Vec::with_capacity(coloring.tets.len().div_ceil(PACKET_TETS) + coloring.block_start.len());
        let mut block_start = vec![0];
        for b in 0..coloring.block_start.len() - 1 {
            for tets in coloring.block(b).chunks(PACKET_TETS) {
                let lane = |l: usize| if l < tets.len() { &tets[l] } else { &tets[0] };
                let material = if tets.iter().all(|t| t.material == tets[0].material) { tets[0].material } else { MIXED_MATERIALS };
                packets.push(TetPacket {
                    rest_metric: std::array::from_fn(|e| {
                        let (i, j) = METRIC_ENTRIES[e];
                        std::array::from_fn(|l| {
                            let b = &lane(l).rest.inverse_edges;
                            b.row(i).dot(&b.row(j))
                        })
                    }),
                    det_inverse_edges: std::array::from_fn(|l| lane(l).rest.inverse_edges.determinant()),
                    volume: std::array::from_fn(|l| if l < tets.len() { tets[l].rest.volume } else { 0.0 }),
                    vertices: std::array::from_fn(|k| std::array::from_fn(|l| lane(l).vertices[k])),
                    material,
                    len: tets.len() as u32,
                });
            }
            block_start.push(packets.len());
        }
        TetPackets { packets, block_start }
    }

    /// The packets of block `b`.
    pub fn block(&self, b: usize) -> &[TetPacket] {
        &self.packets[self.block_start[b]..self.block_start[b + 1]]
    }
}
