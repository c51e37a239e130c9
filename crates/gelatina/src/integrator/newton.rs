//! Newton's method on an incremental potential (docs/physics.md §8.4): direction from the
//! projected Hessian, a step bounded first by the potential's domain (no inverted barrier tet,
//! no vertex through a collider), then backtracking until Armijo's sufficient decrease holds.
//! It stops when the change of an iteration, measured in the caller's per-unknown scales (from
//! its error tolerances) by a root mean square, falls below 1 — the norm the error test uses.
//!
//! The factorized matrix is kept between iterations, stages and steps and reused (a chord
//! iteration: only the gradient is evaluated) while the iteration still contracts fast; it is
//! assembled and factorized anew when a reused one gives no descent, needs a line-search cut,
//! or contracts slower than [`CHORD_MAX_CONTRACTION`] — the assembly with its projections and
//! the factorization are most of an iteration's cost.

use std::time::Instant;

use super::newton_matrix::NewtonMatrix;
use super::StageFailure;
use crate::Vec3;

/// Armijo's constant: a step is accepted when Φ falls by at least this fraction of the
/// decrease the linear model predicts.
const ARMIJO: f64 = 1e-4;
/// The line search halves the step at most this many times.
const MAX_HALVINGS: u32 = 40;
/// A step bounded by the domain goes this fraction of the way to its boundary (the barrier
/// then keeps the iterate strictly inside).
const DOMAIN_FRACTION: f64 = 0.9;
/// Differences of Φ smaller than this fraction of the magnitude of its terms are rounding (≈ 50
/// ulps: the terms of an energy density cancel to much less than themselves, and thousands of
/// them are summed): a full step whose predicted decrease is below it is taken without the
/// Armijo test, which could not tell it from noise (near the minimum Newton converges
/// quadratically without one).
const ROUNDING_RELATIVE: f64 = 1e-14;

/// A reused matrix is replaced when an iteration shrinks the step by less than this factor.
pub const CHORD_MAX_CONTRACTION: f64 = 0.3;

/// A potential whose minimizer is the next state of a step or stage.
pub trait IncrementalPotential {
    /// Φ(x) for positions `x` [m] of every vertex (shape (vertex_count, 3)); a failure where x
    /// is outside Φ's domain.
    fn value(&mut self, x: &[Vec3]) -> Result<f64, StageFailure>;
    /// Φ(x), its gradient over the free unknowns (layout of [`NewtonMatrix`]) and Newton's
    /// matrix (the Hessian with every part projected to be positive semi-definite).
    fn gradient_hessian(&mut self, x: &[Vec3], gradient: &mut [f64], matrix: &mut NewtonMatrix) -> Result<f64, StageFailure>;
    /// Φ(x) and its gradient only (for iterations that reuse a factorized matrix).
    fn gradient(&mut self, x: &[Vec3], gradient: &mut [f64], matrix: &NewtonMatrix) -> Result<f64, StageFailure>;
    /// The sum of the magnitudes of Φ's terms at the last [`IncrementalPotential::gradient_hessian`]
    /// (what sets Φ's rounding error).
    fn magnitude(&self) -> f64;
    /// The largest α ≤ 1 such that `x + s dx` stays inside Φ's domain for every s < α, by a
    /// conservative bound (1 where nothing bounds it).
    fn step_bound(&mut self, x: &[Vec3], dx: &[Vec3]) -> f64;
}

/// How hard Newton tries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonSettings {
    /// The iteration stops when the change of an iteration is below this fraction of the step's
    /// error tolerance, in the error test's norm (see the caller).
    pub tolerance: f64,
    /// A stage whose Newton iteration has not converged after this many iterations fails (the
    /// step is retried smaller).
    pub max_iterations: u32,
}

/// Default [`NewtonSettings::tolerance`].
pub const NEWTON_TOLERANCE: f64 = 0.01;
/// Default [`NewtonSettings::max_iterations`].
pub const NEWTON_MAX_ITERATIONS: u32 = 100;

impl Default for NewtonSettings {
    fn default() -> Self {
        NewtonSettings { tolerance: NEWTON_TOLERANCE, max_iterations: NEWTON_MAX_ITERATIONS }
    }
}

impl NewtonSettings {
    /// Checks the tolerance in (0, 1] and at least one iteration.
    pub fn validate(&self) -> crate::error::Result<()> {
        if !(self.tolerance > 0.0 && self.tolerance <= 1.0) {
            return Err(crate::error::GelatinaError::InvalidArgument(format!(
                "newton_tolerance = {} is invalid: use a fraction in (0, 1] of the step's error tolerance",
                self.tolerance
            )));
        }
        if self.max_iterations == 0 {
            return Err(crate::error::GelatinaError::InvalidArgument("newton_max_iterations = 0 is invalid: use at least 1".into()));
        }
        Ok(())
    }
}

/// Where Newton's time went, summed over a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NewtonStats {
    /// Newton iterations.
    pub iterations: u64,
    /// Halvings of the line search.
    pub line_search_cuts: u64,
    /// Assemblies and factorizations of Newton's matrix (the other iterations reused one).
    pub factorizations: u64,
    /// Seconds assembling gradients and matrices (with the PSD projections).
    pub assembly_seconds: f64,
    /// Seconds factorizing (or preparing the preconditioner).
    pub factor_seconds: f64,
    /// Seconds in triangular solves or PCG.
    pub solve_seconds: f64,
    /// Seconds evaluating Φ in line searches.
    pub line_search_seconds: f64,
}

/// Newton's scratch, sized once.
pub struct NewtonWorkspace {
    gradient: Vec<f64>,
    direction: Vec<f64>,
    dx: Vec<Vec3>,
    trial: Vec<Vec3>,
    /// Whether the matrix holds a factorization that later iterations may reuse. The caller
    /// clears it when the potential changes in kind (a static solve after steps, another model).
    pub factor_ready: bool,
}

impl NewtonWorkspace {
    /// Scratch for `vertex_count` vertices of which `unknowns / 3` are free.
    pub fn new(vertex_count: usize, unknowns: usize) -> Self {
        NewtonWorkspace {
            gradient: vec![0.0; unknowns],
            direction: vec![0.0; unknowns],
            dx: vec![Vec3::zeros(); vertex_count],
            trial: vec![Vec3::zeros(); vertex_count],
            factor_ready: false,
        }
    }
}

/// Minimizes `potential` from `x` (overwritten by the minimizer); returns the iterations used.
/// Converged when an iteration's change `d` has `sqrt(mean((d_k / scale_k)²)) ≤ 1` over the
/// unknowns, `scale` [m] in the layout of [`NewtonMatrix`] (with a reused matrix, the change
/// bounds the error only once the contraction is known to be fast).
pub fn minimize(
    potential: &mut impl IncrementalPotential,
    matrix: &mut NewtonMatrix,
    ws: &mut NewtonWorkspace,
    x: &mut [Vec3],
    scale: &[f64],
    max_iterations: u32,
    stats: &mut NewtonStats,
) -> Result<u32, StageFailure> {
    let mut refresh = !ws.factor_ready;
    let mut previous: Option<f64> = None;
    let mut iteration = 0;
    while iteration < max_iterations {
        iteration += 1;
        stats.iterations += 1;
        let fresh = refresh || !ws.factor_ready;
        let start = Instant::now();
        let phi = if fresh {
            ws.factor_ready = false;
            let phi = potential.gradient_hessian(x, &mut ws.gradient, matrix)?;
            let assembled = Instant::now();
            stats.assembly_seconds += (assembled - start).as_secs_f64();
            matrix.factorize().map_err(|_| StageFailure::LinearSolve)?;
            stats.factor_seconds += assembled.elapsed().as_secs_f64();
            stats.factorizations += 1;
            ws.factor_ready = true;
            refresh = false;
            phi
        } else {
            let phi = potential.gradient(x, &mut ws.gradient, matrix)?;
            stats.assembly_seconds += start.elapsed().as_secs_f64();
            phi
        };
        let solving = Instant::now();
        for (d, g) in ws.direction.iter_mut().zip(&ws.gradient) {
            *d = -g;
        }
        matrix.solve_in_place(&mut ws.direction).map_err(|_| StageFailure::LinearSolve)?;
        stats.solve_seconds += solving.elapsed().as_secs_f64();
        let decrease: f64 = -ws.gradient.iter().zip(&ws.direction).map(|(g, d)| g * d).sum::<f64>();
        if !decrease.is_finite() {
            if fresh {
                return Err(StageFailure::NonFinite { vertex: None });
            }
            refresh = true;
            continue;
        }
        ws.dx.iter_mut().for_each(|d| *d = Vec3::zeros());
        for (k, &i) in matrix.free_vertices.iter().enumerate() {
            ws.dx[i] = Vec3::new(ws.direction[3 * k], ws.direction[3 * k + 1], ws.direction[3 * k + 2]);
        }
        let squares: f64 = ws.direction.iter().zip(scale).map(|(d, s)| (d / s).powi(2)).sum();
        let largest = (squares / ws.direction.len().max(1) as f64).sqrt();
        let contraction = previous.map(|p| if p > 0.0 { largest / p } else { 0.0 });
        previous = Some(largest);
        if !fresh && contraction.is_some_and(|c| c > CHORD_MAX_CONTRACTION) {
            // A reused matrix that converges this slowly costs more iterations than a new one.
            refresh = true;
        }
        let search = Instant::now();
        let bound = potential.step_bound(x, &ws.dx);
        let mut alpha = if bound < 1.0 { DOMAIN_FRACTION * bound } else { 1.0 };
        // With a reused matrix the step's size bounds the error once the contraction c is
        // known: the remaining error is at most c/(1 − c) of it.
        let error_bound = match (fresh, contraction) {
            (true, _) => largest,
            (false, Some(c)) if c < 1.0 => largest * (c / (1.0 - c)).max(1.0),
            (false, _) => f64::INFINITY,
        };
        let converged = error_bound <= 1.0 && alpha == 1.0;
        let skip_test = converged || decrease <= ROUNDING_RELATIVE * potential.magnitude();
        let mut accepted = false;
        for _ in 0..=MAX_HALVINGS {
            for ((t, xi), d) in ws.trial.iter_mut().zip(x.iter()).zip(&ws.dx) {
                *t = xi + d * alpha;
            }
            match potential.value(&ws.trial) {
                Ok(value) if skip_test || value <= phi - ARMIJO * alpha * decrease => {
                    accepted = true;
                    break;
                }
                Ok(_) | Err(StageFailure::Inverted { .. }) | Err(StageFailure::Penetrated { .. }) => {}
                Err(other) => return Err(other),
            }
            if !fresh {
                // A reused matrix's direction that needs cutting is not worth searching along.
                break;
            }
            alpha *= 0.5;
            stats.line_search_cuts += 1;
        }
        stats.line_search_seconds += search.elapsed().as_secs_f64();
        if !accepted {
            if !fresh {
                refresh = true;
                previous = None;
                continue;
            }
            return Err(StageFailure::NotConverged { iterations: iteration });
        }
        x.copy_from_slice(&ws.trial);
        if converged {
            return Ok(iteration);
        }
    }
    Err(StageFailure::NotConverged { iterations: max_iterations })
}

/// Whether the matrix's factor may be reused (the rest is scratch of one minimization).
impl crate::checkpoint::Persist for NewtonWorkspace {
    fn persist(&mut self, ar: &mut crate::checkpoint::Archive<'_>) -> crate::error::Result<()> {
        ar.item(&mut self.factor_ready)
    }
}

/// The counters, not the seconds (those belong to the process that measured them).
impl crate::checkpoint::Persist for NewtonStats {
    fn persist(&mut self, ar: &mut crate::checkpoint::Archive<'_>) -> crate::error::Result<()> {
        ar.item(&mut self.iterations)?;
        ar.item(&mut self.line_search_cuts)?;
        ar.item(&mut self.factorizations)
    }
}
