//! A run restored from a checkpoint goes on bit for bit as the run that wrote it: the explicit
//! path with self-collision impulses and resting contact, and the implicit path with barrier
//! contact, friction and κ's adaptation (docs/reliability.md, "Resume").

use std::sync::Arc;

use gelatina::collision::ContactMaterial;
use gelatina::mesh::{torus, TorusParams};
use gelatina::{GelatinaError, IntegratorKind, Model, ModelBuilder, Simulator, Tolerances, Vec3};

use super::body_contact::{block, material};
use super::common::torus_material;

/// Frames per second of the comparisons.
const FPS: f64 = 30.0;

/// The paper's torus hanging from vertex 0, with its self-collision on: it stretches until its
/// sides meet (impulses, then resting contact).
fn colliding_torus() -> Arc<Model> {
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let body = b.add_body("torus", torus(&TorusParams::default()).unwrap(), torus_material()).unwrap();
    b.pin(body, &[0]).unwrap();
    Arc::new(b.finalize().unwrap())
}

/// Two cubes dropped on a floor with friction, the top one turned: barrier contact between the
/// bodies and with the plane.
fn cube_stack() -> Arc<Model> {
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    for k in 0..2 {
        let mut m = block([0.1; 3], [1, 1, 1], Vec3::zeros());
        let turn = nalgebra::Rotation3::from_axis_angle(&Vec3::z_axis(), 0.5 * k as f64);
        m.vertex_x.iter_mut().for_each(|p| *p = turn * *p + Vec3::new(0.0, 0.0, 0.06 + 0.12 * k as f64));
        b.add_body(&format!("cube {k}"), m, material(200.0)).unwrap();
    }
    b.add_plane([0.0; 3], [0.0, 0.0, 1.0], ContactMaterial { static_friction: 0.5, kinetic_friction: 0.5, restitution: 0.0 }).unwrap();
    Arc::new(b.finalize().unwrap())
}

/// The bits of every frame's positions and velocities from frame `from` to `to`, and the
/// checkpoint at frame `from` when asked.
fn frames(sim: &mut Simulator, from: usize, to: usize) -> Vec<u64> {
    let mut bits = Vec::new();
    for k in from + 1..=to {
        sim.advance_to(k as f64 / FPS).unwrap();
        // Reading the frame's reactions and contacts is part of a recorded frame.
        sim.frame_constraints().unwrap();
        let s = sim.frame_state();
        bits.extend(s.x.iter().chain(&s.v).flat_map(|p| p.iter().map(|c| c.to_bits())));
        bits.extend(sim.take_impulses().iter().flat_map(|(i, j)| [*i as u64, j.x.to_bits(), j.y.to_bits(), j.z.to_bits()]));
    }
    bits
}

fn assert_resumes_exactly(model: Arc<Model>, kind: IntegratorKind, tol: Tolerances, stop: usize, end: usize) {
    let mut whole = Simulator::new(model.clone(), kind, tol).unwrap();
    whole.set_stop_time(end as f64 / FPS);
    frames(&mut whole, 0, stop);
    let words = whole.checkpoint().unwrap();
    let reference = frames(&mut whole, stop, end);

    let mut resumed = Simulator::new(model, kind, tol).unwrap();
    resumed.set_stop_time(end as f64 / FPS);
    resumed.restore(&words).unwrap();
    // The restored state checkpoints to the same words.
    let again = resumed.checkpoint().unwrap();
    let first = words.iter().zip(&again).position(|(a, b)| a != b);
    assert!(
        first.is_none() && again.len() == words.len(),
        "{kind:?}: the restored state differs from the saved one at word {first:?} of {}",
        words.len()
    );
    let continued = frames(&mut resumed, stop, end);
    let first = reference.iter().zip(&continued).position(|(a, b)| a != b);
    assert_eq!(first, None, "{kind:?}: the resumed run departs from the uninterrupted one at word {first:?}");
    assert_eq!(whole.stats().steps, resumed.stats().steps);
}

#[test]
fn a_torus_meeting_itself_resumes_bit_for_bit() {
    let tol = Tolerances { rtol: 1e-4, atol: 1e-7, ..Default::default() };
    // The sides meet after about 0.9 s: stop before and within the contacts.
    for stop in [20, 32] {
        assert_resumes_exactly(colliding_torus(), IntegratorKind::Rkf45, tol, stop, 40);
    }
}

#[test]
fn a_cube_stack_under_implicit_steps_resumes_bit_for_bit() {
    let adaptive = Tolerances { rtol: 1e-3, atol: 1e-6, ..Default::default() };
    let fixed = Tolerances { fixed_step: Some(1.0 / FPS), ..Default::default() };
    assert_resumes_exactly(cube_stack(), IntegratorKind::TrBdf2, adaptive, 8, 20);
    assert_resumes_exactly(cube_stack(), IntegratorKind::Bdf2, fixed, 8, 20);
}

#[test]
fn a_checkpoint_of_another_run_is_refused_with_the_reason() {
    let tol = Tolerances { rtol: 1e-4, atol: 1e-7, ..Default::default() };
    let mut sim = Simulator::new(colliding_torus(), IntegratorKind::Rkf45, tol).unwrap();
    sim.advance_to(0.1).unwrap();
    let words = sim.checkpoint().unwrap();
    let other = Tolerances { rtol: 1e-5, ..tol };
    let mut refused = Simulator::new(colliding_torus(), IntegratorKind::Rkf45, other).unwrap();
    let err = refused.restore(&words).unwrap_err();
    assert!(matches!(&err, GelatinaError::Checkpoint(m) if m.contains("another run")), "{err}");
    let mut implicit = Simulator::new(cube_stack(), IntegratorKind::TrBdf2, tol).unwrap();
    assert!(matches!(implicit.restore(&words), Err(GelatinaError::Checkpoint(_))));
    for cut in [0, 1, 5, words.len() / 2, words.len() - 1] {
        let mut s = Simulator::new(colliding_torus(), IntegratorKind::Rkf45, tol).unwrap();
        assert!(matches!(s.restore(&words[..cut]), Err(GelatinaError::Checkpoint(_))), "cut at {cut}");
    }
}
