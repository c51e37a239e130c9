//! Newton's matrix blocks of every tet of a deformed box, by the per-tet assembly and by the SIMD
//! lanes (`force::tet_blocks_lanes`), alternated in one process: nanoseconds per tet, medians of
//! several passes and their ratio, per material (`cargo run --release --example tet_blocks`).
//! The deformation leaves most tets' ∂P/∂C indefinite, as in the implicit examples, so the
//! projection onto the semi-definite matrices is in the figures.

use std::time::Instant;

use gelatina::force::{corner_blocks, tet_blocks_lanes, ForceTet, LaneBlocks};
use gelatina::material::{ElasticModel, Hyperelastic};
use gelatina::mesh::{box_grid, BoxParams};
use gelatina::{Mat3, Material, ModelBuilder, Vec3};
use pulp::{Simd, WithSimd};

/// Passes over the tets per timing, and timings per kernel.
const PASSES: usize = 10;
const REPEATS: usize = 7;

/// One pass of the lanes over all tets; returns a checksum so that nothing is optimized away.
struct LanePass<'a> {
    model: &'a ElasticModel,
    tets: &'a [ForceTet],
    x: &'a [Vec3],
}

impl WithSimd for LanePass<'_> {
    type Output = f64;
    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> f64 {
        let mut out = LaneBlocks::default();
        let mut check = 0.0;
        for chunk in self.tets.chunks(S::F64_LANES) {
            tet_blocks_lanes(simd, self.model, chunk, self.x, None, &mut out);
            check += out.block(0, 1, 2)[(0, 1)];
        }
        check
    }
}

fn per_tet_pass(material: &Material, tets: &[ForceTet], x: &[Vec3]) -> f64 {
    let mut check = 0.0;
    for t in tets {
        let c = Mat3::from_columns(&[1, 2, 3].map(|a| x[t.vertices[a] as usize] - x[t.vertices[0] as usize])) * t.rest.inverse_edges;
        let blocks = corner_blocks(&t.rest, &(material.elastic.projected_stress_derivative(&c) * t.rest.volume));
        check += blocks[1][2][(0, 1)];
    }
    check
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let arch = pulp::Arch::new();
    println!("lanes: {} tets at once", gelatina::force::ForceKernel::native().lanes());
    for name in ["liesenfeld-stolfi", "stable-neo-hookean", "neo-hookean", "st-venant-kirchhoff"] {
        let material = if name == "liesenfeld-stolfi" {
            Material::liesenfeld_stolfi_from_young(2e5, 0.4, 1100.0)
        } else {
            Material::from_young(name, 2e5, 0.4, 1100.0)
        }
        .expect("valid material");
        let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
        let mesh = box_grid(&BoxParams { size: [1.0, 0.4, 0.5], cells: [16, 6, 8], ..Default::default() }).expect("valid box");
        b.add_body("box", mesh, material).expect("one body");
        let model = b.finalize().expect("the model builds");
        let tets = &model.elastic.coloring.tets;
        // Stretched along x, squeezed along y, sheared and bent: every tet strained by a few percent.
        let x: Vec<Vec3> = model
            .mesh
            .vertex_rest_x
            .iter()
            .map(|p| Vec3::new(1.01 * p.x + 0.05 * p.z, 0.9 * p.y, 0.99 * p.z + 0.02 * (5.0 * p.x).sin()))
            .collect();
        let mut projected = 0;
        for t in tets {
            let c = Mat3::from_columns(&[1, 2, 3].map(|a| x[t.vertices[a] as usize] - x[t.vertices[0] as usize])) * t.rest.inverse_edges;
            let mut h = material.elastic.stress_derivative(&c);
            projected += usize::from(gelatina::material::project_psd_isotropic(&mut h, &c));
        }
        let (mut per_tet, mut lanes) = (Vec::new(), Vec::new());
        let mut check = 0.0;
        let per_tet_ns = |seconds: f64| seconds / (PASSES * tets.len()) as f64 * 1e9;
        for _ in 0..REPEATS {
            let start = Instant::now();
            for _ in 0..PASSES {
                check += per_tet_pass(&material, tets, &x);
            }
            per_tet.push(per_tet_ns(start.elapsed().as_secs_f64()));
            let start = Instant::now();
            for _ in 0..PASSES {
                check += arch.dispatch(LanePass { model: &material.elastic, tets, x: &x });
            }
            lanes.push(per_tet_ns(start.elapsed().as_secs_f64()));
        }
        let (per_tet, lanes) = (median(per_tet), median(lanes));
        println!(
            "{name}: {} tets, {projected} projected; median of {REPEATS}: per-tet {per_tet:.0} ns/tet, lanes {lanes:.0} ns/tet, \
             ratio {:.2} (checksum {check:.3e})",
            tets.len(),
            lanes / per_tet
        );
    }
}
