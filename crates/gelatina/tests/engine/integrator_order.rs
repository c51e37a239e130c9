//! The integrators converge at their order: fixed steps for the order itself, adaptive steps for
//! tolerance proportionality.

use crate::common;

use gelatina::{IntegratorKind, Tolerances};

use common::{distance, positions_at, wobbling_box};

#[test]
fn fixed_step_error_falls_at_the_method_order() {
    let model = wobbling_box();
    let t = 0.2;
    for (kind, order) in [(IntegratorKind::Rkf45, 4.0), (IntegratorKind::Dopri5, 5.0)] {
        let reference = positions_at(&model, IntegratorKind::Dopri5, Tolerances { fixed_step: Some(t / 4096.0), ..Default::default() }, t);
        let err = |steps: f64| {
            distance(&positions_at(&model, kind, Tolerances { fixed_step: Some(t / steps), ..Default::default() }, t), &reference)
        };
        let (e1, e2) = (err(128.0), err(256.0));
        let observed = (e1 / e2).log2();
        // Asymptotic order within ±0.5.
        assert!((observed - order).abs() < 0.5, "{kind:?}: observed order {observed} ({e1:e} -> {e2:e})");
    }
}

#[test]
fn adaptive_error_is_proportional_to_the_tolerance() {
    let model = wobbling_box();
    let t = 0.5;
    for kind in [IntegratorKind::Rkf45, IntegratorKind::Dopri5] {
        let reference = positions_at(&model, IntegratorKind::Dopri5, Tolerances { rtol: 1e-12, atol: 1e-14, ..Default::default() }, t);
        let err =
            |rtol: f64| distance(&positions_at(&model, kind, Tolerances { rtol, atol: rtol * 1e-3, ..Default::default() }, t), &reference);
        let (e1, e2) = (err(1e-5), err(1e-7));
        // Global error ∝ tol^p with p near 1 for error-per-step control (≈ order/(order+1) at worst).
        let slope = (e1 / e2).log10() / 2.0;
        assert!(slope > 0.6 && slope < 1.4, "{kind:?}: error {e1:e} -> {e2:e}, slope {slope}");
    }
}
