//! The implicit methods: their orders, error control, conservation, and what they guarantee
//! about inversion and colliders.

use crate::common;

use std::sync::Arc;

use gelatina::collision::ContactMaterial;
use gelatina::{IntegratorKind, ModelBuilder, Simulator, Tolerances, Vec3};

use common::{distance, positions_at, wobbling_box};

#[test]
fn fixed_step_error_falls_at_the_method_order() {
    let model = wobbling_box();
    let t = 0.2;
    let reference = positions_at(&model, IntegratorKind::Dopri5, Tolerances { rtol: 1e-12, atol: 1e-14, ..Default::default() }, t);
    for (kind, order) in [(IntegratorKind::ImplicitEuler, 1.0), (IntegratorKind::Bdf2, 2.0), (IntegratorKind::TrBdf2, 2.0)] {
        let tight = Tolerances { rtol: 1e-10, atol: 1e-12, ..Default::default() };
        let err = |steps: f64| distance(&positions_at(&model, kind, Tolerances { fixed_step: Some(t / steps), ..tight }, t), &reference);
        let (e1, e2) = (err(400.0), err(800.0));
        let observed = (e1 / e2).log2();
        println!("{kind:?}: {e1:e} -> {e2:e}, order {observed}");
        assert!((observed - order).abs() < 0.3, "{kind:?}: observed order {observed} ({e1:e} -> {e2:e})");
    }
}

#[test]
fn adaptive_tr_bdf2_error_is_proportional_to_the_tolerance() {
    let model = wobbling_box();
    let t = 0.5;
    let reference = positions_at(&model, IntegratorKind::Dopri5, Tolerances { rtol: 1e-12, atol: 1e-14, ..Default::default() }, t);
    let scale = distance(&reference, &model.mesh.vertex_rest_x);
    let err = |rtol: f64| {
        distance(&positions_at(&model, IntegratorKind::TrBdf2, Tolerances { rtol, atol: rtol * 1e-3, ..Default::default() }, t), &reference)
    };
    let (e1, e2, e3) = (err(1e-3), err(1e-4), err(1e-5));
    let slope = (e1 / e3).log10() / 2.0;
    println!("TR-BDF2 errors {e1:e} {e2:e} {e3:e} (motion {scale:e}), slope {slope}");
    // Error per step control of a second-order method: global error ∝ tol^(2/3) at worst, ∝ tol
    // at best; and below 10 rtol of the motion's scale.
    assert!(slope > 0.6 && slope < 1.3, "slope {slope}");
    for (e, rtol) in [(e1, 1e-3), (e2, 1e-4), (e3, 1e-5)] {
        assert!(e < 10.0 * rtol * scale, "error {e:e} at rtol {rtol:e} (motion {scale:e})");
    }
}

/// Linear and angular momentum Σ M v, Σ M x × v of a state.
fn momenta(model: &gelatina::Model, x: &[Vec3], v: &[Vec3]) -> (Vec3, Vec3) {
    let m = &model.mass.matrix;
    let (mut p, mut l) = (Vec3::zeros(), Vec3::zeros());
    for (i, xi) in x.iter().enumerate() {
        for e in m.row_start[i]..m.row_start[i + 1] {
            let mv = v[m.col[e]] * m.val[e];
            p += mv;
            l += xi.cross(&mv);
        }
    }
    (p, l)
}

fn spinning_box(viscosity: f64) -> Arc<gelatina::Model> {
    let mut b = ModelBuilder::new([0.0, 0.0, 0.0]);
    let material = common::torus_material().with_viscosity(viscosity, viscosity).unwrap();
    let body = b.add_body("box", common::small_box(), material).unwrap();
    b.set_initial_motion(body, [0.3, -0.2, 0.1], [1.0, 2.0, 6.0]).unwrap();
    b.disable_collision(body, body).unwrap();
    Arc::new(b.finalize().unwrap())
}

#[test]
fn free_body_keeps_its_momentum_and_its_angular_momentum_drifts_less_with_rtol() {
    let model = spinning_box(0.0);
    let s0 = model.initial_state();
    let (p0, l0) = momenta(&model, &s0.x, &s0.v);
    let mut drifts = Vec::new();
    for rtol in [1e-3, 1e-5] {
        let tol = Tolerances { rtol, atol: rtol * 1e-3, ..Default::default() };
        let mut sim = Simulator::new(model.clone(), IntegratorKind::TrBdf2, tol).unwrap();
        sim.set_stop_time(1.0);
        sim.advance_to(1.0).unwrap();
        let (p, l) = momenta(&model, sim.frame_positions(), sim.frame_velocities());
        // Internal forces sum to zero, and each stage's velocity change is M⁻¹ times a force:
        // momentum changes only by Newton's residual, which stops at 1 % of atol + rtol |v| per
        // step in velocity, i.e. mass × that per step at the very worst.
        let steps = sim.stats().steps as f64;
        let bound = steps * model.mass.matrix.total() * 0.01 * (tol.atol + tol.rtol * 2.0);
        println!("rtol {rtol:e}: {steps} steps, |ΔP| {:e} (bound {bound:e}), |ΔL|/|L| {:e}", (p - p0).norm(), (l - l0).norm() / l0.norm());
        assert!((p - p0).norm() < bound, "momentum drift {:e}", (p - p0).norm());
        drifts.push((l - l0).norm() / l0.norm());
    }
    // TR-BDF2 conserves angular momentum only to its accuracy: the drift falls with rtol.
    assert!(drifts[1] < 0.5 * drifts[0] && drifts[0] < 1e-3, "angular momentum drift {drifts:?}");
}

#[test]
fn a_spinning_body_with_viscosity_keeps_spinning() {
    // Viscosity damps deformation only: a strongly viscous body spins on like an inviscid one.
    let tol = Tolerances { rtol: 1e-5, atol: 1e-8, ..Default::default() };
    let spin = |viscosity: f64| {
        let model = spinning_box(viscosity);
        let mut sim = Simulator::new(model.clone(), IntegratorKind::TrBdf2, tol).unwrap();
        sim.set_stop_time(1.0);
        sim.advance_to(1.0).unwrap();
        let (_, l) = momenta(&model, sim.frame_positions(), sim.frame_velocities());
        (l, sim.audit())
    };
    let (l_inviscid, _) = spin(0.0);
    let (l_viscous, audit) = spin(50.0);
    let s0 = spinning_box(0.0).initial_state();
    let (_, l0) = momenta(&spinning_box(0.0), &s0.x, &s0.v);
    println!(
        "|L0| {:e}, inviscid {:e}, viscous {:e}; dissipated {:e} J of {:e}",
        l0.norm(),
        l_inviscid.norm(),
        l_viscous.norm(),
        audit.dissipated,
        audit.kinetic
    );
    // The viscosity damps the centrifugal stretching's vibration (a few per cent of the energy),
    // never the spin itself.
    assert!((l_viscous - l0).norm() < 1e-4 * l0.norm(), "viscous spin lost {:e}", (l_viscous - l0).norm() / l0.norm());
    assert!((l_inviscid - l0).norm() < 1e-4 * l0.norm());
    assert!(audit.dissipated > 0.0 && audit.dissipated < 0.05 * audit.kinetic);
}

#[test]
fn energy_audit_balances_with_the_numerical_dissipation_as_its_own_line() {
    let model = wobbling_box();
    let mut sim =
        Simulator::new(model, IntegratorKind::ImplicitEuler, Tolerances { fixed_step: Some(1.0 / 60.0), ..Default::default() }).unwrap();
    let start = sim.audit();
    sim.set_stop_time(1.0);
    sim.advance_to(1.0).unwrap();
    let a = sim.audit();
    let scale = a.kinetic.abs() + a.elastic.abs() + a.gravitational.abs();
    println!("{a:?}");
    // Backward Euler at frame-rate steps damps most of the motion: the audit says so.
    assert!(a.numerical_dissipated > 0.1 * scale, "numerical {:e}", a.numerical_dissipated);
    assert!((a.total - start.total).abs() < 1e-9 * scale, "total {:e} -> {:e}", start.total, a.total);
}

#[test]
fn barrier_materials_never_invert_and_vertices_never_cross_the_floor() {
    // A soft box thrown at a floor at 20 m/s with frame-rate backward Euler steps.
    for model_name in ["neo-hookean", "liesenfeld-stolfi", "stable-neo-hookean", "fixed-corotated"] {
        let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
        let material = match model_name {
            "liesenfeld-stolfi" => gelatina::Material::liesenfeld_stolfi_from_young(1e4, 0.3, 1000.0),
            other => gelatina::Material::from_young(other, 1e4, 0.3, 1000.0),
        }
        .unwrap();
        let mut mesh = common::small_box();
        mesh.translate(Vec3::new(0.0, 0.0, 0.3));
        let body = b.add_body("box", mesh, material).unwrap();
        b.set_initial_motion(body, [0.0, 0.0, -20.0], [0.0, 0.0, 0.0]).unwrap();
        b.disable_collision(body, body).unwrap();
        b.add_plane([0.0; 3], [0.0, 0.0, 1.0], ContactMaterial { static_friction: 0.0, kinetic_friction: 0.0, restitution: 0.0 }).unwrap();
        let model = Arc::new(b.finalize().unwrap());
        let barrier = !model.elastic.materials[0].elastic.allows_inversion();
        let mut sim =
            Simulator::new(model.clone(), IntegratorKind::ImplicitEuler, Tolerances { fixed_step: Some(1.0 / 30.0), ..Default::default() })
                .unwrap();
        let mut most_inverted = 0;
        for k in 1..=15 {
            let t = k as f64 / 30.0;
            sim.set_stop_time(t);
            sim.advance_to(t).unwrap_or_else(|e| panic!("{model_name}: {e}"));
            let x = sim.frame_positions();
            let lowest = x.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
            assert!(lowest > 0.0, "{model_name}: a vertex at z = {lowest:e} at t = {t}");
            most_inverted = most_inverted.max(gelatina::force::inverted_tet_count(&model.elastic, x));
        }
        println!("{model_name}: at most {most_inverted} inverted tets");
        if barrier {
            assert_eq!(most_inverted, 0, "{model_name}");
        } else {
            // The others pass through zero volume on this impact, and recover (the run goes on).
            assert!(most_inverted > 0, "{model_name}");
        }
    }
}

#[test]
fn the_audit_terms_are_right_numerical_dissipation_vanishes_with_rtol() {
    // With viscosity and a spring damper, the physical losses are integrated stage by stage; what
    // the balance misses is the method's own damping, which falls with the tolerance.
    let model = {
        let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
        let material = common::torus_material().with_viscosity(20.0, 10.0).unwrap();
        let body = b.add_body("box", common::small_box(), material).unwrap();
        b.pin(body, &[0, 3]).unwrap();
        b.disable_collision(body, body).unwrap();
        Arc::new(b.finalize().unwrap())
    };
    let mut numerical = Vec::new();
    for rtol in [1e-4, 1e-6] {
        let mut sim =
            Simulator::new(model.clone(), IntegratorKind::TrBdf2, Tolerances { rtol, atol: rtol * 1e-3, ..Default::default() }).unwrap();
        sim.set_stop_time(0.5);
        sim.advance_to(0.5).unwrap();
        let a = sim.audit();
        println!("rtol {rtol:e}: viscous {:e} J, numerical {:e} J", a.dissipated, a.numerical_dissipated);
        numerical.push(a.numerical_dissipated.abs() / a.dissipated);
    }
    // It falls like the global error (∝ rtol^(2/3) for this error-per-step control: 100× in
    // tolerance is ≈ 20× here).
    assert!(numerical[1] < 1e-2 && numerical[1] < 0.1 * numerical[0], "{numerical:?}");
}

/// A cantilever box beam, 1 m × 0.1 m × 0.1 m, clamped at x = 0, under gravity.
fn cantilever(young: f64, viscosity: f64) -> Arc<gelatina::Model> {
    use gelatina::mesh::{box_grid, BoxParams, TetsPerCube};
    let mut mesh = box_grid(&BoxParams { size: [1.0, 0.1, 0.1], cells: [10, 1, 1], tets_per_cube: TetsPerCube::Six }).unwrap();
    let min_x = mesh.vertex_x.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
    mesh.translate(Vec3::new(-min_x, 0.0, 0.0));
    let clamped: Vec<usize> = (0..mesh.vertex_x.len()).filter(|&i| mesh.vertex_x[i].x < 1e-9).collect();
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let material = gelatina::Material::from_young("neo-hookean", young, 0.3, 1000.0).unwrap().with_viscosity(viscosity, 0.0).unwrap();
    let body = b.add_body("beam", mesh, material).unwrap();
    b.pin(body, &clamped).unwrap();
    b.disable_collision(body, body).unwrap();
    Arc::new(b.finalize().unwrap())
}

#[test]
fn static_solve_equals_the_long_time_limit_of_a_damped_run() {
    let model = cantilever(1e6, 2e3);
    let settings = gelatina::ImplicitSettings::default();
    let statics = gelatina::solve_static(&model, settings).unwrap();
    let tip = |x: &[Vec3]| x.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let rest_tip = tip(&model.mesh.vertex_rest_x);
    // Backward Euler at 0.1 s damps the first bending mode (0.5 Hz) by ≈ 5 % a step, and the
    // viscosity adds to it: after 60 s the motion is below 1e-9 of the deflection.
    let mut sim = Simulator::new(
        model.clone(),
        IntegratorKind::ImplicitEuler,
        Tolerances { fixed_step: Some(0.1), rtol: 1e-9, atol: 1e-12, ..Default::default() },
    )
    .unwrap();
    sim.set_stop_time(60.0);
    sim.advance_to(60.0).unwrap();
    let (s, d) = (rest_tip - tip(&statics.x), rest_tip - tip(sim.frame_positions()));
    println!(
        "static tip deflection {s:e} m ({} load steps, residual {:e} N of {:e}), dynamic {d:e} m",
        statics.load_steps, statics.residual, statics.load_scale
    );
    assert!((s - d).abs() < 1e-6 * s, "static {s:e} vs dynamic {d:e}");
    assert!(statics.residual < 1e-6 * statics.load_scale);
    // The clamp holds the beam's weight.
    let weight = model.mass.matrix.total() * 9.81;
    let held: Vec3 = statics.reactions.iter().sum();
    assert!((held - Vec3::new(0.0, 0.0, weight)).norm() < 1e-6 * weight, "reactions {held:?}, weight {weight}");
}

#[test]
fn a_very_stiff_beam_at_frame_rate_steps_stays_bounded_and_settles_to_its_static_shape() {
    // E = 1 GPa: an explicit method needs steps of microseconds on this mesh.
    let model = cantilever(1e9, 0.0);
    let statics = gelatina::solve_static(&model, Default::default()).unwrap();
    let tip = |x: &[Vec3]| x.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let rest_tip = tip(&model.mesh.vertex_rest_x);
    let s = rest_tip - tip(&statics.x);
    let mut sim =
        Simulator::new(model.clone(), IntegratorKind::ImplicitEuler, Tolerances { fixed_step: Some(1.0 / 60.0), ..Default::default() })
            .unwrap();
    let mut largest: f64 = 0.0;
    for k in 1..=120 {
        let t = k as f64 / 60.0;
        sim.set_stop_time(t);
        sim.advance_to(t).unwrap();
        largest = largest.max(rest_tip - tip(sim.frame_positions()));
    }
    let d = rest_tip - tip(sim.frame_positions());
    println!("static {s:e} m, after 2 s {d:e} m, largest {largest:e} m, {} Newton iterations", sim.stats().newton.iterations);
    assert!(largest < 2.5 * s, "overshoot {largest:e} vs static {s:e}");
    assert!((d - s).abs() < 1e-3 * s, "{d:e} vs {s:e}");
}

#[test]
fn coulomb_friction_on_a_plane_stops_a_sliding_box_at_v2_over_2mug() {
    // A stiff box set sliding at 1 m/s on a floor with μ = 0.5: it stops after v²/(2μg).
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let material = gelatina::Material::from_young("neo-hookean", 1e7, 0.3, 1000.0).unwrap();
    let mut mesh = common::small_box();
    let bottom = mesh.vertex_x.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    // Just above the barrier's band (d̂ = 1e-3 of the model's size, 1.2 mm here): it settles onto the floor.
    mesh.translate(Vec3::new(0.0, 0.0, 1.5e-3 - bottom));
    let body = b.add_body("box", mesh, material).unwrap();
    b.set_initial_motion(body, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]).unwrap();
    b.disable_collision(body, body).unwrap();
    let mu = 0.5;
    b.add_plane([0.0; 3], [0.0, 0.0, 1.0], ContactMaterial { static_friction: mu, kinetic_friction: mu, restitution: 0.0 }).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let mut sim =
        Simulator::new(model.clone(), IntegratorKind::TrBdf2, Tolerances { rtol: 1e-4, atol: 1e-7, ..Default::default() }).unwrap();
    let start = model.mesh.vertex_rest_x.iter().map(|p| p.x).sum::<f64>() / model.vertex_count() as f64;
    sim.set_stop_time(0.5);
    sim.advance_to(0.5).unwrap();
    let x = sim.frame_positions();
    let travelled = x.iter().map(|p| p.x).sum::<f64>() / x.len() as f64 - start;
    let speed = sim.frame_velocities().iter().map(|v| v.x).sum::<f64>() / x.len() as f64;
    // It first falls the 0.3 mm to the band, sliding freely, then decelerates at μg.
    let d_hat = gelatina::simulator::BARRIER_DISTANCE_RELATIVE * gelatina::model::extent(&model.mesh.vertex_rest_x);
    let fall = (2.0 * (1.5e-3 - d_hat) / 9.81).sqrt();
    let expected = fall + 1.0 / (2.0 * mu * 9.81);
    let a = sim.audit();
    println!(
        "travelled {travelled:.4} m (Coulomb {expected:.4}), speed {speed:e}; friction took {:e} J, numerical {:e} J",
        a.contact_dissipated, a.numerical_dissipated
    );
    // The smoothing lets a sticking contact creep below 1 mm/s, and the box first settles onto
    // the barrier: a few per cent.
    assert!((travelled - expected).abs() < 0.05 * expected, "{travelled} vs {expected}");
    assert!(speed.abs() < 5.0 * gelatina::simulator::FRICTION_SLIP_SPEED, "still sliding at {speed:e} m/s");
    // Friction's loss is the contacts' line of the audit: the kinetic energy ½ m v².
    let kinetic = 0.5 * model.mass.matrix.total();
    assert!((a.contact_dissipated - kinetic).abs() < 0.05 * kinetic, "{:e} vs {kinetic:e}", a.contact_dissipated);
}

#[test]
fn jointed_boxes_under_implicit_steps_follow_the_explicit_motion_and_hold_the_joint() {
    // Two boxes joined at a corner, the first pinned at the far end: a double pendulum.
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let first = common::small_box();
    let mut second = common::small_box();
    second.translate(Vec3::new(1.0, 0.0, 0.0));
    let corner = |m: &gelatina::TetMesh, p: Vec3| {
        (0..m.vertex_x.len()).min_by(|&i, &j| (m.vertex_x[i] - p).norm().total_cmp(&(m.vertex_x[j] - p).norm())).unwrap()
    };
    let a = b.add_body("a", first.clone(), common::torus_material()).unwrap();
    let c = b.add_body("b", second.clone(), common::torus_material()).unwrap();
    b.pin(a, &[corner(&first, Vec3::new(-0.5, 0.25, 0.25)), corner(&first, Vec3::new(-0.5, -0.25, 0.25))]).unwrap();
    let p = Vec3::new(0.5, 0.25, 0.25);
    let (va, vc) = (b.global_vertex(a, corner(&first, p)).unwrap(), b.global_vertex(c, corner(&second, p)).unwrap());
    b.add_joint("hinge", va, vc, 0.0).unwrap();
    b.disable_collision(a, a).unwrap();
    b.disable_collision(c, c).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let t = 0.5;
    let reference = positions_at(&model, IntegratorKind::Dopri5, Tolerances { rtol: 1e-10, atol: 1e-13, ..Default::default() }, t);
    let rtol = 1e-4;
    let mut sim =
        Simulator::new(model.clone(), IntegratorKind::TrBdf2, Tolerances { rtol, atol: rtol * 1e-3, ..Default::default() }).unwrap();
    let mut drift: f64 = 0.0;
    for k in 1..=50 {
        let tk = t * k as f64 / 50.0;
        sim.set_stop_time(tk);
        sim.advance_to(tk).unwrap();
        let x = sim.frame_positions();
        drift = drift.max((x[va.0] - x[vc.0]).norm());
    }
    let motion = distance(&reference, &model.mesh.vertex_rest_x);
    let error = distance(sim.frame_positions(), &reference);
    println!("joint drift {drift:e} m, error {error:e} over motion {motion:e}");
    assert!(error < 10.0 * rtol * motion, "{error:e}");
    // The stages hold the joint to CONSTRAINT_TOLERANCE_RELATIVE of the model's size; frames
    // between them interpolate (error of order rtol, far smaller here).
    let extent = gelatina::model::extent(&model.mesh.vertex_rest_x);
    assert!(drift < 10.0 * gelatina::simulator::CONSTRAINT_TOLERANCE_RELATIVE * extent, "joint drift {drift:e}");
}

#[test]
fn a_box_dropped_on_an_obstacle_mesh_stays_on_its_side_and_slides_down_the_incline() {
    // A square ramp of two triangles tilted 20° about y, as an obstacle mesh.
    let angle: f64 = 20f64.to_radians();
    let normal = Vec3::new(-angle.sin(), 0.0, angle.cos());
    let along = Vec3::new(angle.cos(), 0.0, angle.sin());
    let side = Vec3::y();
    let corners: Vec<Vec3> = [(-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)].iter().map(|&(u, w)| along * u + side * w).collect();
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let mut mesh = common::small_box();
    mesh.translate(Vec3::new(0.0, 0.0, 0.5));
    let material = gelatina::Material::from_young("neo-hookean", 1e5, 0.3, 1000.0).unwrap();
    let body = b.add_body("box", mesh, material).unwrap();
    b.disable_collision(body, body).unwrap();
    let friction = ContactMaterial { static_friction: 0.1, kinetic_friction: 0.1, restitution: 0.0 };
    b.add_obstacle(corners, vec![[0, 1, 2], [0, 2, 3]], friction).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let dt = 1.0 / 60.0;
    let mut sim = Simulator::new(
        model.clone(),
        IntegratorKind::ImplicitEuler,
        Tolerances { fixed_step: Some(dt), rtol: 1e-4, atol: 1e-7, ..Default::default() },
    )
    .unwrap();
    let mut lowest = f64::INFINITY;
    for k in 1..=60 {
        let t = k as f64 * dt;
        sim.set_stop_time(t);
        sim.advance_to(t).unwrap();
        lowest = lowest.min(sim.frame_positions().iter().map(|p| p.dot(&normal)).fold(f64::INFINITY, f64::min));
    }
    let x = sim.frame_positions();
    let centre: Vec3 = x.iter().sum::<Vec3>() / x.len() as f64;
    println!("lowest signed distance {lowest:e} m, centre {centre:?}");
    // Every frame here is a step's end: no vertex ever reached the ramp's plane.
    assert!(lowest > 0.0, "a vertex {lowest:e} m behind the ramp");
    // tan 20° = 0.36 > μ = 0.1: it slides down (−x along the ramp), not stuck where it landed.
    assert!(centre.x < -0.1, "centre {centre:?}");
}

#[test]
fn static_solve_holds_joints_and_matches_the_damped_dynamic_limit() {
    // Two soft boxes joined face to face at the four corners of the face they share, the first
    // clamped at its far face: a cantilever in two pieces.
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let first = common::small_box();
    let mut second = common::small_box();
    second.translate(Vec3::new(1.0, 0.0, 0.0));
    let material = gelatina::Material::from_young("neo-hookean", 1e6, 0.3, 1000.0).unwrap().with_viscosity(1e4, 0.0).unwrap();
    let a = b.add_body("a", first.clone(), material).unwrap();
    let c = b.add_body("b", second.clone(), material).unwrap();
    let clamped: Vec<usize> = (0..first.vertex_x.len()).filter(|&i| first.vertex_x[i].x < -0.499).collect();
    b.pin(a, &clamped).unwrap();
    let mut joints = Vec::new();
    for i in (0..first.vertex_x.len()).filter(|&i| first.vertex_x[i].x > 0.499) {
        let j = (0..second.vertex_x.len()).find(|&j| (second.vertex_x[j] - first.vertex_x[i]).norm() < 1e-9).unwrap();
        let (va, vc) = (b.global_vertex(a, i).unwrap(), b.global_vertex(c, j).unwrap());
        b.add_joint(&format!("j{i}"), va, vc, 0.0).unwrap();
        joints.push((va.0, vc.0));
    }
    b.disable_collision(a, a).unwrap();
    b.disable_collision(c, c).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let statics = gelatina::solve_static(&model, Default::default()).unwrap();
    let extent = gelatina::model::extent(&model.mesh.vertex_rest_x);
    for &(p, q) in &joints {
        assert!((statics.x[p] - statics.x[q]).norm() <= gelatina::simulator::CONSTRAINT_TOLERANCE_RELATIVE * extent);
    }
    let mut sim = Simulator::new(
        model.clone(),
        IntegratorKind::ImplicitEuler,
        Tolerances { fixed_step: Some(0.05), rtol: 1e-9, atol: 1e-12, ..Default::default() },
    )
    .unwrap();
    sim.set_stop_time(30.0);
    sim.advance_to(30.0).unwrap();
    let tip = |x: &[Vec3]| x.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let rest = tip(&model.mesh.vertex_rest_x);
    let (s, d) = (rest - tip(&statics.x), rest - tip(sim.frame_positions()));
    println!("static sag {s:e} m, dynamic {d:e} m, {} load steps", statics.load_steps);
    assert!(s > 1e-3 && (s - d).abs() < 1e-6 * s, "static {s:e} vs dynamic {d:e}");
}
