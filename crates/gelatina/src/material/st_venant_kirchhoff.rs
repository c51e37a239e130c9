//! St. Venant–Kirchhoff: linear elasticity in the Green strain E = ½(CᵀC − I).
//!
//! ψ = μ E : E + λ/2 (tr E)²,   P = C S with S = 2μE + λ (tr E) I.
//! Defined for every C, inverted tets included, but it softens under strong compression (the
//! energy of a tet squashed flat is finite and falls again past it), so a tet pressed hard can
//! collapse and turn inside out: choose it for moderate strains, where it is the exact
//! large-rotation extension of linear elasticity.

use super::lame::Lame;
use super::stress_derivative::{from_differential, Mat9};
use super::Hyperelastic;
use crate::lanes::{LaneHyperelastic, LaneMat3, Lanes, SpatialStress, StressDifferential};
use crate::Mat3;
use pulp::Simd;

/// St. Venant–Kirchhoff.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StVenantKirchhoff {
    /// Lamé parameters [Pa].
    pub lame: Lame,
}

impl StVenantKirchhoff {
    fn green_strain(c: &Mat3) -> Mat3 {
        (c.tr_mul(c) - Mat3::identity()) * 0.5
    }

    fn second_piola(&self, e: &Mat3) -> Mat3 {
        e * (2.0 * self.lame.mu) + Mat3::from_diagonal_element(self.lame.lambda * e.trace())
    }
}

impl Hyperelastic for StVenantKirchhoff {
    #[inline]
    fn energy_density(&self, c: &Mat3) -> f64 {
        let e = Self::green_strain(c);
        self.lame.mu * e.norm_squared() + 0.5 * self.lame.lambda * e.trace().powi(2)
    }

    #[inline]
    fn stress_with_cofactor(&self, c: &Mat3, _cof: &Mat3, _det: f64) -> Mat3 {
        c * self.second_piola(&Self::green_strain(c))
    }

    fn stress_derivative(&self, c: &Mat3) -> Mat9 {
        // dP = dC S + C dS, dS = 2μ dE + λ tr(dE) I, dE = ½(dCᵀC + CᵀdC).
        let s = self.second_piola(&Self::green_strain(c));
        from_differential(|dc| {
            let de = (dc.tr_mul(c) + c.tr_mul(dc)) * 0.5;
            dc * s + c * self.second_piola(&de)
        })
    }
}

impl LaneHyperelastic for StVenantKirchhoff {
    #[inline(always)]
    fn energy_lanes<S: Simd>(&self, b: &LaneMat3<S>, _det: Lanes<S>) -> Lanes<S> {
        // E : E = ¼(b : b − 2 tr b + 3), tr E = ½(tr b − 3).
        let tr_b = b.trace();
        let e_e = (b.dot(b) - tr_b * 2.0 + 3.0) * 0.25;
        let tr_e = (tr_b - 3.0) * 0.5;
        e_e * self.lame.mu + tr_e * tr_e * (0.5 * self.lame.lambda)
    }

    #[inline(always)]
    fn stress_lanes<S: Simd>(&self, b: &LaneMat3<S>, det: Lanes<S>) -> SpatialStress<S> {
        // P = C S, S = μ(G − I) + λ tr(E) I, and C G = b C.
        let Lame { lambda, mu } = self.lame;
        SpatialStress {
            k: Some(b.scale(Lanes::splat(det.simd(), mu))),
            k_iso: (b.trace() - 3.0) * (0.5 * lambda) - mu,
            sigma: Lanes::splat(det.simd(), 0.0),
        }
    }

    #[inline(always)]
    fn stress_differential_lanes<S: Simd>(&self, c: &LaneMat3<S>, _cof: &LaneMat3<S>, det: Lanes<S>) -> StressDifferential<S> {
        // As `stress_derivative`: dP = dC S + C dS with dS = μ dG + λ (C : dC) I, so
        // Q = S = μ(G − I) + λ tr(E) I, p = λ, m = μ.
        let Lame { lambda, mu } = self.lame;
        let simd = det.simd();
        let g = c.transpose().mul(c);
        let tr_e = (g.trace() - 3.0) * 0.5;
        StressDifferential {
            right: g.scale(Lanes::splat(simd, mu)).add_diagonal(tr_e * lambda - mu),
            along_c: Some(Lanes::splat(simd, lambda)),
            along_cofactor: None,
            cofactor_rate: None,
            mixed: Some(Lanes::splat(simd, mu)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::test_support::*;
    use crate::material::ElasticModuli;

    fn model() -> StVenantKirchhoff {
        StVenantKirchhoff { lame: Lame::from_moduli(&ElasticModuli::from_young_poisson(1e6, 0.4).unwrap()) }
    }

    #[test]
    fn check_values_of_the_handbook() {
        // docs/physics.md §3.2: C = diag(1.1, 1, 1), E = 1 MPa, ν = 0.4.
        let c = Mat3::from_diagonal(&crate::Vec3::new(1.1, 1.0, 1.0));
        assert!((model().energy_density(&c) - 11812.5).abs() < 1e-6);
        assert!((model().stress(&c)[(0, 0)] - 247500.0).abs() < 1e-6);
    }

    #[test]
    fn stress_and_its_derivative_match_central_differences_including_inverted() {
        check_stress(&model(), 51, true);
        check_stress_derivative(&model(), 52, true);
    }

    #[test]
    fn zero_at_rest_small_strain_limit_and_softening_under_compression() {
        check_rest_and_small_strain(&model(), (model().lame.moduli().bulk, model().lame.mu), 53);
        // Squashed flat the energy is finite: the softening the module's doc warns about.
        let flat = Mat3::from_diagonal(&crate::Vec3::new(1.0, 1.0, 0.0));
        assert!(model().energy_density(&flat).is_finite());
    }
}
