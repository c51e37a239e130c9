//! Stable neo-Hookean (Smith, de Goes & Kim, "Stable Neo-Hookean Flesh Simulation", 2018).
//!
//! ψ = μ'/2 (I_C − 3) + λ'/2 (J − a)² − μ'/2 ln((I_C + 1)/4) − λ'/2 (1 − a)²,
//! with I_C = tr CᵀC, J = det C, a = 1 + 3μ'/(4λ'). The two constants make ψ(I) = 0 without
//! changing the stress. With μ' = 4μ/3 and λ' = λ + 5μ/6 the small-strain limit is linear
//! elasticity with Lamé parameters (λ, μ). Defined (and smooth) for inverted tets.
//! P = μ'(1 − 1/(I_C + 1)) C + λ'(J − a) cof(C).

use super::stress_derivative::{cofactor_differential, from_differential, Mat9};
use super::{cofactor, Hyperelastic};
use crate::error::{GelatinaError, Result};
use crate::lanes::{LaneHyperelastic, LaneMat3, Lanes, SpatialStress, StressDifferential};
use crate::Mat3;
use pulp::Simd;

/// Stable neo-Hookean, stored in the paper's reparameterized constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StableNeoHookean {
    /// Small-strain shear modulus μ [Pa].
    pub mu: f64,
    /// Small-strain Lamé λ [Pa].
    pub lambda: f64,
    mu_s: f64,
    lambda_s: f64,
    a: f64,
}

impl StableNeoHookean {
    /// From the small-strain Lamé parameters λ, μ [Pa].
    pub fn from_lame(lambda: f64, mu: f64) -> Result<Self> {
        if !(mu.is_finite() && mu > 0.0) {
            return Err(GelatinaError::Material { name: "mu", value: mu, allowed: "a finite shear modulus greater than zero" });
        }
        let lambda_s = lambda + 5.0 * mu / 6.0;
        if !(lambda.is_finite() && lambda_s > 0.0) {
            return Err(GelatinaError::Material {
                name: "lambda",
                value: lambda,
                allowed: "a finite value with lambda + 5 mu / 6 > 0 (Poisson's ratio above about -0.25)",
            });
        }
        let mu_s = 4.0 * mu / 3.0;
        Ok(StableNeoHookean { mu, lambda, mu_s, lambda_s, a: 1.0 + 3.0 * mu_s / (4.0 * lambda_s) })
    }
}

impl Hyperelastic for StableNeoHookean {
    #[inline]
    fn energy_density(&self, c: &Mat3) -> f64 {
        let ic = c.norm_squared();
        let j = c.determinant();
        0.5 * self.mu_s * (ic - 3.0) + 0.5 * self.lambda_s * ((j - self.a).powi(2) - (1.0 - self.a).powi(2))
            - 0.5 * self.mu_s * ((ic + 1.0) / 4.0).ln()
    }

    #[inline]
    fn stress_with_cofactor(&self, c: &Mat3, cof: &Mat3, j: f64) -> Mat3 {
        let ic = c.norm_squared();
        c * (self.mu_s * (1.0 - 1.0 / (ic + 1.0))) + cof * (self.lambda_s * (j - self.a))
    }

    fn stress_derivative(&self, c: &Mat3) -> Mat9 {
        // dP = μ'(1 − 1/(I_C + 1)) dC + 2μ'(C : dC)/(I_C + 1)² C + λ'(cof : dC) cof + λ'(J − a) d cof.
        let cof = cofactor(c);
        let j = c.column(0).dot(&cof.column(0));
        let ic = c.norm_squared();
        let shear = self.mu_s * (1.0 - 1.0 / (ic + 1.0));
        let shear_rate = 2.0 * self.mu_s / (ic + 1.0).powi(2);
        let volume = self.lambda_s * (j - self.a);
        from_differential(|dc| {
            dc * shear + c * (shear_rate * c.dot(dc)) + cof * (self.lambda_s * cof.dot(dc)) + cofactor_differential(c, dc) * volume
        })
    }
}

impl LaneHyperelastic for StableNeoHookean {
    #[inline(always)]
    fn energy_lanes<S: Simd>(&self, b: &LaneMat3<S>, j: Lanes<S>) -> Lanes<S> {
        let ic = b.trace();
        // No SIMD logarithm: lane by lane.
        let log_term = ((ic + 1.0) / 4.0).map(f64::ln);
        let ja = j - self.a;
        (ic - 3.0) * (0.5 * self.mu_s) + (ja * ja - (1.0 - self.a).powi(2)) * (0.5 * self.lambda_s) - log_term * (0.5 * self.mu_s)
    }

    #[inline(always)]
    fn stress_lanes<S: Simd>(&self, b: &LaneMat3<S>, j: Lanes<S>) -> SpatialStress<S> {
        let one = Lanes::splat(j.simd(), 1.0);
        SpatialStress { k: None, k_iso: (one - one / (b.trace() + 1.0)) * self.mu_s, sigma: (j - self.a) * self.lambda_s }
    }

    #[inline(always)]
    fn stress_differential_lanes<S: Simd>(&self, c: &LaneMat3<S>, _cof: &LaneMat3<S>, j: Lanes<S>) -> StressDifferential<S> {
        // As `stress_derivative`: dP = μ'(1 − 1/(I_C + 1)) dC + 2μ'(C : dC)/(I_C + 1)² C
        // + λ'(cof : dC) cof + λ'(J − a) d cof.
        let one = Lanes::splat(j.simd(), 1.0);
        let ic_1 = c.dot(c) + 1.0;
        StressDifferential {
            right: LaneMat3::identity_times((one - one / ic_1) * self.mu_s),
            along_c: Some(one * (2.0 * self.mu_s) / (ic_1 * ic_1)),
            along_cofactor: Some(Lanes::splat(j.simd(), self.lambda_s)),
            cofactor_rate: Some((j - self.a) * self.lambda_s),
            mixed: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::test_support::*;

    fn model() -> StableNeoHookean {
        StableNeoHookean::from_lame(5.0e4, 2.0e4).unwrap()
    }

    #[test]
    fn stress_matches_central_differences_including_inverted() {
        let m = model();
        let mut r = rng(11);
        for (smin, smax) in [(0.6, 1.5), (0.05, 0.2)] {
            for flip in [false, true] {
                for _ in 0..50 {
                    let mut c = random_deformation(&mut r, smin, smax);
                    if flip {
                        c.column_mut(0).neg_mut();
                    }
                    let p = m.stress(&c);
                    let fd = fd_gradient(|c| m.energy_density(c), &c, 1e-6 * smin);
                    assert!((p - fd).norm() / p.norm().max(1.0) < 1e-6, "P {p} fd {fd}");
                }
            }
        }
    }

    #[test]
    fn stress_derivative_matches_central_differences_including_inverted() {
        check_stress_derivative(&model(), 14, true);
    }

    #[test]
    fn zero_at_rest_and_rotations() {
        let m = model();
        let mut r = rng(12);
        for _ in 0..20 {
            let q = random_rotation(&mut r);
            assert!(m.energy_density(&q).abs() < 1e-9 * m.mu);
            assert!(m.stress(&q).norm() < 1e-9 * m.mu);
        }
    }

    #[test]
    fn small_strain_limit() {
        let m = model();
        check_rest_and_small_strain(&m, (m.lambda + 2.0 * m.mu / 3.0, m.mu), 13);
    }
}
