//! The implicit methods: their orders, error control, conservation, and what they guarantee
//! about inversion and colliders.

use crate::common;

use std::sync::Arc;

use gelatina::{IntegratorKind, ModelBuilder, Simulator, Tolerances, Vec3};

fn wobbling_box() -> Arc<gelatina::Model> {
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let body = b.add_body("box", common::small_box(), common::torus_material()).unwrap();
    b.pin(body, &[0, 3]).unwrap();
    // Contact between bodies is the barrier-contact solve's; these tests are about the methods.
    b.disable_collision(body, body).unwrap();
    Arc::new(b.finalize().unwrap())
}

fn positions_at(model: &Arc<gelatina::Model>, kind: IntegratorKind, tol: Tolerances, t: f64) -> Vec<Vec3> {
    let mut sim = Simulator::new(model.clone(), kind, tol).unwrap();
    sim.set_stop_time(t);
    sim.advance_to(t).unwrap_or_else(|e| panic!("{kind:?} {tol:?}: {e}"));
    sim.frame_positions().to_vec()
}

fn distance(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).norm_squared()).sum::<f64>().sqrt()
}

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
