//! Barrier contact in implicit steps (docs/physics.md §9.4): between bodies, within one and
//! against obstacles' features, no surfaces ever intersect (exact triangle–triangle test at every
//! frame), momentum is kept where no collider acts, and stacks come to rest.

use std::sync::Arc;

use gelatina::collision::ContactMaterial;
use gelatina::{IntegratorKind, ModelBuilder, Simulator, Tolerances, Vec3};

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
