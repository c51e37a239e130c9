//! One step of an embedded explicit Runge–Kutta pair, with the error norm of Hairer, Nørsett &
//! Wanner: `‖e‖ = sqrt(mean((e_i / (atol + rtol · max(|y_i|, |y_new_i|)))²))`.

use super::StageFailure;
use super::{ButcherTableau, Tolerances};

/// A first-order system y' = f(t, y).
pub trait OdeSystem {
    /// Length of y.
    fn dim(&self) -> usize;
    /// Components of y that enter the error norm: the first `error_dim()`.
    fn error_dim(&self) -> usize;
    /// Writes f(t, y) into `dy`, or says why y is not admissible.
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), StageFailure>;
}

/// Result of one attempted step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepOutcome {
    /// The step passed the error test; the new solution and its derivative are in
    /// [`EmbeddedRk::y_new`] and [`EmbeddedRk::f_new`].
    Accepted {
        /// Scaled error norm (≤ 1).
        error_norm: f64,
    },
    /// The error test failed.
    Rejected {
        /// Scaled error norm (> 1).
        error_norm: f64,
    },
    /// A stage was not admissible (an inverted tet, a non-finite value).
    StageFailed(StageFailure),
}

/// Stage storage of an embedded RK method; allocated once, reused by every step.
pub struct EmbeddedRk {
    /// The method.
    pub tableau: &'static ButcherTableau,
    k: Vec<Vec<f64>>,
    y_stage: Vec<f64>,
    /// Solution at the end of the last attempted step.
    pub y_new: Vec<f64>,
    /// Derivative at `y_new` (valid after an accepted step).
    pub f_new: Vec<f64>,
}

impl EmbeddedRk {
    /// Allocates storage for a system of dimension `dim`.
    pub fn new(tableau: &'static ButcherTableau, dim: usize) -> Self {
        EmbeddedRk {
            tableau,
            k: vec![vec![0.0; dim]; tableau.stages()],
            y_stage: vec![0.0; dim],
            y_new: vec![0.0; dim],
            f_new: vec![0.0; dim],
        }
    }

    /// Attempts a step of size `h` from `(t, y)` with `f0 = f(t, y)`. With `check_error` false
    /// (fixed steps) the error test is skipped.
    #[allow(clippy::too_many_arguments)] // the step's inputs, passed as arguments as in the engine's style
    pub fn attempt<S: OdeSystem>(
        &mut self,
        sys: &mut S,
        t: f64,
        y: &[f64],
        f0: &[f64],
        h: f64,
        tol: &Tolerances,
        check_error: bool,
    ) -> StepOutcome {
        let tab = self.tableau;
        let s = tab.stages();
        self.k[0].copy_from_slice(f0);
        for i in 1..s {
            let (done, rest) = self.k.split_at_mut(i);
            combine(&mut self.y_stage, y, h, tab.a[i], done);
            if let Err(failure) = sys.rhs(t + tab.c[i] * h, &self.y_stage, &mut rest[0]) {
                return StepOutcome::StageFailed(failure);
            }
        }
        if tab.fsal {
            // The last stage was evaluated at y + h Σ b_j k_j: it is the new solution.
            self.y_new.copy_from_slice(&self.y_stage);
        } else {
            combine(&mut self.y_new, y, h, tab.b, &self.k);
        }
        let error_norm = if check_error { self.error_norm(sys.error_dim(), y, h, tol) } else { 0.0 };
        if error_norm > 1.0 {
            return StepOutcome::Rejected { error_norm };
        }
        if tab.fsal {
            self.f_new.copy_from_slice(&self.k[s - 1]);
        } else if let Err(failure) = sys.rhs(t + h, &self.y_new, &mut self.f_new) {
            return StepOutcome::StageFailed(failure);
        }
        StepOutcome::Accepted { error_norm }
    }

    /// The step's scaled error norm (the stages' storage for y is free by now: it holds the
    /// error estimate's sum).
    fn error_norm(&mut self, dim: usize, y: &[f64], h: f64, tol: &Tolerances) -> f64 {
        let e = &mut self.y_stage[..dim];
        weighted_sum(e, self.tableau.e, &self.k);
        let mut sum = 0.0;
        for ((e, y0), y1) in e.iter().zip(&y[..dim]).zip(&self.y_new[..dim]) {
            let scale = tol.atol + tol.rtol * y0.abs().max(y1.abs());
            sum += (h * e / scale).powi(2);
        }
        (sum / dim.max(1) as f64).sqrt()
    }

    /// Scratch vectors (for the starting-step estimate).
    pub(crate) fn scratch(&mut self) -> (&mut [f64], &mut [f64]) {
        let (first, rest) = self.k.split_at_mut(1);
        (&mut first[0], &mut rest[0])
    }
}

/// `out = Σ_j w_j k_j`, each component summed from zero in the order of j, as a loop per
/// component would, but a whole vector at a time, so that it vectorizes (the stages' sums were
/// a sixth of a small mesh's step in the loop per component).
fn weighted_sum(out: &mut [f64], weights: &[f64], k: &[Vec<f64>]) {
    out.iter_mut().for_each(|o| *o = 0.0);
    for (&w, kj) in weights.iter().zip(k) {
        for (o, &x) in out.iter_mut().zip(kj) {
            *o += w * x;
        }
    }
}

/// `out = y + h Σ_j w_j k_j` (see [`weighted_sum`]).
fn combine(out: &mut [f64], y: &[f64], h: f64, weights: &[f64], k: &[Vec<f64>]) {
    weighted_sum(out, weights, k);
    for (o, &y) in out.iter_mut().zip(y) {
        *o = y + h * *o;
    }
}

/// Starting step size (Hairer, Nørsett & Wanner, "Solving ODEs I", II.4): balances the first
/// derivative against a finite-difference estimate of the second.
pub fn initial_step<S: OdeSystem>(sys: &mut S, rk: &mut EmbeddedRk, t: f64, y: &[f64], f0: &[f64], tol: &Tolerances) -> f64 {
    let order = rk.tableau.error_order;
    initial_step_of_order(sys, rk, t, y, f0, tol, order)
}

/// [`initial_step`] for a method whose error estimate has order `order` (rk only lends its
/// scratch).
pub fn initial_step_of_order<S: OdeSystem>(
    sys: &mut S,
    rk: &mut EmbeddedRk,
    t: f64,
    y: &[f64],
    f0: &[f64],
    tol: &Tolerances,
    order: u32,
) -> f64 {
    let dim = sys.error_dim();
    let scale = |m: usize| tol.atol + tol.rtol * y[m].abs();
    let rms = |v: &dyn Fn(usize) -> f64| ((0..dim).map(|m| (v(m) / scale(m)).powi(2)).sum::<f64>() / dim.max(1) as f64).sqrt();
    let d0 = rms(&|m| y[m]);
    let d1 = rms(&|m| f0[m]);
    let h0 = if d0 < 1e-5 || d1 < 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
    let order = order as f64;
    let (y1, f1) = rk.scratch();
    for m in 0..y.len() {
        y1[m] = y[m] + h0 * f0[m];
    }
    if sys.rhs(t + h0, y1, f1).is_err() {
        return 0.1 * h0;
    }
    let d2 = ((0..dim).map(|m| ((f1[m] - f0[m]) / scale(m)).powi(2)).sum::<f64>() / dim.max(1) as f64).sqrt() / h0;
    let h1 = if d1.max(d2) <= 1e-15 { (h0 * 1e-3).max(1e-6) } else { (0.01 / d1.max(d2)).powf(1.0 / (order + 1.0)) };
    (100.0 * h0).min(h1)
}
