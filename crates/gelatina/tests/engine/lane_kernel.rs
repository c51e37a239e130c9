//! The force loop's SIMD lane kernel (forces, dissipated power, inversion check, energy) against
//! the per-tet reference kernel: every material,
//! with and without viscosity, sequential and coloured models, packets cut short and packets
//! of mixed materials.

use gelatina::force::{elastic_energy_with, tet_forces_with, ForceKernel, LoopSummary, MIXED_MATERIALS, PACKET_TETS, PARALLEL_MIN_TETS};
use gelatina::material::Hyperelastic;
use gelatina::mesh::{box_grid, BoxParams};
use gelatina::{Material, Model, ModelBuilder, Vec3};

/// What the two kernels may differ by, relative to the size of the terms a vertex force sums.
/// Each kernel computes a corner force through about a hundred dependent operations, each
/// rounded to within ε of its result; the deformations below keep the singular values within
/// [0.8, 1.25], where no formula amplifies a relative error by more than ten. So each kernel is
/// within about 10³ ε of the exact force, and the two within 2·10³ ε ≈ 4096 ε of each other.
const KERNEL_ROUNDING: f64 = 4096.0 * f64::EPSILON;

fn materials() -> Vec<Material> {
    let lame = ["stable-neo-hookean", "neo-hookean", "st-venant-kirchhoff", "fixed-corotated"];
    let mut all = vec![Material::liesenfeld_stolfi_from_young(1e5, 0.3, 1000.0).unwrap()];
    all.extend(lame.iter().map(|name| Material::from_young(name, 2e5, 0.4, 1000.0).unwrap()));
    all
}

fn model(bodies: &[(BoxParams, Material)]) -> Model {
    let mut b = ModelBuilder::new([0.0; 3]);
    for (i, (params, material)) in bodies.iter().enumerate() {
        let mut mesh = box_grid(params).unwrap();
        mesh.vertex_x.iter_mut().for_each(|p| p.x += 3.0 * i as f64);
        b.add_body(&format!("box{i}"), mesh, *material).unwrap();
    }
    b.finalize().unwrap()
}

/// A smooth deformation with singular values within [0.8, 1.25], and a velocity field that is
/// not rigid.
fn deformed(model: &Model) -> (Vec<Vec3>, Vec<Vec3>) {
    let x = model
        .mesh
        .vertex_rest_x
        .iter()
        .map(|p| Vec3::new(1.1 * p.x + 0.05 * p.y, 0.95 * p.y + 0.04 * (3.0 * p.z).sin(), 0.9 * p.z + 0.03 * p.x))
        .collect();
    let v = model.mesh.vertex_rest_x.iter().map(|p| Vec3::new(0.3 * p.y, -0.2 * p.z * p.x, 0.5 * p.x.sin())).collect();
    (x, v)
}

fn forces(model: &Model, kernel: ForceKernel, x: &[Vec3], v: &[Vec3]) -> (Vec<Vec3>, LoopSummary) {
    let mut f = vec![Vec3::zeros(); model.vertex_count()];
    let summary = tet_forces_with(&model.elastic, kernel, x, v, &mut f);
    (f, summary)
}

/// Per vertex, the sum over its tets of the size of the terms of its corner force:
/// V0 (|P| + |S| |C⁻ᵀ| det C) |B| (Frobenius norms).
fn term_sizes(model: &Model, x: &[Vec3], v: &[Vec3]) -> Vec<f64> {
    let mut size = vec![0.0; model.vertex_count()];
    for t in &model.elastic.coloring.tets {
        let m = &model.elastic.materials[t.material as usize];
        let [a, b, c, d] = t.vertices.map(|i| i as usize);
        let edges = |p: &[Vec3]| gelatina::Mat3::from_columns(&[p[b] - p[a], p[c] - p[a], p[d] - p[a]]) * t.rest.inverse_edges;
        let cm = edges(x);
        let det = cm.determinant();
        let inv_t = cm.try_inverse().unwrap().transpose();
        let l = edges(v) * inv_t.transpose();
        let visc = gelatina::force::viscous_stress(&l, m.shear_viscosity, m.bulk_viscosity).stress.norm();
        let term = t.rest.volume * (m.elastic.stress(&cm).norm() + visc * inv_t.norm() * det) * t.rest.inverse_edges.norm();
        t.vertices.iter().for_each(|&i| size[i as usize] += term);
    }
    size
}

/// The size of the terms the total energy sums: per tet V0 (K + μ)(1 + |C|²)²(1 + det C⁻²), a
/// bound on each term of every model's ψ (quartic in C for the paper's model and St.
/// Venant–Kirchhoff, the volume barrier's 1/det², logarithms smaller than these).
fn energy_term_size(model: &Model, x: &[Vec3]) -> f64 {
    let mut size = 0.0;
    for t in &model.elastic.coloring.tets {
        let moduli = model.elastic.materials[t.material as usize].elastic.moduli();
        let [a, b, c, d] = t.vertices.map(|i| i as usize);
        let cm = gelatina::Mat3::from_columns(&[x[b] - x[a], x[c] - x[a], x[d] - x[a]]) * t.rest.inverse_edges;
        size += t.rest.volume * (moduli.bulk + moduli.shear) * (1.0 + cm.norm_squared()).powi(2) * (1.0 + cm.determinant().powi(-2));
    }
    size
}

fn assert_kernels_agree(model: &Model, x: &[Vec3], v: &[Vec3]) {
    let energy = [ForceKernel::PerTet, ForceKernel::portable(), ForceKernel::native()].map(|k| elastic_energy_with(&model.elastic, k, x));
    assert_eq!(energy[1].to_bits(), energy[2].to_bits(), "portable and native energies differ");
    assert!(
        (energy[0] - energy[1]).abs() <= KERNEL_ROUNDING * energy_term_size(model, x),
        "energy per tet {}, lanes {}",
        energy[0],
        energy[1]
    );
    let (reference, ref_summary) = forces(model, ForceKernel::PerTet, x, v);
    let (portable, portable_summary) = forces(model, ForceKernel::portable(), x, v);
    let (native, native_summary) = forces(model, ForceKernel::native(), x, v);
    // The lanes do the same IEEE operations on every instruction set: the same bits.
    assert_eq!(portable, native, "portable and {}-lane kernels differ", ForceKernel::native().lanes());
    assert_eq!(portable_summary, native_summary);
    let size = term_sizes(model, x, v);
    for (i, (r, p)) in reference.iter().zip(&portable).enumerate() {
        assert!((r - p).amax() <= KERNEL_ROUNDING * size[i], "vertex {i}: per tet {r:?}, lanes {p:?}, terms {}", size[i]);
    }
    assert_eq!(ref_summary.inverted_tet, portable_summary.inverted_tet);
    let power_size: f64 = size.iter().zip(v).map(|(s, vi)| s * vi.norm()).sum();
    assert!((ref_summary.dissipated_power - portable_summary.dissipated_power).abs() <= KERNEL_ROUNDING * power_size);
}

#[test]
fn lanes_equal_the_per_tet_kernel_for_every_material_with_and_without_viscosity() {
    // 2×3×1 cells of 6 tets: 36 tets, so the last packet holds 4 of 8.
    let small = BoxParams { size: [0.4, 0.6, 0.2], cells: [2, 3, 1], ..Default::default() };
    let coloured = BoxParams { size: [2.0, 1.0, 1.0], cells: [16, 8, 8], ..Default::default() };
    for material in materials() {
        for viscous in [material, material.with_viscosity(3.0, 2.0).unwrap()] {
            for params in [small, coloured] {
                let m = model(&[(params, viscous)]);
                assert_eq!(m.tet_count() >= PARALLEL_MIN_TETS, params.cells == coloured.cells);
                let (x, v) = deformed(&m);
                assert_kernels_agree(&m, &x, &v);
            }
        }
    }
}

#[test]
fn packets_of_mixed_materials_and_inverted_tets_agree() {
    // 36 + 12 tets: one packet holds the second body's first tets with the first body's last.
    let a = BoxParams { size: [0.4, 0.6, 0.2], cells: [2, 3, 1], ..Default::default() };
    let b = BoxParams { size: [0.4, 0.2, 0.2], cells: [2, 1, 1], ..Default::default() };
    let m = model(&[(a, materials()[0]), (b, materials()[1].with_viscosity(1.0, 0.5).unwrap())]);
    assert!(m.elastic.packets.packets.iter().any(|p| p.material == MIXED_MATERIALS));
    assert_eq!(m.elastic.packets.packets.iter().map(|p| p.len as usize).sum::<usize>(), m.tet_count());
    assert!(m.elastic.packets.packets.iter().all(|p| p.len as usize <= PACKET_TETS));
    let (x, v) = deformed(&m);
    assert_kernels_agree(&m, &x, &v);

    // Flatten the tets of one corner of the first body through zero volume: its material
    // (the paper's, with a barrier) forbids that, and both kernels name the same first tet.
    let mut flat = x.clone();
    flat.iter_mut().filter(|p| p.x < 0.1 && p.y < 0.1).for_each(|p| p.z = -p.z);
    let (_, reference) = forces(&m, ForceKernel::PerTet, &flat, &v);
    let (_, lanes) = forces(&m, ForceKernel::native(), &flat, &v);
    assert!(reference.inverted_tet.is_some());
    assert_eq!(reference.inverted_tet, lanes.inverted_tet);
}

/// Newton's matrix assembled in lanes (`force::tet_blocks_lanes`) against the per-tet assembly,
/// through whole implicit runs: the model's kernel decides which assembly Newton's matrix gets
/// (energies and forces stay per tet on this path), so the two runs see the same potential and
/// differ only in the matrix's rounding, which changes Newton's iterates but not what they
/// converge to. Each Newton solve stops within `NEWTON_TOLERANCE` of the step's error tolerance
/// (in the error test's RMS norm), so after N steps the runs lie within 2 N of those of each
/// other: the bound below, for every material, viscous, on a coloured (threaded) box.
#[test]
fn implicit_runs_assembled_in_lanes_follow_the_per_tet_assembly() {
    use gelatina::integrator::NEWTON_TOLERANCE;
    use gelatina::{IntegratorKind, Simulator, Tolerances};
    use std::sync::Arc;
    let params = BoxParams { size: [1.0, 0.4, 0.5], cells: [16, 6, 8], ..Default::default() };
    let (t_end, dt, rtol, atol) = (0.025, 1.0 / 400.0, 1e-6, 1e-9);
    for material in materials() {
        let build = || {
            let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
            let body = b.add_body("box", box_grid(&params).unwrap(), material.with_viscosity(20.0, 10.0).unwrap()).unwrap();
            b.pin(body, &[0, 1, 2, 3]).unwrap();
            b.finalize().unwrap()
        };
        let (lanes, mut per_tet) = (build(), build());
        assert!(lanes.tet_count() >= PARALLEL_MIN_TETS, "the box should take the coloured loop");
        per_tet.elastic.kernel = ForceKernel::PerTet;
        let run = |model: Model| {
            let tol = Tolerances { rtol, atol, fixed_step: Some(dt), ..Default::default() };
            let mut sim = Simulator::new(Arc::new(model), IntegratorKind::TrBdf2, tol).unwrap();
            sim.set_stop_time(t_end);
            sim.advance_to(t_end).unwrap();
            sim.frame_positions().to_vec()
        };
        let rest = lanes.mesh.vertex_rest_x.clone();
        let (a, b) = (run(lanes), run(per_tet));
        let n = a.len() as f64 * 3.0;
        let rms = |d: &dyn Fn(usize) -> f64| ((0..a.len()).map(d).sum::<f64>() / n).sqrt();
        // The error test's weights: atol + rtol |x| per component.
        let scaled = rms(&|i| (0..3).map(|k| ((a[i][k] - b[i][k]) / (atol + rtol * a[i][k].abs())).powi(2)).sum());
        let motion = rms(&|i| (a[i] - rest[i]).norm_squared()).sqrt();
        let steps = (t_end / dt).round();
        println!("{}: difference {scaled:e} error tolerances (motion {motion:e} m)", material.elastic.name());
        assert!(motion > 1e-4, "the box should move");
        assert!(scaled <= 2.0 * steps * NEWTON_TOLERANCE, "{}: {scaled:e} error tolerances apart", material.elastic.name());
        if matches!(material.elastic, gelatina::material::ElasticModel::FixedCorotated(_)) {
            // No lane form: both runs assemble per tet, to the same bits.
            assert_eq!(scaled, 0.0);
        }
    }
}
