//! Fixed corotated (Stomakhin et al. 2012): ψ = μ |C − R|² + λ/2 (J − 1)², R the rotation of
//! C's polar decomposition, J = det C.
//!
//! `P = 2μ (C − R) + λ (J − 1) cof(C)`. With the signed singular value decomposition
//! C = U Σ Vᵀ (U, V rotations; the smallest singular value carries det C's sign), R = U Vᵀ and
//! `dR = U Ω Vᵀ` with `Ω_ij = (A_ij − A_ji)/(σ_i + σ_j)`, A = Uᵀ dC V (Ω skew). Defined and
//! robust for inverted tets (the energy pushes them back out), which is what it is for: large
//! deformation without a volume barrier. Small strain: Lamé parameters (λ, μ).

use super::lame::Lame;
use super::stress_derivative::{cofactor_differential, from_differential, Mat9};
use super::{cofactor, Hyperelastic};
use crate::{Mat3, Vec3};

/// `σ_i + σ_j` is kept at least this fraction of the largest singular value: the rotation's
/// derivative is unbounded where two signed singular values cancel (a tet inverted into its
/// mirror image), and the Hessian there only needs to stay finite.
const ROTATION_DENOMINATOR_FLOOR: f64 = 1e-8;

/// Fixed corotated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedCorotated {
    /// Lamé parameters [Pa].
    pub lame: Lame,
}

/// The signed SVD C = U diag(σ) Vᵀ with U, V proper rotations.
fn signed_svd(c: &Mat3) -> (Mat3, Vec3, Mat3) {
    let svd = c.svd(true, true);
    let (mut u, mut v) = (svd.u.expect("requested"), svd.v_t.expect("requested").transpose());
    let mut sigma = svd.singular_values;
    // nalgebra sorts σ in decreasing order: the last is the smallest, which takes the sign.
    if u.determinant() < 0.0 {
        u.column_mut(2).neg_mut();
        sigma[2] = -sigma[2];
    }
    if v.determinant() < 0.0 {
        v.column_mut(2).neg_mut();
        sigma[2] = -sigma[2];
    }
    (u, sigma, v)
}

impl FixedCorotated {
    fn rotation(c: &Mat3) -> Mat3 {
        let (u, _, v) = signed_svd(c);
        u * v.transpose()
    }
}

impl Hyperelastic for FixedCorotated {
    #[inline]
    fn energy_density(&self, c: &Mat3) -> f64 {
        let (_, sigma, _) = signed_svd(c);
        let j = sigma.product();
        self.lame.mu * sigma.map(|s| (s - 1.0).powi(2)).sum() + 0.5 * self.lame.lambda * (j - 1.0).powi(2)
    }

    #[inline]
    fn stress_with_cofactor(&self, c: &Mat3, cof: &Mat3, j: f64) -> Mat3 {
        (c - Self::rotation(c)) * (2.0 * self.lame.mu) + cof * (self.lame.lambda * (j - 1.0))
    }

    fn stress_derivative(&self, c: &Mat3) -> Mat9 {
        // dP = 2μ (dC − dR) + λ (cof : dC) cof + λ (J − 1) d cof.
        let Lame { lambda, mu } = self.lame;
        let (u, sigma, v) = signed_svd(c);
        let cof = cofactor(c);
        let j = c.column(0).dot(&cof.column(0));
        let floor = ROTATION_DENOMINATOR_FLOOR * sigma.abs().max().max(f64::MIN_POSITIVE);
        let inverse_sum = |i: usize, k: usize| 1.0 / (sigma[i] + sigma[k]).max(floor);
        let weights = Mat3::from_fn(|i, k| if i == k { 0.0 } else { inverse_sum(i, k) });
        from_differential(|dc| {
            let a = u.transpose() * dc * v;
            let omega = (a - a.transpose()).component_mul(&weights);
            (dc - u * omega * v.transpose()) * (2.0 * mu)
                + cof * (lambda * cof.dot(dc))
                + cofactor_differential(c, dc) * (lambda * (j - 1.0))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::test_support::*;
    use crate::material::ElasticModuli;

    fn model() -> FixedCorotated {
        FixedCorotated { lame: Lame::from_moduli(&ElasticModuli::from_young_poisson(1e6, 0.4).unwrap()) }
    }

    #[test]
    fn check_value_in_closed_form() {
        // C = diag(1.1, 1, 1) is its own stretch (R = I): ψ = μ 0.01 + λ/2 0.01, P₁₁ = 2μ 0.1 + λ 0.1.
        let c = Mat3::from_diagonal(&Vec3::new(1.1, 1.0, 1.0));
        let Lame { lambda, mu } = model().lame;
        assert!((model().energy_density(&c) - (0.01 * mu + 0.005 * lambda)).abs() < 1e-8 * mu);
        assert!((model().stress(&c)[(0, 0)] - (0.2 * mu + 0.1 * lambda)).abs() < 1e-8 * mu);
    }

    #[test]
    fn stress_and_its_derivative_match_central_differences_including_inverted() {
        check_stress(&model(), 61, true);
        check_stress_derivative(&model(), 62, true);
    }

    #[test]
    fn zero_at_rest_and_small_strain_limit() {
        check_rest_and_small_strain(&model(), (model().lame.moduli().bulk, model().lame.mu), 63);
    }
}
