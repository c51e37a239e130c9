//! The consistent mass matrix: sums, kinetic energy, and the factorized solve.

use crate::common;

use gelatina::dynamics::DynamicsWorkspace;
use gelatina::mass::{MassKind, MassSolveMethod};
use gelatina::mesh::{torus, TorusParams};
use gelatina::{ModelBuilder, Vec3};

#[test]
fn entries_sum_to_total_mass_and_kinetic_energy_matches_per_tet_formula() {
    let material = common::torus_material();
    let mesh = torus(&TorusParams::default()).unwrap();
    let volume = mesh.volume();
    let mut b = ModelBuilder::new([0.0; 3]);
    b.add_body("torus", mesh, material).unwrap();
    let model = b.finalize().unwrap();
    let total: f64 = model.mass.matrix.val.iter().sum();
    assert!((total - 1000.0 * volume).abs() < 1e-12 * total);
    assert!((model.mass.matrix.total() - total).abs() < 1e-12 * total);
    let v: Vec<Vec3> = (0..model.vertex_count()).map(|i| Vec3::new((i as f64).sin(), (2.0 * i as f64).cos(), 0.1 * i as f64)).collect();
    let mut per_tet = 0.0;
    for (t, rest) in model.mesh.tet_vertices.iter().zip(&model.mesh.tet_rest) {
        let m = 1000.0 * rest.volume;
        let vt = t.map(|i| v[i as usize]);
        let mut s: f64 = vt.iter().map(|x| x.norm_squared()).sum();
        for i in 0..4 {
            for j in 0..i {
                s += vt[i].dot(&vt[j]);
            }
        }
        per_tet += m / 20.0 * s;
    }
    assert!((model.mass.matrix.kinetic_energy(&v) - per_tet).abs() < 1e-12 * per_tet);
}

#[test]
fn solve_inverts_the_free_block() {
    for kind in [MassKind::Consistent, MassKind::Lumped] {
        let mut b = ModelBuilder::new([0.0; 3]);
        b.mass_kind(kind);
        let body = b.add_body("torus", torus(&TorusParams::default()).unwrap(), common::torus_material()).unwrap();
        b.pin(body, &[0, 5]).unwrap();
        let model = b.finalize().unwrap();
        let f: Vec<Vec3> = (0..model.vertex_count()).map(|i| Vec3::new(1.0, (i as f64).cos(), -(i as f64) * 0.01)).collect();
        let mut a = vec![Vec3::zeros(); model.vertex_count()];
        let mut ws = DynamicsWorkspace::new(&model);
        model.mass.solver.solve(&f, &mut a, &mut ws.mass);
        let mut ma = vec![Vec3::zeros(); model.vertex_count()];
        model.mass.matrix.mul(&a, &mut ma);
        for i in 0..model.vertex_count() {
            if model.holds.vertex_pinned[i] {
                assert_eq!(a[i], Vec3::zeros());
            } else {
                assert!((ma[i] - f[i]).norm() < 1e-10, "vertex {i}: {} vs {}", ma[i], f[i]);
            }
        }
    }
}

#[test]
fn chebyshev_solve_matches_cholesky_to_its_tolerance() {
    let mesh =
        gelatina::mesh::box_grid(&gelatina::mesh::BoxParams { size: [2.0, 1.0, 1.0], cells: [8, 4, 4], ..Default::default() }).unwrap();
    let mut solutions = Vec::new();
    for method in [MassSolveMethod::Cholesky, MassSolveMethod::Chebyshev] {
        let mut b = ModelBuilder::new([0.0; 3]);
        b.mass_solve(method);
        let body = b.add_body("box", mesh.clone(), common::torus_material()).unwrap();
        b.pin(body, &[0, 1, 2]).unwrap();
        let model = b.finalize().unwrap();
        let f: Vec<Vec3> = (0..model.vertex_count()).map(|i| Vec3::new((i as f64).sin(), 1.0, (0.3 * i as f64).cos())).collect();
        let mut a = vec![Vec3::zeros(); model.vertex_count()];
        let mut ws = DynamicsWorkspace::new(&model);
        model.mass.solver.solve(&f, &mut a, &mut ws.mass);
        solutions.push(a);
    }
    let scale = solutions[0].iter().map(|a| a.norm()).fold(0.0, f64::max);
    for (c, k) in solutions[0].iter().zip(&solutions[1]) {
        // The iteration's bound is in the preconditioned energy norm; per component it may be larger by
        // the spread of the lumped masses and κ = 5: allow two decades on top of the tolerance.
        assert!((c - k).norm() <= 5.0 * gelatina::mass::CHEBYSHEV_TOLERANCE * scale * 100.0, "{c} vs {k}");
    }
}

/// The Chebyshev solve stops on its residual test: from the last solution, a right-hand side
/// that changed a little takes fewer iterations than one from nothing, and every solve stays
/// within the tolerance of the exact (Cholesky) one. Its sums go per fixed block of rows, so
/// one and two threads give the same bits.
#[test]
fn chebyshev_stops_early_from_a_close_start_and_does_not_depend_on_threads() {
    let mesh =
        gelatina::mesh::box_grid(&gelatina::mesh::BoxParams { size: [4.0, 1.0, 1.0], cells: [32, 8, 8], ..Default::default() }).unwrap();
    let model = |method| {
        let mut b = ModelBuilder::new([0.0; 3]);
        b.mass_solve(method);
        let body = b.add_body("box", mesh.clone(), common::torus_material()).unwrap();
        b.pin(body, &[0, 1, 2]).unwrap();
        b.finalize().unwrap()
    };
    let (exact, iterative) = (model(MassSolveMethod::Cholesky), model(MassSolveMethod::Chebyshev));
    let n = exact.vertex_count();
    // A force field drifting by 1e-3 of itself per solve.
    let force = |s: usize| -> Vec<Vec3> {
        (0..n)
            .map(|i| Vec3::new((i as f64).sin(), 1.0, (0.3 * i as f64).cos()) * (1.0 + 1e-3 * s as f64 * ((0.7 * i as f64).sin())))
            .collect()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut ws = DynamicsWorkspace::new(&iterative);
            let mut a = vec![Vec3::zeros(); n];
            let mut out = Vec::new();
            for s in 0..6 {
                iterative.mass.solver.solve(&force(s), &mut a, &mut ws.mass);
                out.push((a.clone(), ws.mass.last_iterations));
            }
            out
        })
    };
    let one = run(1);
    assert_eq!(one, run(2), "one and two threads differ");
    let (cold, warm) = (one[0].1, one[1..].iter().map(|s| s.1).max().unwrap());
    assert!(warm < cold, "warm starts take {warm} iterations, a cold one {cold}");
    let mut ws = DynamicsWorkspace::new(&exact);
    for (s, (a, _)) in one.iter().enumerate() {
        let mut reference = vec![Vec3::zeros(); n];
        exact.mass.solver.solve(&force(s), &mut reference, &mut ws.mass);
        let scale = reference.iter().map(|a| a.norm()).fold(0.0, f64::max);
        for (c, k) in reference.iter().zip(a) {
            // As in `chebyshev_solve_matches_cholesky_to_its_tolerance`.
            assert!((c - k).norm() <= 5.0 * gelatina::mass::CHEBYSHEV_TOLERANCE * scale * 100.0, "solve {s}: {c} vs {k}");
        }
    }
}
