//! Tets packed in the order the force loop visits them, in blocks, and the blocks grouped into
//! colours: no two blocks of a colour share a vertex, so the blocks of one colour add their corner
//! forces straight into the vertex forces from many threads without conflicts.
//!
//! A block is a run of consecutive tets, spatially compact in well-numbered meshes, so it
//! touches few vertices and conflicts with few blocks: a handful of colours, each streaming
//! through its part of the vertex arrays once.

use crate::material::Material;
use crate::mesh::TetRest;
use crate::Vec3;

/// Everything the force loop reads of one tet, contiguous (104 bytes), so each block is one
/// stream through memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceTet {
    /// Global vertex indices.
    pub vertices: [u32; 4],
    /// Index into `Model::materials`.
    pub material: u32,
    /// The tet's index in the model (for error messages and per-tet outputs).
    pub tet: u32,
    /// Rest data.
    pub rest: TetRest,
}

/// The packed tets, their blocks and the colour ranges.
#[derive(Debug, Clone)]
pub struct TetColoring {
    /// Tets in visiting order.
    pub tets: Vec<ForceTet>,
    /// Block `b` is `tets[block_start[b]..block_start[b + 1]]`.
    pub block_start: Vec<usize>,
    /// Colour `c` is blocks `color_start[c]..color_start[c + 1]`.
    pub color_start: Vec<usize>,
}

/// More colours than this and the loop runs as one sequential block instead.
const MAX_COLORS: usize = 128;
/// Tets per block: one thread's unit of work.
pub const BLOCK_TETS: usize = 512;

/// A colouring whose colours hold fewer blocks than this on average leaves threads idle: the
/// tets are then packed in the Morton order of their centroids instead, which makes blocks
/// compact (meshes whose numbering is not spatial, such as most files from mesh generators).
const MIN_BLOCKS_PER_COLOR: usize = 4;
/// Tets per block in Morton order: compact blocks conflict with few others, so smaller ones
/// still colour well and give the threads more blocks per colour.
const MORTON_BLOCK_TETS: usize = 128;
/// Bits per axis of the Morton code.
const MORTON_BITS: u32 = 21;

impl TetColoring {
    /// Packs the tets: one sequential block in index order, or (when `parallel`) blocks of
    /// consecutive tets coloured greedily, in index order or, where that colours badly, in the
    /// Morton order of the tets' centroids at rest positions `vertex_x`.
    pub fn new(vertex_x: &[Vec3], tet_vertices: &[[u32; 4]], tet_rest: &[TetRest], tet_material: &[u32], parallel: bool) -> Self {
        let k = tet_vertices.len();
        let pack = |t: usize| ForceTet { vertices: tet_vertices[t], material: tet_material[t], tet: t as u32, rest: tet_rest[t] };
        let sequential = || TetColoring { tets: (0..k).map(pack).collect(), block_start: vec![0, k], color_start: vec![0, 1] };
        if !parallel {
            return sequential();
        }
        // Blocks of consecutive tets: meshes from grids number neighbouring tets closely, and
        // visiting in index order streams the vertex arrays (measured faster than a Morton order
        // of the centroids on the box benchmarks), so index order is tried first.
        let well_coloured = |c: &TetColoring| c.block_start.len() > MIN_BLOCKS_PER_COLOR * c.color_count();
        let index_order: Vec<usize> = (0..k).collect();
        if let Some(c) = Self::colour(vertex_x.len(), tet_vertices, &index_order, BLOCK_TETS, &pack).filter(well_coloured) {
            return c;
        }
        let morton = morton_order(vertex_x, tet_vertices);
        Self::colour(vertex_x.len(), tet_vertices, &morton, MORTON_BLOCK_TETS, &pack).unwrap_or_else(sequential)
    }

    /// Blocks of `block_tets` consecutive tets of `order`, coloured greedily; None with more
    /// than `MAX_COLORS` colours.
    fn colour(
        vertex_count: usize,
        tet_vertices: &[[u32; 4]],
        order: &[usize],
        block_tets: usize,
        pack: &impl Fn(usize) -> ForceTet,
    ) -> Option<Self> {
        let k = order.len();
        let block = |b: usize| order[b * block_tets..((b + 1) * block_tets).min(k)].iter().copied();
        // Colour blocks greedily: bit c of vertex_used[v] says a block of colour c touches v.
        let block_count = k.div_ceil(block_tets);
        let mut vertex_used = vec![0u128; vertex_count];
        let mut block_color = Vec::with_capacity(block_count);
        for b in 0..block_count {
            let used = block(b).flat_map(|t| tet_vertices[t]).fold(0u128, |acc, v| acc | vertex_used[v as usize]);
            let color = (!used).trailing_zeros() as usize;
            if color >= MAX_COLORS {
                return None;
            }
            for v in block(b).flat_map(|t| tet_vertices[t]) {
                vertex_used[v as usize] |= 1 << color;
            }
            block_color.push(color);
        }
        let color_count = block_color.iter().max().map_or(1, |c| c + 1);
        let mut tets = Vec::with_capacity(k);
        let mut block_start = vec![0];
        let mut color_start = vec![0];
        for c in 0..color_count {
            for (b, &color) in block_color.iter().enumerate() {
                if color == c {
                    tets.extend(block(b).map(pack));
                    block_start.push(tets.len());
                }
            }
            color_start.push(block_start.len() - 1);
        }
        Some(TetColoring { tets, block_start, color_start })
    }

    /// Number of colours (1 when sequential).
    pub fn color_count(&self) -> usize {
        self.color_start.len() - 1
    }

    /// The tets of block `b`.
    pub fn block(&self, b: usize) -> &[ForceTet] {
        &self.tets[self.block_start[b]..self.block_start[b + 1]]
    }
}

/// The tets sorted by the Morton code of their centroids in the mesh's bounding box.
fn morton_order(vertex_x: &[Vec3], tet_vertices: &[[u32; 4]]) -> Vec<usize> {
    let (lo, hi) =
        vertex_x.iter().fold((Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    let scale = ((1u64 << MORTON_BITS) - 1) as f64;
    let cell = |x: f64, lo: f64, hi: f64| (((x - lo) / (hi - lo).max(f64::MIN_POSITIVE)).clamp(0.0, 1.0) * scale) as u64;
    // Spreads the low 21 bits of v to every third bit.
    let spread = |mut v: u64| {
        v &= 0x1f_ffff;
        v = (v | v << 32) & 0x1f00000000ffff;
        v = (v | v << 16) & 0x1f0000ff0000ff;
        v = (v | v << 8) & 0x100f00f00f00f00f;
        v = (v | v << 4) & 0x10c30c30c30c30c3;
        (v | v << 2) & 0x1249249249249249
    };
    let code = |t: &[u32; 4]| {
        let c = t.iter().map(|&i| vertex_x[i as usize]).sum::<Vec3>() / 4.0;
        spread(cell(c.x, lo.x, hi.x)) | spread(cell(c.y, lo.y, hi.y)) << 1 | spread(cell(c.z, lo.z, hi.z)) << 2
    };
    let mut order: Vec<(u64, usize)> = tet_vertices.iter().enumerate().map(|(t, v)| (code(v), t)).collect();
    order.sort_unstable();
    order.into_iter().map(|(_, t)| t).collect()
}

/// Whether a colouring is valid: no two blocks of a colour share a vertex (used by the tests).
pub fn coloring_is_valid(coloring: &TetColoring, vertex_count: usize) -> bool {
    let mut owner = vec![(usize::MAX, usize::MAX); vertex_count];
    for c in 0..coloring.color_count() {
        for b in coloring.color_start[c]..coloring.color_start[c + 1] {
            for t in coloring.block(b) {
                for &v in &t.vertices {
                    let (color, block) = owner[v as usize];
                    if color == c && block != b {
                        return false;
                    }
                    owner[v as usize] = (c, b);
                }
            }
        }
    }
    true
}

/// Materials are looked up per tet through `ForceTet::material`.
pub(crate) fn material_of<'a>(materials: &'a [Material], t: &ForceTet) -> &'a Material {
    &materials[t.material as usize]
}
