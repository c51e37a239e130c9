//! Neo-Hookean with a logarithmic volume barrier (the classic compressible form, e.g. Bonet &
//! Wood; the IPC papers' default):
//!
//! ψ = μ/2 (I_C − 3) − μ ln J + λ/2 (ln J)²,   P = μ C + (λ ln J − μ) C⁻ᵀ,
//! with I_C = tr CᵀC, J = det C, and C⁻ᵀ = cof(C)/J. ψ → ∞ as J → 0⁺ and is undefined for
//! J ≤ 0: like the paper's energy, tets may not invert. Small strain: Lamé parameters (λ, μ).

use super::lame::Lame;
use super::stress_derivative::{cofactor_differential, from_differential, Mat9};
use super::{cofactor, Hyperelastic};
use crate::lanes::{LaneHyperelastic, LaneMat3, Lanes, SpatialStress, StressDifferential};
use crate::Mat3;
use pulp::Simd;

/// Neo-Hookean with a log barrier on the volume.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeoHookean {
    /// Lamé parameters [Pa].
    pub lame: Lame,
}

impl Hyperelastic for NeoHookean {
    #[inline]
    fn energy_density(&self, c: &Mat3) -> f64 {
        let Lame { lambda, mu } = self.lame;
        let j = c.determinant();
        if j.is_nan() || j <= 0.0 {
            return f64::INFINITY;
        }
        let ln_j = j.ln();
        0.5 * mu * (c.norm_squared() - 3.0) - mu * ln_j + 0.5 * lambda * ln_j * ln_j
    }

    #[inline]
    fn stress_with_cofactor(&self, c: &Mat3, cof: &Mat3, j: f64) -> Mat3 {
        let Lame { lambda, mu } = self.lame;
        c * mu + cof * ((lambda * j.ln() - mu) / j)
    }

    fn stress_derivative(&self, c: &Mat3) -> Mat9 {
        // With s(J) = (λ ln J − μ)/J: dP = μ dC + s'(J)(cof : dC) cof + s(J) d cof,
        // s'(J) = (λ + μ − λ ln J)/J².
        let Lame { lambda, mu } = self.lame;
        let cof = cofactor(c);
        let j = c.column(0).dot(&cof.column(0));
        let ln_j = j.ln();
        let s = (lambda * ln_j - mu) / j;
        let s_rate = (lambda + mu - lambda * ln_j) / (j * j);
        from_differential(|dc| dc * mu + cof * (s_rate * cof.dot(dc)) + cofactor_differential(c, dc) * s)
    }
}

impl LaneHyperelastic for NeoHookean {
    #[inline(always)]
    fn energy_lanes<S: Simd>(&self, b: &LaneMat3<S>, j: Lanes<S>) -> Lanes<S> {
        let Lame { lambda, mu } = self.lame;
        // No SIMD logarithm: ln J lane by lane; then the barrier's ∞ where J ≤ 0 (or NaN).
        let ln_j = j.map(f64::ln);
        let psi = (b.trace() - 3.0) * (0.5 * mu) - ln_j * mu + ln_j * ln_j * (0.5 * lambda);
        let (mut psi, j_values) = (psi.to_array(), j.to_array());
        for (e, jl) in psi.iter_mut().zip(&j_values).take(Lanes::<S>::COUNT) {
            if jl.is_nan() || *jl <= 0.0 {
                *e = f64::INFINITY;
            }
        }
        Lanes::load(j.simd(), &psi)
    }

    #[inline(always)]
    fn stress_lanes<S: Simd>(&self, _b: &LaneMat3<S>, j: Lanes<S>) -> SpatialStress<S> {
        let Lame { lambda, mu } = self.lame;
        // No SIMD logarithm: ln J lane by lane.
        let ln_j = j.map(f64::ln);
        SpatialStress { k: None, k_iso: Lanes::splat(j.simd(), mu), sigma: (ln_j * lambda - mu) / j }
    }

    #[inline(always)]
    fn stress_differential_lanes<S: Simd>(&self, _c: &LaneMat3<S>, _cof: &LaneMat3<S>, j: Lanes<S>) -> StressDifferential<S> {
        // As `stress_derivative`: dP = μ dC + s'(J)(cof : dC) cof + s(J) d cof.
        let Lame { lambda, mu } = self.lame;
        let ln_j = j.map(f64::ln);
        StressDifferential {
            right: LaneMat3::identity_times(Lanes::splat(j.simd(), mu)),
            along_c: None,
            along_cofactor: Some((ln_j * (-lambda) + (lambda + mu)) / (j * j)),
            cofactor_rate: Some((ln_j * lambda - mu) / j),
            mixed: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::test_support::*;
    use crate::material::ElasticModuli;

    fn model() -> NeoHookean {
        NeoHookean { lame: Lame::from_moduli(&ElasticModuli::from_young_poisson(1e6, 0.4).unwrap()) }
    }

    #[test]
    fn check_values_of_the_handbook() {
        // docs/physics.md §3.2: C = diag(1.1, 1, 1), E = 1 MPa, ν = 0.4.
        let c = Mat3::from_diagonal(&crate::Vec3::new(1.1, 1.0, 1.0));
        let m = model();
        assert!((m.energy_density(&c) - 9949.243).abs() < 1e-3, "{}", m.energy_density(&c));
        assert!((m.stress(&c)[(0, 0)] - 191961.27).abs() < 1e-2, "{}", m.stress(&c)[(0, 0)]);
    }

    #[test]
    fn stress_and_its_derivative_match_central_differences() {
        check_stress(&model(), 41, false);
        check_stress_derivative(&model(), 42, false);
    }

    #[test]
    fn zero_at_rest_small_strain_limit_and_barrier() {
        check_rest_and_small_strain(&model(), (model().lame.moduli().bulk, model().lame.mu), 43);
        let flat = Mat3::from_diagonal(&crate::Vec3::new(1.0, 1.0, 1e-8));
        assert!(model().energy_density(&flat) > 1e2 * model().lame.mu);
        assert_eq!(model().energy_density(&-Mat3::identity()), f64::INFINITY);
    }
}
