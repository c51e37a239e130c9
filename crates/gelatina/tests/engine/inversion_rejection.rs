//! A step whose stages would invert a tet is rejected and retried smaller, never accepted.

use std::sync::Arc;

use gelatina::mesh::single_tet;
use gelatina::{IntegratorKind, Material, Model, ModelBuilder, Simulator, State, Tolerances, Vec3};

/// One tet of `material`, its base pinned, its apex flying at the base at 40 m/s.
fn flying_apex(material: Material) -> (Arc<Model>, State) {
    let mut b = ModelBuilder::new([0.0; 3]);
    let body = b.add_body("tet", single_tet(1.0), material).unwrap();
    b.pin(body, &[0, 1, 2]).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let mut v = vec![Vec3::zeros(); 4];
    v[3] = Vec3::new(0.0, 0.0, -40.0);
    let state = State { t: 0.0, x: model.mesh.vertex_rest_x.clone(), v };
    (model, state)
}

#[test]
fn steps_that_invert_a_tet_are_rejected_and_the_run_goes_on() {
    for kind in [IntegratorKind::Rkf45, IntegratorKind::Dopri5] {
        // Only the volume barrier stops the apex short of inverting.
        let (model, state) = flying_apex(Material::liesenfeld_stolfi_from_young(1e5, 0.3, 1000.0).unwrap());
        // A loose tolerance lets the controller grow the step until a stage crosses zero volume.
        let tol = Tolerances { rtol: 0.5, atol: 1.0, ..Default::default() };
        let mut sim = Simulator::with_state(model.clone(), kind, tol, &state).unwrap();
        let mut lowest = f64::INFINITY;
        for k in 1..=200 {
            sim.advance_to(k as f64 * 1e-3).unwrap();
            let x = sim.frame_positions();
            assert!(x[3].z > 0.0, "{kind:?}: frame {k}: the apex crossed the base (z = {})", x[3].z);
            lowest = lowest.min(x[3].z);
        }
        let stats = sim.stats();
        assert!(stats.rejected_stage > 0, "{kind:?}: no step was rejected for inverting ({stats:?})");
        assert!(lowest < 0.5, "{kind:?}: the apex should be driven deep towards the base ({lowest})");
    }
}

/// Stable neo-Hookean is defined through zero volume: the same apex flies through the base, the
/// tet inverts, and the run goes on (no step is rejected for it), recovering its volume.
#[test]
fn a_stable_neo_hookean_tet_may_invert_and_recover() {
    let (model, state) = flying_apex(Material::stable_neo_hookean_from_young(1e5, 0.3, 1000.0).unwrap());
    let mut sim = Simulator::with_state(model.clone(), IntegratorKind::Dopri5, Tolerances::default(), &state).unwrap();
    let (mut inverted_frames, mut upright_after) = (0, false);
    for k in 1..=200 {
        sim.advance_to(k as f64 * 1e-3).unwrap();
        let inverted = gelatina::force::inverted_tet_count(&model.elastic, sim.frame_positions());
        inverted_frames += inverted;
        upright_after |= inverted_frames > 0 && inverted == 0;
    }
    assert!(inverted_frames > 0, "the apex should pass through the base");
    assert!(upright_after, "the tet should come back upright");
    assert_eq!(sim.stats().rejected_stage, 0, "no stage is rejected for inverting a stable neo-Hookean tet");
}
