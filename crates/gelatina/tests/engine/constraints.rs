//! Constraints and external forces (docs/physics.md §6–7): pin reactions at rest, a jointed chain, a
//! prescribed path, linear drag's terminal speed and a distance constraint on a tumbling body.
//!
//! Bounds: an adaptive step keeps each local error below `atol + rtol |y|`; Baumgarte
//! stabilization pulls constraint drift back within 1/ω instead of letting it accumulate, so the
//! drift stays at the size of a few local errors: below `DRIFT_PER_RTOL · rtol · L` for bodies of
//! size L. The audit closes like the unconstrained one (conservation.rs).

use std::sync::Arc;

use gelatina::constraint::{Constraint, ConstraintKind, Interpolation, Keyframes, Motion};
use gelatina::force::Drag;
use gelatina::mesh::{box_grid, BoxParams, TetsPerCube};
use gelatina::{BodyId, IntegratorKind, Material, Model, ModelBuilder, Simulator, TetMesh, Tolerances, Vec3, VertexId};

/// Drift bound in units of rtol · body size (see the module comment).
const DRIFT_PER_RTOL: f64 = 10.0;
/// The audit closes within this many rtol of the energy that moves (as in conservation.rs).
const AUDIT_PER_RTOL: f64 = 100.0;

fn bar(length: f64, offset: Vec3) -> TetMesh {
    let mut m = box_grid(&BoxParams { size: [length, 0.1, 0.1], cells: [3, 1, 1], tets_per_cube: TetsPerCube::Six }).unwrap();
    m.vertex_x.iter_mut().for_each(|p| *p += offset);
    m
}

fn nearest(m: &TetMesh, p: Vec3) -> usize {
    (0..m.vertex_count()).min_by(|&a, &b| (m.vertex_x[a] - p).norm().total_cmp(&(m.vertex_x[b] - p).norm())).unwrap()
}

fn material(viscosity: f64) -> Material {
    Material::liesenfeld_stolfi_from_young(1e5, 0.3, 1000.0).unwrap().with_viscosity(viscosity, 0.0).unwrap()
}

fn run(model: &Arc<Model>, tol: Tolerances, frames: &[f64], mut each: impl FnMut(&mut Simulator)) -> Simulator {
    let mut sim = Simulator::new(model.clone(), IntegratorKind::Rkf45, tol).unwrap();
    sim.set_stop_time(*frames.last().unwrap());
    for &t in frames {
        sim.advance_to(t).unwrap();
        each(&mut sim);
    }
    sim
}

fn frames(duration: f64, fps: f64) -> Vec<f64> {
    (0..=(duration * fps).round() as usize).map(|k| k as f64 / fps).collect()
}

#[test]
fn a_body_hanging_from_pins_comes_to_rest_and_the_reactions_carry_its_weight() {
    let mesh = bar(0.3, Vec3::zeros());
    let pins: Vec<usize> = (0..mesh.vertex_count()).filter(|&i| mesh.vertex_x[i].x < -0.149).collect();
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let body = b.add_body("bar", mesh, material(3000.0)).unwrap();
    b.pin(body, &pins).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let sim = &mut run(&model, Tolerances { rtol: 1e-6, ..Default::default() }, &[0.0, 2.0], |_| {});
    let speed = sim.frame_velocities().iter().map(|v| v.norm()).fold(0.0, f64::max);
    let reactions = sim.frame_reactions().unwrap();
    let total: Vec3 = reactions.iter().sum();
    let weight = model.mass.matrix.total() * 9.81;
    // At rest the reactions balance gravity: their sum is the weight, upwards (to the viscous
    // decay left after 2 s: the speed is also checked).
    assert!(speed < 1e-4, "still moving at {speed} m/s");
    assert!((total - Vec3::new(0.0, 0.0, weight)).norm() < 1e-4 * weight, "reactions {total:?}, weight {weight}");
}

#[test]
fn a_chain_of_three_jointed_bars_swings_with_bounded_drift_and_a_closed_audit() {
    let (l, rtol) = (0.3, 1e-6);
    let meshes: Vec<TetMesh> = (0..3).map(|k| bar(l, Vec3::new(l * (k as f64 + 0.5), 0.0, 0.0))).collect();
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let bodies: Vec<BodyId> =
        meshes.iter().enumerate().map(|(k, m)| b.add_body(&format!("link{k}"), m.clone(), material(0.0)).unwrap()).collect();
    b.pin(bodies[0], &[nearest(&meshes[0], Vec3::new(0.0, 0.05, 0.05))]).unwrap();
    for k in 0..2 {
        let p = Vec3::new(l * (k as f64 + 1.0), 0.05, 0.05);
        let a = b.global_vertex(bodies[k], nearest(&meshes[k], p)).unwrap();
        let c = b.global_vertex(bodies[k + 1], nearest(&meshes[k + 1], p)).unwrap();
        b.add_joint(&format!("joint {k}"), a, c, 0.0).unwrap();
    }
    let model = Arc::new(b.finalize().unwrap());
    let (mut max_drift, mut lowest) = (0.0f64, 0.0f64);
    let mut audits = Vec::new();
    let tip = model.bodies[2].vertex_start + nearest(&meshes[2], Vec3::new(3.0 * l, 0.0, 0.0));
    run(&model, Tolerances { rtol, ..Default::default() }, &frames(3.0, 30.0), |sim| {
        let c = sim.frame_constraints().unwrap();
        max_drift = c.drift.iter().fold(max_drift, |m, &d| m.max(d));
        lowest = lowest.min(sim.frame_positions()[tip].z);
        audits.push(sim.audit());
    });
    let bound = DRIFT_PER_RTOL * rtol * l;
    assert!(max_drift < bound, "joint drift {max_drift:e} m over bound {bound:e} m");
    // It swings: the free tip falls most of the chain's length.
    assert!(lowest < -1.5 * l, "the tip only reached z = {lowest}");
    let scale = audits.iter().map(|a| a.kinetic + a.elastic + (a.gravitational - audits[0].gravitational).abs()).fold(0.0, f64::max);
    let drift = audits.iter().map(|a| (a.total - audits[0].total).abs()).fold(0.0, f64::max);
    assert!(drift < AUDIT_PER_RTOL * rtol * scale, "audit drift {drift:e} J of {scale:e} J");
}

#[test]
fn prescribed_vertices_follow_their_path_and_the_audit_counts_the_work() {
    let mesh = bar(0.3, Vec3::zeros());
    let base: Vec<usize> = (0..mesh.vertex_count()).filter(|&i| mesh.vertex_x[i].x < -0.149).collect();
    let keys: Vec<(f64, Vec3)> =
        (0..=8).map(|k| (0.1 * k as f64, Vec3::new(0.0, 0.0, if k % 2 == 1 { 0.02 } else { -0.02 } * (k > 0) as i32 as f64))).collect();
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let body = b.add_body("jelly", mesh.clone(), material(5.0)).unwrap();
    let global: Vec<VertexId> = base.iter().map(|&i| b.global_vertex(body, i).unwrap()).collect();
    for interpolation in [Interpolation::Smooth, Interpolation::Linear] {
        let path = Keyframes::new(&keys, interpolation, "shake").unwrap();
        let mut bi = b.clone();
        bi.prescribe(&global, Motion::Displacement(path.clone())).unwrap();
        let model = Arc::new(bi.finalize().unwrap());
        let rtol = 1e-6;
        let mut audits = Vec::new();
        run(&model, Tolerances { rtol, ..Default::default() }, &frames(1.0, 60.0), |sim| {
            let t = sim.frame_time();
            for i in global.iter().map(|v| v.index()) {
                // Exactly on the path (bit for bit: x = rest + d(t) is what is stored).
                assert_eq!(sim.frame_positions()[i], model.mesh.vertex_rest_x[i] + path.at(t, t - 1e-12).value, "t = {t}");
            }
            audits.push(sim.audit());
        });
        let last = audits.last().unwrap();
        assert!(last.prescribed_work.abs() > 1e-4, "{interpolation:?}: the shaking did no work ({:e} J)", last.prescribed_work);
        let scale = audits.iter().map(|a| a.kinetic + a.elastic + a.dissipated + a.prescribed_work.abs()).fold(0.0, f64::max);
        let drift = audits.iter().map(|a| (a.total - audits[0].total).abs()).fold(0.0, f64::max);
        assert!(drift < AUDIT_PER_RTOL * rtol * scale, "{interpolation:?}: audit drift {drift:e} J of {scale:e} J");
    }
}

#[test]
fn linear_drag_gives_the_terminal_speed_g_over_c() {
    let c = 4.0;
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    b.add_body("box", bar(0.3, Vec3::zeros()), material(1.0)).unwrap();
    b.drag(Drag { linear: c, ..Default::default() }).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    // After 12 time constants 1/c the approach e^(−ct) is below 1e-5.
    let sim = run(&model, Tolerances { rtol: 1e-8, atol: 1e-10, ..Default::default() }, &[0.0, 12.0 / c], |_| {});
    let mean = model.linear_momentum(sim.frame_velocities()) / model.mass.matrix.total();
    let terminal = 9.81 / c;
    assert!((mean.z + terminal).abs() < 2e-5 * terminal, "mean velocity {mean:?}, expected −{terminal}");
    let a = sim.audit();
    assert!((a.total - 0.0).abs() < 1e-5 * a.drag_dissipated, "audit {a:?}");
}

#[test]
fn a_distance_constraint_holds_while_the_body_tumbles() {
    let mesh = bar(0.3, Vec3::zeros());
    let (i, j) = (nearest(&mesh, Vec3::new(-0.15, -0.05, -0.05)), nearest(&mesh, Vec3::new(0.15, 0.05, 0.05)));
    let length = (mesh.vertex_x[i] - mesh.vertex_x[j]).norm();
    let mut b = ModelBuilder::new([0.0; 3]);
    let body = b.add_body("tumbler", mesh, Material::liesenfeld_stolfi_from_young(2e4, 0.3, 1000.0).unwrap()).unwrap();
    b.set_initial_motion(body, [0.0; 3], [3.0, 5.0, -2.0]).unwrap();
    b.add_constraint(Constraint { name: "rod".into(), kind: ConstraintKind::Distance { a: i, b: j, length }, compliance: 0.0 }).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let rtol = 1e-6;
    let mut max_drift = 0.0f64;
    let mut momentum = Vec::new();
    run(&model, Tolerances { rtol, ..Default::default() }, &frames(2.0, 30.0), |sim| {
        max_drift = max_drift.max(sim.frame_constraints().unwrap().drift[0]);
        momentum.push(model.linear_momentum(sim.frame_velocities()));
    });
    assert!(max_drift < DRIFT_PER_RTOL * rtol * length, "distance drift {max_drift:e} m");
    // The constraint's forces are internal: momentum stays (it started at zero).
    assert!(momentum.iter().all(|p| p.norm() < 1e-6), "{momentum:?}");
}

#[test]
fn an_impulse_changes_momentum_by_its_size() {
    let mut b = ModelBuilder::new([0.0; 3]);
    let body = b.add_body("box", bar(0.3, Vec3::zeros()), material(0.0)).unwrap();
    let v = b.global_vertex(body, 0).unwrap();
    b.add_impulse(&[v], Vec3::new(0.0, 0.3, 0.0), 0.25).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let sim = run(&model, Tolerances::default(), &[0.0, 0.25, 0.5], |_| {});
    let p = model.linear_momentum(sim.frame_velocities());
    assert!((p - Vec3::new(0.0, 0.3, 0.0)).norm() < 1e-9, "{p:?}");
    let a = sim.audit();
    assert!((a.external_work - a.kinetic - a.elastic).abs() < AUDIT_PER_RTOL * 1e-6 * a.external_work, "{a:?}");
}

#[test]
fn bad_constraints_are_rejected_with_their_names() {
    let mesh = bar(0.3, Vec3::zeros());
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let body = b.add_body("bar", mesh.clone(), material(0.0)).unwrap();
    let other = b.add_body("far", bar(0.3, Vec3::new(2.0, 0.0, 0.0)), material(0.0)).unwrap();
    assert!(b.global_vertex(body, 999).unwrap_err().to_string().contains("no vertex 999"));
    // Both pinned and prescribed.
    let mut c = b.clone();
    c.pin(body, &[0]).unwrap();
    c.prescribe(&[VertexId(0)], Motion::Displacement(Keyframes::constant(Vec3::zeros()))).unwrap();
    let e = c.finalize().unwrap_err().to_string();
    assert!(e.contains("both pinned and prescribed") && e.contains("'bar'"), "{e}");
    // A joint between vertices that are apart.
    let mut c = b.clone();
    let far = b.global_vertex(other, 0).unwrap();
    c.add_joint("loose", VertexId(0), far, 0.0).unwrap();
    let e = c.finalize().unwrap_err().to_string();
    assert!(e.contains("'loose'") && e.contains("does not hold"), "{e}");
    // The same slide twice: redundant.
    let mut c = b.clone();
    for name in ["slide", "again"] {
        let kind = ConstraintKind::Plane { vertex: 1, point: mesh.vertex_x[1], normal: Vec3::z() };
        c.add_constraint(Constraint { name: name.into(), kind, compliance: 0.0 }).unwrap();
    }
    let e = c.finalize().unwrap_err().to_string();
    assert!(e.contains("'again'") && e.contains("redundant"), "{e}");
}

#[test]
fn a_soft_joint_stretches_by_weight_times_compliance() {
    // A bar hangs from a fully pinned block by one soft joint: at rest the joint carries the
    // bar's weight W, so its gap is W·α (a spring of stiffness 1/α).
    let compliance = 1e-5;
    let block = bar(0.3, Vec3::new(0.0, 0.0, 0.1));
    let hanging = bar(0.3, Vec3::zeros());
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let top = b.add_body("block", block.clone(), material(0.0)).unwrap();
    let all: Vec<usize> = (0..block.vertex_count()).collect();
    b.pin(top, &all).unwrap();
    let body = b.add_body("bar", hanging.clone(), material(3000.0)).unwrap();
    let p = Vec3::new(0.0, 0.0, 0.05);
    let (a, c) = (b.global_vertex(top, nearest(&block, p)).unwrap(), b.global_vertex(body, nearest(&hanging, p)).unwrap());
    b.add_joint("soft", a, c, compliance).unwrap();
    // The bar swings about the joint as a rigid pendulum, which viscosity does not damp; drag does.
    b.drag(Drag { linear: 5.0, ..Default::default() }).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let weight = model.mass.matrix.total() / 2.0 * 9.81;
    let mut sim = run(&model, Tolerances { rtol: 1e-7, ..Default::default() }, &[0.0, 4.0], |_| {});
    let gap = sim.frame_constraints().unwrap().drift[0];
    assert!((gap - weight * compliance).abs() < 1e-3 * weight * compliance, "gap {gap:e}, expected {:e}", weight * compliance);
}
