//! Barrier contact in implicit steps (docs/physics.md §9.4): between bodies, within one and
//! against obstacles' features, no surfaces ever intersect (exact triangle–triangle test at every
//! frame), momentum is kept where no collider acts, and stacks come to rest.

use std::sync::Arc;

use gelatina::collision::{intersecting_triangles, point_triangle_sq, ContactMaterial};
use gelatina::constraint::{Interpolation, Keyframes, Motion};
use gelatina::{IntegratorKind, Material, Model, ModelBuilder, Simulator, Tolerances, Vec3, VertexId};

use super::body_contact::{block, intersections, material, momentum};

const G: f64 = 9.81;

#[test]
fn a_stack_on_the_floor_never_interpenetrates_and_comes_to_rest_under_implicit_steps() {
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    let edge = 0.1;
    for k in 0..3 {
        let mut m = block([edge; 3], [1, 1, 1], Vec3::zeros());
        let turn = nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), 0.5 * k as f64);
        m.vertex_x.iter_mut().for_each(|p| *p = turn * *p + Vec3::new(0.0, 0.0, 0.06 + 0.12 * k as f64));
        b.add_body(&format!("cube {k}"), m, material(200.0)).unwrap();
    }
    b.add_plane([0.0; 3], [0.0, 0.0, 1.0], ContactMaterial { static_friction: 0.5, kinetic_friction: 0.5, restitution: 0.0 }).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let fps = 40.0;
    for (kind, tol) in [
        (IntegratorKind::TrBdf2, Tolerances { rtol: 1e-3, atol: 1e-6, ..Default::default() }),
        (IntegratorKind::ImplicitEuler, Tolerances { fixed_step: Some(1.0 / fps), ..Default::default() }),
    ] {
        let mut sim = Simulator::new(model.clone(), kind, tol).unwrap();
        let started = std::time::Instant::now();
        for k in 1..=(3.0 * fps) as usize {
            let t = k as f64 / fps;
            sim.advance_to(t).unwrap();
            let x = sim.frame_positions();
            assert_eq!(intersections(&model, x), 0, "{kind:?}: surfaces intersect at t = {t} s");
            if t >= 1.0 {
                for (level, body) in model.bodies.iter().enumerate() {
                    let lowest =
                        x[body.vertex_start..body.vertex_start + body.vertex_count].iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
                    assert!((lowest - level as f64 * edge).abs() < 1e-3, "{kind:?} t = {t} s: cube {level}'s bottom is at z = {lowest}");
                }
            }
        }
        let speed = sim.frame_velocities().iter().map(|v| v.norm()).fold(0.0, f64::max);
        println!("{kind:?}: {:?}, {:?}, {:?}", started.elapsed(), sim.stats(), sim.audit());
        assert!(speed < 1e-2, "{kind:?}: still moving at {speed} m/s after 3 s");
    }
}

#[test]
fn a_head_on_collision_keeps_momentum_under_implicit_steps() {
    let mut b = ModelBuilder::new([0.0; 3]);
    let left = b.add_body("left", block([0.2; 3], [2, 2, 2], Vec3::new(-0.15, 0.0, 0.0)), material(0.0)).unwrap();
    let mut right = block([0.2, 0.15, 0.15], [2, 1, 1], Vec3::zeros());
    let turn = nalgebra::Rotation3::from_euler_angles(0.3, 0.2, 0.1);
    right.vertex_x.iter_mut().for_each(|p| *p = turn * *p + Vec3::new(0.2, 0.03, 0.02));
    let right = b.add_body("right", right, material(0.0)).unwrap();
    b.set_initial_motion(left, [2.0, 0.0, 0.0], [0.0; 3]).unwrap();
    b.set_initial_motion(right, [-1.0, 0.0, 0.0], [0.0; 3]).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let mut sim =
        Simulator::new(model.clone(), IntegratorKind::TrBdf2, Tolerances { rtol: 1e-4, atol: 1e-7, ..Default::default() }).unwrap();
    let p0 = momentum(&model, sim.frame_velocities());
    for k in 1..=60 {
        sim.advance_to(k as f64 / 200.0).unwrap();
        assert_eq!(intersections(&model, sim.frame_positions()), 0, "surfaces intersect at frame {k}");
        let p = momentum(&model, sim.frame_velocities());
        assert!((p - p0).norm() < 1e-6 * p0.norm(), "frame {k}: momentum {p:?}, started {p0:?}");
    }
    let v = sim.frame_velocities();
    let left_vx = v[..model.bodies[1].vertex_start].iter().map(|v| v.x).sum::<f64>() / model.bodies[1].vertex_start as f64;
    println!("{:?}", sim.stats());
    assert!(left_vx < 2.0 - 0.5, "the left body still moves at {left_vx} m/s");
}

/// Intersecting triangle pairs at `x` among every pair of surfaces that collide (bodies' and
/// obstacles', the obstacles' vertices numbered after the model's).
fn colliding_intersections(model: &Model, x: &[Vec3]) -> usize {
    let surfaces = &model.collision.surfaces;
    let mut all = x.to_vec();
    all.extend_from_slice(&surfaces.fixed_points);
    let (mut faces, mut group) = (Vec::new(), Vec::new());
    for (s, surface) in surfaces.surfaces.iter().enumerate() {
        faces.extend_from_slice(&surface.faces);
        group.extend(std::iter::repeat_n(s, surface.faces.len()));
    }
    intersecting_triangles(&all, &faces, &group, |g, h| surfaces.pairs.contains(&(g.min(h), g.max(h)))).len()
}

/// The smallest gap of a colliding vertex to any plane over `x` [m].
fn plane_gap(model: &Model, x: &[Vec3]) -> f64 {
    let c = &model.collision;
    c.vertices.iter().flat_map(|&(i, _)| c.planes.iter().map(move |p| p.gap(x[i]))).fold(f64::INFINITY, f64::min)
}

/// Runs `model` to `duration` under `kind`, checking at every frame (`fps`) that no colliding
/// triangles intersect, no tet inverts and no vertex is behind a plane; returns the simulator.
fn run_clean(model: &Arc<Model>, kind: IntegratorKind, tol: Tolerances, duration: f64, fps: f64) -> Simulator {
    run_clean_with(model, kind, tol, duration, fps, |_, _| ())
}

/// [`run_clean`], calling `each(t, x)` at every frame.
fn run_clean_with(
    model: &Arc<Model>,
    kind: IntegratorKind,
    tol: Tolerances,
    duration: f64,
    fps: f64,
    mut each: impl FnMut(f64, &[Vec3]),
) -> Simulator {
    let mut sim = Simulator::new(model.clone(), kind, tol).unwrap();
    let started = std::time::Instant::now();
    for k in 1..=(duration * fps).round() as usize {
        let t = k as f64 / fps;
        sim.advance_to(t).unwrap();
        let x = sim.frame_positions();
        assert_eq!(colliding_intersections(model, x), 0, "{kind:?}: surfaces intersect at t = {t} s");
        assert_eq!(gelatina::force::inverted_tet_count(&model.elastic, x), 0, "{kind:?}: a tet inverted at t = {t} s");
        let gap = plane_gap(model, x);
        assert!(gap > 0.0, "{kind:?}: a vertex {gap:e} m behind a plane at t = {t} s");
        each(t, x);
    }
    println!("{kind:?}: {:?} wall, {} steps, {} Newton iterations", started.elapsed(), sim.stats().steps, sim.stats().newton.iterations);
    sim
}

fn soft(young: f64, density: f64) -> Material {
    Material::liesenfeld_stolfi_from_young(young, 0.3, density).unwrap().with_viscosity(20.0, 0.0).unwrap()
}

fn friction(mu: f64) -> ContactMaterial {
    ContactMaterial { static_friction: mu, kinetic_friction: mu, restitution: 0.0 }
}

/// The implicit family's two kinds: backward Euler at fixed steps, TR-BDF2 by its tolerances
/// (loose: every impact is resolved in time, and these scenes have many).
fn implicit_kinds(dt: f64) -> [(IntegratorKind, Tolerances); 2] {
    [
        (IntegratorKind::ImplicitEuler, Tolerances { fixed_step: Some(dt), ..Default::default() }),
        (IntegratorKind::TrBdf2, Tolerances { rtol: 1e-2, atol: 1e-5, ..Default::default() }),
    ]
}

#[test]
fn a_soft_cube_dropped_on_a_sharp_obstacle_feature_is_not_impaled() {
    // A four-sided spike, its apex under a face of the cube (not under a vertex or edge): only
    // the obstacle's vertex and edges against the cube's faces and edges can hold it.
    let spike = vec![
        Vec3::new(-0.1, -0.1, 0.0),
        Vec3::new(0.1, -0.1, 0.0),
        Vec3::new(0.1, 0.1, 0.0),
        Vec3::new(-0.1, 0.1, 0.0),
        Vec3::new(0.0, 0.0, 0.15),
    ];
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    b.add_body("cube", block([0.1; 3], [2, 2, 2], Vec3::new(0.021, 0.013, 0.25)), soft(1e5, 1000.0)).unwrap();
    b.add_obstacle(spike, vec![[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]], friction(0.5)).unwrap();
    b.add_plane([0.0, 0.0, -0.01], [0.0, 0.0, 1.0], friction(0.5)).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let apex = Vec3::new(0.0, 0.0, 0.15);
    let faces = model.collision.surfaces.surfaces[0].faces.clone();
    let d_hat = gelatina::simulator::BARRIER_DISTANCE_RELATIVE * gelatina::model::extent(&model.mesh.vertex_rest_x);
    for (kind, tol) in implicit_kinds(1.0 / 100.0) {
        // It landed on the apex (came within the barrier's reach of it), not beside it.
        let mut closest = f64::INFINITY;
        run_clean_with(&model, kind, tol, 0.6, 50.0, |_, x| {
            for f in &faces {
                closest = closest.min(point_triangle_sq(apex, x[f[0]], x[f[1]], x[f[2]]).sqrt());
            }
        });
        assert!(closest < d_hat, "{kind:?}: the apex never came closer than {closest:e} m (d̂ = {d_hat:e} m)");
    }
}

#[test]
fn bars_crossed_edge_over_edge_rest_on_each_other_without_crossing() {
    // Two rubber bars (E = 10 MPa: stiff enough not to droop to the floor), the upper turned 90°
    // and dropped 2 cm onto the lower, which rests on the floor: their contact is edge on edge,
    // where vertex–face tests alone let edges pass.
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    b.add_body("lower", block([0.6, 0.05, 0.05], [12, 1, 1], Vec3::new(0.0, 0.0, 0.0265)), soft(1e7, 1000.0)).unwrap();
    let mut upper = block([0.6, 0.05, 0.05], [12, 1, 1], Vec3::zeros());
    let turn = nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), std::f64::consts::FRAC_PI_2);
    upper.vertex_x.iter_mut().for_each(|p| *p = turn * *p + Vec3::new(0.0, 0.0, 0.095));
    b.add_body("upper", upper, soft(1e7, 1000.0)).unwrap();
    b.add_plane([0.0; 3], [0.0, 0.0, 1.0], friction(0.5)).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    for (kind, tol) in implicit_kinds(1.0 / 100.0) {
        // After its 2 cm fall (64 ms) its middle lies across the lower bar's top (z = 0.053,
        // less the dent), not through it; later it may tip off to the floor.
        let mut resting = f64::NAN;
        run_clean_with(&model, kind, tol, 0.6, 50.0, |t, x| {
            if (t - 0.12).abs() < 1e-9 {
                let over = x[model.bodies[1].vertices()].iter().filter(|p| p.y.abs() < 0.03);
                resting = over.map(|p| p.z).fold(f64::INFINITY, f64::min);
            }
        });
        assert!(resting > 0.048, "{kind:?}: the upper bar's bottom at z = {resting} at 0.12 s");
    }
}

#[test]
fn a_soft_cube_squeezed_by_a_descending_prescribed_plate_stays_between_floor_and_plate() {
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    b.add_body("cube", block([0.1; 3], [3, 3, 3], Vec3::new(0.0, 0.0, 0.0506)), soft(1e5, 1000.0)).unwrap();
    let plate = b.add_body("plate", block([0.3, 0.3, 0.02], [3, 3, 1], Vec3::new(0.0, 0.0, 0.115)), soft(1e6, 1000.0)).unwrap();
    let all: Vec<VertexId> = (0..32).map(|i| b.global_vertex(plate, i).unwrap()).collect();
    // Down 4.5 cm over 1 s: the cube ends squeezed to 55 % of its height.
    let down = Keyframes::new(&[(0.0, Vec3::zeros()), (1.0, Vec3::new(0.0, 0.0, -0.045))], Interpolation::Smooth, "press").unwrap();
    b.prescribe(&all, Motion::Displacement(down)).unwrap();
    b.add_plane([0.0; 3], [0.0, 0.0, 1.0], friction(0.5)).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    for (kind, tol) in implicit_kinds(1.0 / 100.0) {
        let sim = run_clean(&model, kind, tol, 1.2, 50.0);
        let x = sim.frame_positions();
        let top = x[model.bodies[0].vertices()].iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max);
        let plate_bottom = x[model.bodies[1].vertices()].iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        assert!(top < plate_bottom && plate_bottom < 0.0601, "{kind:?}: cube top {top}, plate bottom {plate_bottom}");
    }
}

#[test]
fn a_heavy_block_on_a_soft_cube_presses_it_without_sinking_in() {
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    b.add_body("soft", block([0.1; 3], [3, 3, 3], Vec3::new(0.0, 0.0, 0.0506)), soft(1e5, 1000.0)).unwrap();
    // Twenty times the soft cube's weight, dropped from 1 cm.
    b.add_body("heavy", block([0.08, 0.08, 0.04], [2, 2, 1], Vec3::new(0.01, 0.0, 0.131)), soft(1e7, 50_000.0)).unwrap();
    b.add_plane([0.0; 3], [0.0, 0.0, 1.0], friction(0.5)).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    for (kind, tol) in implicit_kinds(1.0 / 100.0) {
        run_clean(&model, kind, tol, 1.0, 50.0);
    }
}

#[test]
fn a_small_stiff_body_at_30_m_s_does_not_tunnel_through_a_thin_plate() {
    let mut b = ModelBuilder::new([0.0; 3]);
    let plate = b.add_body("plate", block([0.4, 0.4, 0.005], [4, 4, 1], Vec3::zeros()), soft(1e6, 1000.0)).unwrap();
    let rim: Vec<usize> = (0..50)
        .filter(|&i| {
            let p = block([0.4, 0.4, 0.005], [4, 4, 1], Vec3::zeros()).vertex_x[i];
            p.x.abs() > 0.199 || p.y.abs() > 0.199
        })
        .collect();
    b.pin(plate, &rim).unwrap();
    let bullet = b.add_body("bullet", block([0.02; 3], [1, 1, 1], Vec3::new(0.003, 0.002, 0.05)), soft(1e8, 1000.0)).unwrap();
    b.set_initial_motion(bullet, [0.0, 0.0, -30.0], [0.0; 3]).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    // Frames at backward Euler's step ends (1/400 s): a frame between two steps is
    // interpolated, and the interpolant is not checked against contact (docs/physics.md §9.4).
    for (kind, tol) in implicit_kinds(1.0 / 400.0) {
        let sim = run_clean(&model, kind, tol, 0.05, 400.0);
        // Still above the plate's top face (z = 0.0025, less the plate's bulge).
        let lowest = sim.frame_positions()[model.bodies[1].vertices()].iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        assert!(lowest > -0.0025, "{kind:?}: the bullet's bottom at z = {lowest}");
    }
}

#[test]
fn a_long_bar_folded_onto_itself_touches_itself_without_crossing() {
    // A soft bar clamped at x = 0, its far end carried over and down onto its first half: the
    // halves meet face on face (self-contact).
    let (length, side) = (0.6, 0.04);
    let mesh = block([length, side, side], [15, 1, 1], Vec3::new(0.5 * length, 0.0, 0.0));
    let clamped: Vec<usize> = (0..mesh.vertex_x.len()).filter(|&i| mesh.vertex_x[i].x < 1e-9).collect();
    let tip: Vec<usize> = (0..mesh.vertex_x.len()).filter(|&i| mesh.vertex_x[i].x > length - 1e-9).collect();
    let mut b = ModelBuilder::new([0.0; 3]);
    let bar = b.add_body("bar", mesh, soft(1e5, 1000.0)).unwrap();
    b.pin(bar, &clamped).unwrap();
    let ids: Vec<VertexId> = tip.iter().map(|&i| b.global_vertex(bar, i).unwrap()).collect();
    // The tip turns over 180° about y through (0.3, 0, 0.022): it ends 2 mm above the root half.
    let keys = [(0.0, 0.0), (1.0, std::f64::consts::PI)];
    let angle = Keyframes::new(&keys.map(|(t, a)| (t, Vec3::new(a, 0.0, 0.0))), Interpolation::Smooth, "fold").unwrap();
    let shift = Keyframes::new(&[(0.0, Vec3::zeros()), (1.0, Vec3::zeros())], Interpolation::Linear, "still").unwrap();
    b.prescribe(&ids, Motion::Rigid { pivot: Vec3::new(0.5 * length, 0.0, 0.022), axis: -Vec3::y_axis(), angle, translation: shift })
        .unwrap();
    let model = Arc::new(b.finalize().unwrap());
    for (kind, tol) in implicit_kinds(1.0 / 100.0) {
        let sim = run_clean(&model, kind, tol, 1.2, 50.0);
        // Folded: the tip lies over the root half, above it by about the bar's thickness.
        let x = sim.frame_positions();
        let tip_x = ids.iter().map(|v| x[v.0].x).sum::<f64>() / ids.len() as f64;
        assert!(tip_x < 0.1, "{kind:?}: the tip is at x = {tip_x}");
    }
}

#[test]
fn a_box_pushed_sideways_stops_at_the_analytic_distance_on_the_floor_and_on_another_body() {
    // Sliding at v0 = 1 m/s with μ = 0.5 it stops after v0²/(2μg) = 0.102 m; the lagged friction
    // (re-lagged at each stage's solution) and the smoothing below ε_v = 1 mm/s move that by far
    // less than 2 %. On the floor the plane's barrier carries it; on a pinned plate, pairs between
    // the two bodies' surfaces (vertex–face, edge–edge) do.
    let (mu, v0) = (0.5, 1.0);
    let expected = v0 * v0 / (2.0 * mu * G);
    let d_gap = 0.0008;
    for on_plate in [false, true] {
        let mut b = ModelBuilder::new([0.0, 0.0, -G]);
        let cube = block([0.1; 3], [2, 2, 2], Vec3::new(0.0, 0.0, 0.05 + d_gap));
        let boxed = b.add_body("box", cube, soft(1e6, 1000.0)).unwrap();
        if on_plate {
            let mesh = block([0.6, 0.3, 0.02], [6, 3, 1], Vec3::new(0.15, 0.0, -0.01));
            let bottom: Vec<usize> = (0..mesh.vertex_x.len()).filter(|&i| mesh.vertex_x[i].z < -0.0199).collect();
            let plate = b.add_body("plate", mesh, soft(1e7, 1000.0)).unwrap();
            b.pin(plate, &bottom).unwrap();
            b.set_contact(boxed, true, gelatina::collision::BodyContact { friction: Some(mu), ..Default::default() }).unwrap();
            b.set_contact(plate, true, gelatina::collision::BodyContact { friction: Some(mu), ..Default::default() }).unwrap();
        } else {
            b.add_plane([0.0; 3], [0.0, 0.0, 1.0], friction(mu)).unwrap();
        }
        b.set_initial_motion(boxed, [v0, 0.0, 0.0], [0.0; 3]).unwrap();
        let model = Arc::new(b.finalize().unwrap());
        let tol = Tolerances { rtol: 1e-3, atol: 1e-6, ..Default::default() };
        let sim = run_clean(&model, IntegratorKind::TrBdf2, tol, 0.3, 50.0);
        let x = sim.frame_positions();
        let start = model.mesh.vertex_rest_x[model.bodies[0].vertices()].iter().map(|p| p.x).sum::<f64>();
        let travelled = (x[model.bodies[0].vertices()].iter().map(|p| p.x).sum::<f64>() - start) / model.bodies[0].vertex_count as f64;
        println!("on the plate: {on_plate}: travelled {travelled} m, expected {expected} m");
        assert!((travelled - expected).abs() < 0.02 * expected, "on the plate: {on_plate}: {travelled} vs {expected}");
    }
}

#[test]
fn the_barrier_stiffens_after_a_step_presses_a_contact_deep_into_its_band() {
    // A soft cube falling 1 m lands at 4.4 m/s (and bounces, as soft bodies do); the impact
    // presses it deeper than 90 % into the band (the start κ balances a vertex's weight, not an
    // impact): κ doubles after each step that ends within 10 % of d̂, and the run goes on clean
    // to rest.
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    b.add_body("cube", block([0.1; 3], [2, 2, 2], Vec3::new(0.0, 0.0, 1.05)), soft(1e6, 1000.0)).unwrap();
    b.add_plane([0.0; 3], [0.0, 0.0, 1.0], friction(0.5)).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let tol = Tolerances { rtol: 1e-3, atol: 1e-6, ..Default::default() };
    let mut lowest = f64::INFINITY;
    let sim = run_clean_with(&model, IntegratorKind::TrBdf2, tol, 3.0, 50.0, |_, x| lowest = lowest.min(plane_gap(&model, x)));
    println!("lowest frame gap {lowest:e}, {:?}", sim.stats().contact);
    let c = sim.stats().contact;
    assert!(c.stiffness_scale > 1.0, "κ was never raised: {c:?}");
    let d_hat = gelatina::simulator::BARRIER_DISTANCE_RELATIVE * gelatina::model::extent(&model.mesh.vertex_rest_x);
    let resting = plane_gap(&model, sim.frame_positions());
    assert!(resting > 0.1 * d_hat && resting < d_hat, "resting {resting:e} m, d̂ = {d_hat:e} m");
    // The audit's lines: what the barrier stores at rest is small, and positive.
    let a = sim.audit();
    assert!(a.barrier_energy > 0.0 && a.barrier_energy < 1e-2 * a.numerical_dissipated.abs(), "{a:?}");
}
