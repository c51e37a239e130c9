//! Conversions between the usual small-strain elastic moduli.

use crate::error::{GelatinaError, Result};
use crate::limits;

/// Small-strain (linear) moduli of an isotropic material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElasticModuli {
    /// Bulk modulus K [Pa].
    pub bulk: f64,
    /// Shear modulus μ [Pa].
    pub shear: f64,
}

impl ElasticModuli {
    /// From bulk and shear moduli [Pa].
    pub fn from_bulk_shear(bulk: f64, shear: f64) -> Self {
        ElasticModuli { bulk, shear }
    }

    /// From Young's modulus E [Pa] and Poisson's ratio ν:
    /// μ = E / (2(1+ν)), K = E / (3(1−2ν)).
    pub fn from_young_poisson(young: f64, poisson: f64) -> Result<Self> {
        if !limits::YOUNG.contains(young) {
            return Err(GelatinaError::Material { name: "young", value: young, allowed: limits::YOUNG.allowed });
        }
        if !limits::POISSON.contains(poisson) {
            return Err(GelatinaError::Material { name: "poisson", value: poisson, allowed: limits::POISSON.allowed });
        }
        Ok(ElasticModuli { bulk: young / (3.0 * (1.0 - 2.0 * poisson)), shear: young / (2.0 * (1.0 + poisson)) })
    }

    /// Young's modulus E = 9Kμ / (3K + μ) [Pa].
    pub fn young(&self) -> f64 {
        9.0 * self.bulk * self.shear / (3.0 * self.bulk + self.shear)
    }

    /// Poisson's ratio ν = (3K − 2μ) / (2(3K + μ)).
    pub fn poisson(&self) -> f64 {
        (3.0 * self.bulk - 2.0 * self.shear) / (2.0 * (3.0 * self.bulk + self.shear))
    }

    /// Lamé's first parameter λ = K − 2μ/3 [Pa].
    pub fn lame_lambda(&self) -> f64 {
        self.bulk - 2.0 * self.shear / 3.0
    }

    /// Speed of the fastest (dilatational) wave √((K + 4μ/3)/ρ) [m/s] at density ρ [kg/m³].
    pub fn p_wave_speed(&self, density: f64) -> f64 {
        ((self.bulk + 4.0 * self.shear / 3.0) / density).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let m = ElasticModuli::from_young_poisson(1e5, 0.3).unwrap();
        assert!((m.young() - 1e5).abs() < 1e-9);
        assert!((m.poisson() - 0.3).abs() < 1e-14);
        assert!(ElasticModuli::from_young_poisson(1e5, 0.5).is_err());
        assert!(ElasticModuli::from_young_poisson(-1.0, 0.3).is_err());
    }
}
