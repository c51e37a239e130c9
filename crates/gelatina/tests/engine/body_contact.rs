//! Collisions between bodies: a head-on collision in free space conserves momentum exactly
//! (contact impulses and forces act in equal and opposite pairs through Σ w_i = 0) and never adds
//! energy; a stack of cubes, each turned on the one below so that edge–edge contacts carry it,
//! never lets surfaces intersect (exact triangle–triangle test at every frame) and comes to
//! rest; bodies that start intersecting are rejected by name.

use std::sync::Arc;

use gelatina::collision::{intersecting_triangles, ContactMaterial};
use gelatina::constraint::{Interpolation, Keyframes, Motion};
use gelatina::mesh::{box_grid, BoxParams, TetsPerCube};
use gelatina::{IntegratorKind, Material, Model, ModelBuilder, Simulator, Tolerances, Vec3, VertexId};

const G: f64 = 9.81;

pub fn block(size: [f64; 3], cells: [usize; 3], centre: Vec3) -> gelatina::TetMesh {
    let mut m = box_grid(&BoxParams { size, cells, tets_per_cube: TetsPerCube::Five }).unwrap();
    m.vertex_x.iter_mut().for_each(|p| *p += centre);
    m
}

pub fn material(viscosity: f64) -> Material {
    Material::liesenfeld_stolfi_from_young(1e6, 0.3, 1000.0).unwrap().with_viscosity(viscosity, 0.0).unwrap()
}

/// Intersecting surface triangle pairs between or within the model's colliding surfaces.
pub fn intersections(model: &Model, x: &[Vec3]) -> usize {
    let surfaces = &model.collision.surfaces;
    let (mut faces, mut group) = (Vec::new(), Vec::new());
    for (s, surface) in surfaces.surfaces.iter().enumerate() {
        faces.extend_from_slice(&surface.faces);
        group.extend(std::iter::repeat_n(s, surface.faces.len()));
    }
    intersecting_triangles(x, &faces, &group, |_, _| true).len()
}

pub fn momentum(model: &Model, v: &[Vec3]) -> Vec3 {
    // P = Σ_ij M_ij v_j (the rows of the consistent mass sum to the lumped masses).
    let m = &model.mass.matrix;
    (0..v.len()).map(|i| (m.row_start[i]..m.row_start[i + 1]).map(|e| v[m.col[e]] * m.val[e]).sum::<Vec3>()).sum()
}

#[test]
fn a_head_on_collision_conserves_momentum_and_never_adds_energy() {
    let mut b = ModelBuilder::new([0.0; 3]);
    let left = b.add_body("left", block([0.2; 3], [2, 2, 2], Vec3::new(-0.15, 0.0, 0.0)), material(0.0)).unwrap();
    // Offset sideways and turned a little so that vertex–face and edge–edge contacts both occur.
    let mut right = block([0.2, 0.15, 0.15], [2, 1, 1], Vec3::zeros());
    let turn = nalgebra::Rotation3::from_euler_angles(0.3, 0.2, 0.1);
    right.vertex_x.iter_mut().for_each(|p| *p = turn * *p + Vec3::new(0.2, 0.03, 0.02));
    let right = b.add_body("right", right, material(0.0)).unwrap();
    b.set_initial_motion(left, [2.0, 0.0, 0.0], [0.0; 3]).unwrap();
    b.set_initial_motion(right, [-1.0, 0.0, 0.0], [0.0; 3]).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let mut sim = Simulator::new(model.clone(), IntegratorKind::Rkf45, Tolerances { rtol: 1e-6, ..Default::default() }).unwrap();
    let p0 = momentum(&model, sim.frame_velocities());
    let e0 = sim.audit().kinetic;
    let (mut touched, mut worst_rise) = (false, f64::NEG_INFINITY);
    let mut previous = e0;
    for k in 1..=60 {
        sim.advance_to(k as f64 / 200.0).unwrap();
        let x = sim.frame_positions();
        assert_eq!(intersections(&model, x), 0, "surfaces intersect at frame {k}");
        let p = momentum(&model, sim.frame_velocities());
        // Momentum changes only by rounding: contacts act in opposite pairs.
        assert!((p - p0).norm() < 1e-9 * p0.norm(), "frame {k}: momentum {p:?}, started {p0:?}");
        let a = sim.audit();
        let mechanical = a.kinetic + a.elastic;
        worst_rise = worst_rise.max(mechanical - previous);
        previous = mechanical;
        touched |= !sim.frame_constraints().unwrap().contacts.is_empty() || a.contact_dissipated > 0.0;
    }
    assert!(touched, "the bodies never met");
    // Mechanical energy may move by the integration error between frames, never by more.
    assert!(worst_rise < 1e-5 * e0, "energy rose by {worst_rise:e} J of {e0} J");
    // They bounced apart: the left body now moves slower than the mean velocity, or backwards.
    let v = sim.frame_velocities();
    let left_vx = v[..model.bodies[1].vertex_start].iter().map(|v| v.x).sum::<f64>() / model.bodies[1].vertex_start as f64;
    assert!(left_vx < 2.0 - 0.5, "the left body still moves at {left_vx} m/s");
}

#[test]
fn a_stack_on_the_floor_never_interpenetrates_and_comes_to_rest() {
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    let edge = 0.1;
    for k in 0..3 {
        // Each cube turned by about 30° about z from the one below, dropped from 2 cm above it.
        let mut m = block([edge; 3], [1, 1, 1], Vec3::zeros());
        let turn = nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), 0.5 * k as f64);
        m.vertex_x.iter_mut().for_each(|p| *p = turn * *p + Vec3::new(0.0, 0.0, 0.06 + 0.12 * k as f64));
        b.add_body(&format!("cube {k}"), m, material(200.0)).unwrap();
    }
    b.add_plane([0.0; 3], [0.0, 0.0, 1.0], ContactMaterial { static_friction: 0.5, kinetic_friction: 0.5, restitution: 0.0 }).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let mut sim = Simulator::new(model.clone(), IntegratorKind::Rkf45, Tolerances { rtol: 1e-4, ..Default::default() }).unwrap();
    let fps = 40.0;
    for k in 1..=(3.0 * fps) as usize {
        let t = k as f64 / fps;
        sim.advance_to(t).unwrap();
        let x = sim.frame_positions();
        assert_eq!(intersections(&model, x), 0, "surfaces intersect at t = {t} s");
        if t >= 1.0 {
            // Landed: each cube's bottom stays a cube's height above the one below (a thickness
            // of 1e-4 of the model's size apart, squeezed by well under a millimetre).
            for (level, body) in model.bodies.iter().enumerate() {
                let lowest = x[body.vertex_start..body.vertex_start + body.vertex_count].iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
                assert!((lowest - level as f64 * edge).abs() < 1e-3, "t = {t} s: cube {level}'s bottom is at z = {lowest}");
            }
        }
    }
    // At rest: no vertex moves faster than 1 cm/s (the landing speeds were about 1 m/s).
    let speed = sim.frame_velocities().iter().map(|v| v.norm()).fold(0.0, f64::max);
    assert!(speed < 1e-2, "still moving at {speed} m/s after 3 s");
    // Contacts do not add energy overall: what they took stays positive.
    assert!(sim.audit().contact_dissipated > 0.0, "{:?}", sim.audit());
}

#[test]
fn bodies_that_start_intersecting_are_reported_by_name() {
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    let first = b.add_body("first", block([0.2; 3], [1, 1, 1], Vec3::zeros()), material(0.0)).unwrap();
    let second = b.add_body("second", block([0.2; 3], [1, 1, 1], Vec3::new(0.1, 0.05, 0.02)), material(0.0)).unwrap();
    let err = b.clone().finalize().unwrap_err().to_string();
    assert!(err.contains("'first'") && err.contains("'second'") && err.contains("triangle"), "{err}");
    // With their collisions switched off the same scene builds.
    b.disable_collision(first, second).unwrap();
    assert!(b.finalize().is_ok());
}

#[test]
fn an_obstacle_spike_does_not_pierce_a_falling_cube() {
    // A four-sided spike, its apex under a face of the cube (not under a vertex): only the
    // obstacle's vertex and edges against the cube's faces and edges can stop it.
    let spike_vertices = vec![
        Vec3::new(-0.1, -0.1, 0.0),
        Vec3::new(0.1, -0.1, 0.0),
        Vec3::new(0.1, 0.1, 0.0),
        Vec3::new(-0.1, 0.1, 0.0),
        Vec3::new(0.0, 0.0, 0.15),
    ];
    let spike_faces = vec![[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]];
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    b.add_body("cube", block([0.1; 3], [1, 1, 1], Vec3::new(0.021, 0.013, 0.25)), material(200.0)).unwrap();
    let contact = ContactMaterial { static_friction: 0.5, kinetic_friction: 0.5, restitution: 0.0 };
    b.add_obstacle(spike_vertices.clone(), spike_faces.clone(), contact).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let n = model.vertex_count();
    let mut sim = Simulator::new(model.clone(), IntegratorKind::Rkf45, Tolerances { rtol: 1e-5, ..Default::default() }).unwrap();
    let (mut faces, mut group) =
        (model.collision.surfaces.surfaces[0].faces.clone(), vec![0; model.collision.surfaces.surfaces[0].faces.len()]);
    faces.extend(spike_faces.iter().map(|f| f.map(|i| i + n)));
    group.extend([1; 4]);
    let mut lowest_apex_gap = f64::INFINITY;
    for k in 1..=40 {
        sim.advance_to(k as f64 / 100.0).unwrap();
        let mut x = sim.frame_positions().to_vec();
        x.extend_from_slice(&spike_vertices);
        let hits = intersecting_triangles(&x, &faces, &group, |g, h| g != h);
        assert!(hits.is_empty(), "the spike pierces the cube at t = {} s: {hits:?}", k as f64 / 100.0);
        lowest_apex_gap = lowest_apex_gap.min(x[..n].iter().map(|p| p.z).fold(f64::INFINITY, f64::min) - 0.15);
    }
    // It did land on the apex (the cube's bottom came down to it), not beside it.
    assert!(lowest_apex_gap < 1e-3, "the cube never reached the apex: {lowest_apex_gap}");
}

#[test]
fn a_prescribed_plate_lifting_a_cube_closes_the_energy_audit() {
    // The plate's vertices follow their path; the cube rests on it through contacts between the
    // two surfaces, some of them on the plate's (prescribed) vertices. The path's work is what
    // its reactions do, the contacts' what they do: counted once each, the balance closes.
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    let plate = b.add_body("plate", block([0.4, 0.4, 0.05], [2, 2, 1], Vec3::new(0.0, 0.0, -0.025)), material(50.0)).unwrap();
    b.add_body("cube", block([0.1; 3], [1, 1, 1], Vec3::new(0.0, 0.0, 0.051)), material(50.0)).unwrap();
    let plate_vertices: Vec<VertexId> = (0..18).map(|i| b.global_vertex(plate, i).unwrap()).collect();
    let lift =
        Keyframes::new(&[(0.0, Vec3::zeros()), (0.6, Vec3::zeros()), (1.2, Vec3::new(0.0, 0.0, 0.05))], Interpolation::Smooth, "lift")
            .unwrap();
    b.prescribe(&plate_vertices, Motion::Displacement(lift)).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let mut sim = Simulator::new(model.clone(), IntegratorKind::Rkf45, Tolerances { rtol: 1e-6, ..Default::default() }).unwrap();
    let start = sim.audit().total;
    sim.advance_to(1.2).unwrap();
    let a = sim.audit();
    // Work of the path: lifting the cube (about 9.8 N over 5 cm), plus its kinetic energy.
    assert!(a.prescribed_work > 0.4, "the plate did {} J of work", a.prescribed_work);
    // The balance moves only by the integration error, a few rtol (1e-6) of the energy exchanged
    // per unit time; counting the contacts' work on the plate twice would move it by the cube's
    // lift, m g h = 0.49 J (it did before the reactions left the contact force out).
    let exchanged = a.prescribed_work.abs() + a.dissipated + a.contact_dissipated.abs();
    let drift = a.total - start;
    assert!(drift.abs() < 1e-4 * exchanged, "the balance drifted by {drift:e} J of {exchanged} J: {a:?}");
    let cube_bottom = sim.frame_positions()[model.bodies[1].vertex_start..].iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    assert!((cube_bottom - 0.05).abs() < 2e-3, "the cube's bottom is at {cube_bottom} m");
}
