//! Conservation laws where they must hold, and the energy audit.
//!
//! With no external force, the discrete equations conserve linear and angular momentum exactly
//! (elastic and viscous forces are internal: they sum to zero and their torques cancel), so any
//! drift comes from the integrator's local errors and scales with its tolerance. Energy is
//! conserved by the equations but not by RK methods: its drift is bounded by the accumulated
//! local error, O(rtol · energy) for a run of a few characteristic periods.

use crate::common;

use std::sync::Arc;

use gelatina::{IntegratorKind, Material, ModelBuilder, Simulator, Tolerances};

fn free_box(material: Material) -> Arc<gelatina::Model> {
    let mut b = ModelBuilder::new([0.0; 3]);
    let body = b.add_body("box", common::small_box(), material).unwrap();
    b.set_initial_motion(body, [0.4, -0.2, 0.3], [1.0, 2.0, -3.0]).unwrap();
    Arc::new(b.finalize().unwrap())
}

#[test]
fn free_body_keeps_momentum_and_keeps_spinning_with_viscosity() {
    let material = common::torus_material().with_viscosity(20.0, 10.0).unwrap();
    let model = free_box(material);
    let rtol = 1e-7;
    let tol = Tolerances { rtol, atol: 1e-10, ..Default::default() };
    let mut sim = Simulator::new(model.clone(), IntegratorKind::Dopri5, tol).unwrap();
    sim.advance_to(0.0).unwrap();
    let (p0, l0) = (model.linear_momentum(sim.frame_velocities()), model.angular_momentum(sim.frame_positions(), sim.frame_velocities()));
    let k0 = sim.audit().kinetic;
    sim.advance_to(2.0).unwrap();
    let (p1, l1) = (model.linear_momentum(sim.frame_velocities()), model.angular_momentum(sim.frame_positions(), sim.frame_velocities()));
    // Relative error of the order of the tolerance (a factor 100 for accumulation over steps).
    assert!((p1 - p0).norm() <= 100.0 * rtol * p0.norm(), "linear momentum {p0} -> {p1}");
    assert!((l1 - l0).norm() <= 100.0 * rtol * l0.norm(), "angular momentum {l0} -> {l1}");
    // Viscosity dissipated the initial wobble only: the rigid spin survives.
    let audit = sim.audit();
    assert!(audit.dissipated >= 0.0);
    assert!(audit.kinetic > 0.9 * k0, "kinetic {k0} -> {}", audit.kinetic);
}

#[test]
fn energy_audit_drift_is_bounded_by_the_tolerance() {
    // No viscosity: total = K + U + G is conserved by the equations.
    for kind in [IntegratorKind::Rkf45, IntegratorKind::Dopri5] {
        for rtol in [1e-5, 1e-7] {
            let model = common::hanging_torus(common::torus_material());
            let tol = Tolerances { rtol, atol: rtol * 1e-3, ..Default::default() };
            let mut sim = Simulator::new(model, kind, tol).unwrap();
            sim.advance_to(0.0).unwrap();
            let e0 = sim.audit().total;
            let mut scale: f64 = 0.0;
            let mut drift: f64 = 0.0;
            for frame in 1..=60 {
                sim.advance_to(frame as f64 / 60.0).unwrap();
                let a = sim.audit();
                scale = scale.max(a.kinetic + a.elastic);
                drift = drift.max((a.total - e0).abs());
            }
            assert!(scale > 1.0, "the torus should fall and swing");
            // Bound: 100 × rtol × the energy exchanged (accumulated local errors over the steps).
            assert!(drift <= 100.0 * rtol * scale, "{kind:?} rtol {rtol}: drift {drift} J of {scale} J");
        }
    }
}

#[test]
fn with_viscosity_the_dissipated_energy_is_positive_and_the_balance_closes() {
    let material = common::torus_material().with_viscosity(1000.0, 1000.0).unwrap();
    let model = common::hanging_torus(material);
    let rtol = 1e-7;
    let mut sim = Simulator::new(model, IntegratorKind::Dopri5, Tolerances { rtol, atol: 1e-10, ..Default::default() }).unwrap();
    sim.advance_to(0.0).unwrap();
    let e0 = sim.audit().total;
    let mut previous = 0.0;
    let mut scale: f64 = 0.0;
    for frame in 1..=60 {
        sim.advance_to(frame as f64 / 60.0).unwrap();
        let a = sim.audit();
        assert!(a.dissipated >= previous - 1e-12, "dissipated energy must not decrease");
        previous = a.dissipated;
        scale = scale.max(a.kinetic + a.elastic + a.dissipated);
        assert!((a.total - e0).abs() <= 100.0 * rtol * scale, "frame {frame}: balance off by {}", a.total - e0);
    }
    assert!(previous > 0.01 * scale, "viscosity should dissipate a visible share: {previous} of {scale}");
}
