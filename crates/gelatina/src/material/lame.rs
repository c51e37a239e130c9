//! Lamé parameters, the constants of the standard models (neo-Hookean, St. Venant–Kirchhoff,
//! fixed corotated), checked once.

use super::ElasticModuli;
use crate::error::{GelatinaError, Result};

/// Lamé's λ and the shear modulus μ [Pa] of a standard model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lame {
    /// Lamé's first parameter λ [Pa].
    pub lambda: f64,
    /// Shear modulus μ [Pa].
    pub mu: f64,
}

impl Lame {
    /// Checks μ > 0 and a positive bulk modulus λ + 2μ/3.
    pub fn new(lambda: f64, mu: f64) -> Result<Self> {
        if !(mu.is_finite() && mu > 0.0) {
            return Err(GelatinaError::Material { name: "mu", value: mu, allowed: "a finite shear modulus greater than zero" });
        }
        if !(lambda.is_finite() && lambda + 2.0 * mu / 3.0 > 0.0) {
            return Err(GelatinaError::Material {
                name: "lambda",
                value: lambda,
                allowed: "a finite value with lambda + 2 mu / 3 > 0 (a positive bulk modulus)",
            });
        }
        Ok(Lame { lambda, mu })
    }

    /// From small-strain moduli (already checked by their constructor).
    pub fn from_moduli(m: &ElasticModuli) -> Self {
        Lame { lambda: m.lame_lambda(), mu: m.shear }
    }

    /// The small-strain moduli.
    pub fn moduli(&self) -> ElasticModuli {
        ElasticModuli::from_bulk_shear(self.lambda + 2.0 * self.mu / 3.0, self.mu)
    }
}
