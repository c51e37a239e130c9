//! The paper's energy density (Liesenfeld & Stolfi, eq. 3).
//!
//! ψ = α(Δ + 1/Δ − 2) + β(Γ² − 3Σ), with Γ = tr G, Σ = ½(Γ² − tr G²), Δ = det G, G = CᵀC.
//! Since Γ² − 3Σ = (3 tr G² − Γ²)/2, the shape term is computed without Σ.
//! P = 2α(Δ − 1/Δ) C⁻ᵀ + β(6 C G − 2 Γ C). Small strain: K = 8α, μ = 6β.

use super::stress_derivative::{cofactor_differential, from_differential, Mat9};
use super::{cofactor, Hyperelastic};
use crate::error::{GelatinaError, Result};
use crate::lanes::{LaneHyperelastic, LaneMat3, Lanes, SpatialStress, StressDifferential};
use crate::{limits, Mat3};
use pulp::Simd;

/// The paper's model: volume term with a barrier at zero volume, plus a shape term.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiesenfeldStolfi {
    /// Volume coefficient α [Pa] (bulk modulus K = 8α).
    pub alpha: f64,
    /// Shape coefficient β [Pa] (shear modulus μ = 6β).
    pub beta: f64,
}

impl LiesenfeldStolfi {
    /// Checks that α > 0 and β > 0.
    pub fn new(alpha: f64, beta: f64) -> Result<Self> {
        for (name, value) in [("alpha", alpha), ("beta", beta)] {
            if !limits::MODULUS.contains(value) {
                return Err(GelatinaError::Material { name, value, allowed: limits::MODULUS.allowed });
            }
        }
        Ok(LiesenfeldStolfi { alpha, beta })
    }
}

impl Hyperelastic for LiesenfeldStolfi {
    #[inline]
    fn energy_density(&self, c: &Mat3) -> f64 {
        let g = c.transpose() * c;
        let gamma = g.trace();
        let tr_g2 = g.component_mul(&g).sum();
        let delta = c.determinant().powi(2);
        self.alpha * (delta + 1.0 / delta - 2.0) + self.beta * 0.5 * (3.0 * tr_g2 - gamma * gamma)
    }

    #[inline]
    fn stress_with_cofactor(&self, c: &Mat3, cof: &Mat3, det: f64) -> Mat3 {
        let g = c.tr_mul(c);
        let gamma = g.trace();
        let delta = det * det;
        // 2α(Δ − 1/Δ) C⁻ᵀ with C⁻ᵀ = cof / det; β C (6G − 2Γ I).
        let shape = (g * 6.0 - Mat3::from_diagonal_element(2.0 * gamma)) * self.beta;
        cof * (2.0 * self.alpha * (delta - 1.0 / delta) / det) + c * shape
    }

    fn stress_derivative(&self, c: &Mat3) -> Mat9 {
        // P = 2α(J − J⁻³) cof C + β C(6G − 2Γ I), so
        // dP = 2α(1 + 3J⁻⁴)(cof : dC) cof + 2α(J − J⁻³) d cof + β[dC(6G − 2Γ I) + C(6 dG − 2 dΓ I)],
        // dG = dCᵀC + CᵀdC, dΓ = 2 C : dC.
        let cof = cofactor(c);
        let j = c.column(0).dot(&cof.column(0));
        let g = c.tr_mul(c);
        let shape = g * 6.0 - Mat3::from_diagonal_element(2.0 * g.trace());
        let (volume, volume_rate) = (2.0 * self.alpha * (j - j.powi(-3)), 2.0 * self.alpha * (1.0 + 3.0 * j.powi(-4)));
        from_differential(|dc| {
            let dg = dc.tr_mul(c) + c.tr_mul(dc);
            let d_gamma = 2.0 * c.dot(dc);
            cof * (volume_rate * cof.dot(dc))
                + cofactor_differential(c, dc) * volume
                + (dc * shape + c * (dg * 6.0 - Mat3::from_diagonal_element(2.0 * d_gamma))) * self.beta
        })
    }
}

impl LaneHyperelastic for LiesenfeldStolfi {
    #[inline(always)]
    fn energy_lanes<S: Simd>(&self, b: &LaneMat3<S>, det: Lanes<S>) -> Lanes<S> {
        // Γ = tr G = tr b, tr G² = b : b.
        let gamma = b.trace();
        let delta = det * det;
        let one = Lanes::splat(det.simd(), 1.0);
        (delta + one / delta - 2.0) * self.alpha + (b.dot(b) * 3.0 - gamma * gamma) * (0.5 * self.beta)
    }

    #[inline(always)]
    fn stress_lanes<S: Simd>(&self, b: &LaneMat3<S>, det: Lanes<S>) -> SpatialStress<S> {
        // P = 2α(Δ − 1/Δ)/det · cof C + β C(6G − 2Γ I), and C G = b C; σ = 2α(Δ² − 1)/(Δ det)
        // divides once.
        let delta = det * det;
        SpatialStress {
            k: Some(b.scale(Lanes::splat(det.simd(), 6.0 * self.beta))),
            k_iso: b.trace() * (-2.0 * self.beta),
            sigma: (delta * delta - 1.0) * (2.0 * self.alpha) / (delta * det),
        }
    }

    #[inline(always)]
    fn stress_differential_lanes<S: Simd>(&self, c: &LaneMat3<S>, _cof: &LaneMat3<S>, j: Lanes<S>) -> StressDifferential<S> {
        // As `stress_derivative`, with C(6 dG − 2 dΓ I) = 6(C dCᵀ C + b dC) − 4(C : dC) C:
        // Q = β(6G − 2Γ I), p = −4β, q = 2α(1 + 3J⁻⁴), r = 2α(J − J⁻³), m = 6β.
        let simd = j.simd();
        let g = c.transpose().mul(c);
        let shape = g.scale(Lanes::splat(simd, 6.0)).add_diagonal(g.trace() * -2.0);
        let one = Lanes::splat(simd, 1.0);
        let j2 = j * j;
        let j_inv4 = one / (j2 * j2);
        StressDifferential {
            right: shape.scale(Lanes::splat(simd, self.beta)),
            along_c: Some(Lanes::splat(simd, -4.0 * self.beta)),
            along_cofactor: Some((j_inv4 * 3.0 + 1.0) * (2.0 * self.alpha)),
            cofactor_rate: Some((j - j_inv4 * j) * (2.0 * self.alpha)),
            mixed: Some(Lanes::splat(simd, 6.0 * self.beta)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::test_support::*;

    fn model() -> LiesenfeldStolfi {
        LiesenfeldStolfi::new(3.0e4, 1.1e4).unwrap()
    }

    #[test]
    fn stress_matches_central_differences() {
        let m = model();
        let mut r = rng(1);
        // Moderate deformations, then near-inverted ones (a singular value down to 0.05).
        for (smin, smax) in [(0.6, 1.5), (0.05, 0.2)] {
            for _ in 0..50 {
                let c = random_deformation(&mut r, smin, smax);
                let p = m.stress(&c);
                // Central differences err by O(h²ψ'''); h relative to the smallest singular value.
                let h = 1e-6 * smin;
                let fd = fd_gradient(|c| m.energy_density(c), &c, h);
                let scale = p.norm().max(1.0);
                assert!((p - fd).norm() / scale < 1e-6, "P {p} fd {fd}");
            }
        }
    }

    #[test]
    fn stress_derivative_matches_central_differences() {
        check_stress_derivative(&model(), 4, false);
    }

    #[test]
    fn zero_at_rest_and_rotations() {
        let m = model();
        let mut r = rng(2);
        for _ in 0..20 {
            let q = random_rotation(&mut r);
            assert!(m.energy_density(&q).abs() < 1e-9 * m.alpha);
            assert!(m.stress(&q).norm() < 1e-9 * m.alpha);
        }
        // The shape term also vanishes under uniform scaling.
        let s = Mat3::identity() * 1.2;
        let shape = m.energy_density(&s) - m.alpha * (1.2f64.powi(6) + 1.2f64.powi(-6) - 2.0);
        assert!(shape.abs() < 1e-9 * m.beta);
    }

    #[test]
    fn small_strain_limit() {
        let m = model();
        check_rest_and_small_strain(&m, (8.0 * m.alpha, 6.0 * m.beta), 3);
    }
}
