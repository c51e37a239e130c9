//! The assembled elastic and viscous forces of a whole model against finite differences.

use crate::common;

use gelatina::force::{coloring_is_valid, elastic_energy, tet_forces, PARALLEL_MIN_TETS};
use gelatina::mesh::{torus, TorusParams};
use gelatina::{Material, ModelBuilder, Vec3};

fn vertex_forces(model: &gelatina::Model, x: &[Vec3], v: &[Vec3]) -> (Vec<Vec3>, f64) {
    let mut f = vec![Vec3::zeros(); model.vertex_count()];
    let summary = tet_forces(&model.elastic, x, v, &mut f);
    (f, summary.dissipated_power)
}

/// A smooth, large deformation: twist and stretch.
fn twisted(rest: &[Vec3]) -> Vec<Vec3> {
    rest.iter()
        .map(|p| {
            let a = 0.3 * p.z;
            Vec3::new(p.x * a.cos() - p.y * a.sin(), 1.2 * (p.x * a.sin() + p.y * a.cos()), 0.9 * p.z + 0.1 * p.x * p.x)
        })
        .collect()
}

fn check_against_energy_gradient(model: &gelatina::Model, x: &[Vec3], stride: usize) {
    let v = vec![Vec3::zeros(); model.vertex_count()];
    let (f, _) = vertex_forces(model, x, &v);
    let h = 1e-6;
    let scale = f.iter().map(|fi| fi.norm()).fold(0.0, f64::max);
    for i in (0..model.vertex_count()).step_by(stride) {
        for d in 0..3 {
            let mut xp = x.to_vec();
            let mut xm = x.to_vec();
            xp[i][d] += h;
            xm[i][d] -= h;
            let fd = -(elastic_energy(&model.elastic, &xp) - elastic_energy(&model.elastic, &xm)) / (2.0 * h);
            assert!((f[i][d] - fd).abs() < 1e-6 * scale, "vertex {i} axis {d}: {} vs {fd}", f[i][d]);
        }
    }
}

#[test]
fn coloured_parallel_forces_are_minus_the_energy_gradient() {
    let mesh =
        gelatina::mesh::box_grid(&gelatina::mesh::BoxParams { size: [2.0, 1.0, 1.0], cells: [16, 8, 8], ..Default::default() }).unwrap();
    let mut b = ModelBuilder::new([0.0; 3]);
    b.add_body("box", mesh, common::torus_material()).unwrap();
    let model = b.finalize().unwrap();
    assert!(model.tet_count() >= PARALLEL_MIN_TETS);
    assert!(model.elastic.coloring.color_count() > 1 && coloring_is_valid(&model.elastic.coloring, model.vertex_count()));
    assert_eq!(model.elastic.coloring.tets.len(), model.tet_count());
    check_against_energy_gradient(&model, &twisted(&model.mesh.vertex_rest_x), 37);
}

#[test]
fn elastic_forces_are_minus_the_energy_gradient() {
    for material in [
        Material::liesenfeld_stolfi_from_young(1e5, 0.3, 1000.0).unwrap(),
        Material::stable_neo_hookean_from_young(1e5, 0.45, 1000.0).unwrap(),
    ] {
        let mut b = ModelBuilder::new([0.0; 3]);
        b.add_body("torus", torus(&TorusParams::default()).unwrap(), material).unwrap();
        let model = b.finalize().unwrap();
        check_against_energy_gradient(&model, &twisted(&model.mesh.vertex_rest_x), 7);
    }
}

#[test]
fn viscous_power_equals_minus_force_dot_velocity_and_rigid_motion_is_free() {
    let material = common::torus_material().with_viscosity(3.0, 2.0).unwrap();
    let mut b = ModelBuilder::new([0.0; 3]);
    b.add_body("box", common::small_box(), material).unwrap();
    let model = b.finalize().unwrap();
    let x: Vec<Vec3> = model.mesh.vertex_rest_x.iter().map(|p| Vec3::new(1.1 * p.x, p.y + 0.05 * p.x, 0.95 * p.z)).collect();
    // Rigid motion: translation plus rotation. Viscosity must give no force and no power.
    let w = Vec3::new(0.2, -0.7, 1.3);
    let rigid: Vec<Vec3> = x.iter().map(|p| Vec3::new(0.5, 0.0, -1.0) + w.cross(p)).collect();
    let (f_rigid, p_rigid) = vertex_forces(&model, &x, &rigid);
    let (f_static, _) = vertex_forces(&model, &x, &vec![Vec3::zeros(); model.vertex_count()]);
    let fscale = f_static.iter().map(|f| f.norm()).fold(0.0, f64::max);
    assert!(p_rigid.abs() < 1e-12, "rigid motion dissipates {p_rigid} W");
    for (a, b) in f_rigid.iter().zip(&f_static) {
        assert!((a - b).norm() < 1e-10 * fscale);
    }
    // Deforming motion: P = −Σ f_visc · v > 0.
    let v: Vec<Vec3> = x.iter().map(|p| Vec3::new(0.3 * p.x, -0.2 * p.y * p.x, 0.1 * p.z)).collect();
    let (f, power) = vertex_forces(&model, &x, &v);
    let work: f64 = f.iter().zip(&f_static).zip(&v).map(|((fa, fs), vi)| (fa - fs).dot(vi)).sum();
    assert!(power > 0.0);
    assert!((power + work).abs() < 1e-10 * power, "{power} vs {}", -work);
}
