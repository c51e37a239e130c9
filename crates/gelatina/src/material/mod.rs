//! Materials: hyperelastic energy densities ψ(C) with their first Piola–Kirchhoff stress
//! P = ∂ψ/∂C, density, and internal viscosity.
//!
//! C is the deformation gradient of a tet (the paper's name; elsewhere F), a 3×3 matrix that maps
//! rest edges to current edges.

mod elastic_moduli;
mod liesenfeld_stolfi;
mod stable_neo_hookean;

pub use elastic_moduli::ElasticModuli;
pub use liesenfeld_stolfi::LiesenfeldStolfi;
pub use stable_neo_hookean::StableNeoHookean;

use crate::error::{GelatinaError, Result};
use crate::{limits, Mat3};

/// A hyperelastic energy density.
pub trait Hyperelastic {
    /// Energy per unit rest volume ψ(C) [J/m³].
    fn energy_density(&self, c: &Mat3) -> f64;
    /// First Piola–Kirchhoff stress P = ∂ψ/∂C [Pa].
    fn stress(&self, c: &Mat3) -> Mat3 {
        let cof = cofactor(c);
        self.stress_with_cofactor(c, &cof, c.column(0).dot(&cof.column(0)))
    }
    /// P(C) given `cof = cofactor(C)` and `det = det C`, which the force loop has already computed.
    fn stress_with_cofactor(&self, c: &Mat3, cof: &Mat3, det: f64) -> Mat3;
}

/// The elastic model of a material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ElasticModel {
    /// The paper's invariant-based model with its volume barrier.
    LiesenfeldStolfi(LiesenfeldStolfi),
    /// Stable neo-Hookean (Smith, de Goes & Kim 2018).
    StableNeoHookean(StableNeoHookean),
}

impl Hyperelastic for ElasticModel {
    #[inline]
    fn energy_density(&self, c: &Mat3) -> f64 {
        match self {
            ElasticModel::LiesenfeldStolfi(m) => m.energy_density(c),
            ElasticModel::StableNeoHookean(m) => m.energy_density(c),
        }
    }
    #[inline]
    fn stress_with_cofactor(&self, c: &Mat3, cof: &Mat3, det: f64) -> Mat3 {
        match self {
            ElasticModel::LiesenfeldStolfi(m) => m.stress_with_cofactor(c, cof, det),
            ElasticModel::StableNeoHookean(m) => m.stress_with_cofactor(c, cof, det),
        }
    }
}

/// The names of the elastic models, as the Python layer and the scene file spell them.
pub const MATERIAL_NAMES: [&str; 2] = ["liesenfeld-stolfi", "stable-neo-hookean"];

impl ElasticModel {
    /// The model's name (one of [`MATERIAL_NAMES`]).
    pub fn name(&self) -> &'static str {
        match self {
            ElasticModel::LiesenfeldStolfi(_) => MATERIAL_NAMES[0],
            ElasticModel::StableNeoHookean(_) => MATERIAL_NAMES[1],
        }
    }

    /// Whether the energy is defined for inverted tets (det C ≤ 0). The paper's energy has a
    /// volume barrier (ψ → ∞ as det C → 0), so a stage that inverts one of its tets is rejected;
    /// stable neo-Hookean is finite and smooth through zero volume, so its tets may invert and
    /// recover (the run records how many are inverted at each frame).
    pub fn allows_inversion(&self) -> bool {
        match self {
            ElasticModel::LiesenfeldStolfi(_) => false,
            ElasticModel::StableNeoHookean(_) => true,
        }
    }

    /// Small-strain moduli of the model.
    pub fn moduli(&self) -> ElasticModuli {
        match self {
            ElasticModel::LiesenfeldStolfi(m) => ElasticModuli::from_bulk_shear(8.0 * m.alpha, 6.0 * m.beta),
            ElasticModel::StableNeoHookean(m) => ElasticModuli::from_bulk_shear(m.lambda + 2.0 * m.mu / 3.0, m.mu),
        }
    }
}

/// A material: elastic model, density and internal viscosity (docs/physics.md §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Elastic model.
    pub elastic: ElasticModel,
    /// Mass density [kg/m³].
    pub density: f64,
    /// Shear viscosity η [Pa·s]: damps the deviatoric rate of deformation.
    pub shear_viscosity: f64,
    /// Bulk viscosity ζ [Pa·s]: damps the rate of volume change.
    pub bulk_viscosity: f64,
}

/// `value` if it lies in `range` ([`crate::limits`]); an error naming the parameter otherwise.
pub(crate) fn check_range(name: &'static str, value: f64, range: &limits::Range) -> Result<()> {
    if range.contains(value) {
        Ok(())
    } else {
        Err(GelatinaError::Material { name, value, allowed: range.allowed })
    }
}

impl Material {
    /// A material with the given elastic model and density, without viscosity.
    pub fn new(elastic: ElasticModel, density: f64) -> Result<Self> {
        check_range("density", density, &limits::DENSITY)?;
        Ok(Material { elastic, density, shear_viscosity: 0.0, bulk_viscosity: 0.0 })
    }

    /// The paper's model from its own coefficients α, β [Pa].
    pub fn liesenfeld_stolfi(alpha: f64, beta: f64, density: f64) -> Result<Self> {
        Self::new(ElasticModel::LiesenfeldStolfi(LiesenfeldStolfi::new(alpha, beta)?), density)
    }

    /// The paper's model from Young's modulus [Pa] and Poisson's ratio (K = 8α, μ = 6β).
    pub fn liesenfeld_stolfi_from_young(young: f64, poisson: f64, density: f64) -> Result<Self> {
        let m = ElasticModuli::from_young_poisson(young, poisson)?;
        Self::liesenfeld_stolfi(m.bulk / 8.0, m.shear / 6.0, density)
    }

    /// Stable neo-Hookean from Young's modulus [Pa] and Poisson's ratio.
    pub fn stable_neo_hookean_from_young(young: f64, poisson: f64, density: f64) -> Result<Self> {
        let m = ElasticModuli::from_young_poisson(young, poisson)?;
        Self::new(ElasticModel::StableNeoHookean(StableNeoHookean::from_lame(m.lame_lambda(), m.shear)?), density)
    }

    /// Sets the internal viscosities η (shear) and ζ (bulk) [Pa·s].
    pub fn with_viscosity(mut self, shear_viscosity: f64, bulk_viscosity: f64) -> Result<Self> {
        check_range("shear_viscosity", shear_viscosity, &limits::VISCOSITY)?;
        check_range("bulk_viscosity", bulk_viscosity, &limits::VISCOSITY)?;
        self.shear_viscosity = shear_viscosity;
        self.bulk_viscosity = bulk_viscosity;
        Ok(self)
    }

    /// Whether the material dissipates energy.
    pub fn is_viscous(&self) -> bool {
        self.shear_viscosity > 0.0 || self.bulk_viscosity > 0.0
    }
}

/// Columns-wise cofactor matrix of `c`, so that `det(c) · c⁻ᵀ = cofactor(c)` (defined for any c).
#[inline]
pub fn cofactor(c: &Mat3) -> Mat3 {
    let (c0, c1, c2) = (c.column(0), c.column(1), c.column(2));
    Mat3::from_columns(&[c1.cross(&c2), c2.cross(&c0), c0.cross(&c1)])
}

#[cfg(test)]
pub(crate) mod test_support {
    //! Random deformation gradients for the finite-difference checks.
    use crate::Mat3;
    use rand::{RngExt, SeedableRng};

    /// Deterministic random generator for the material tests.
    pub fn rng(seed: u64) -> rand::rngs::StdRng {
        rand::rngs::StdRng::seed_from_u64(seed)
    }

    /// A random rotation (from a random unit quaternion).
    pub fn random_rotation(r: &mut rand::rngs::StdRng) -> Mat3 {
        let q = nalgebra::Quaternion::new(
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
        );
        *nalgebra::UnitQuaternion::from_quaternion(q).to_rotation_matrix().matrix()
    }

    /// A random deformation with singular values in `[smin, smax]`, positive determinant.
    pub fn random_deformation(r: &mut rand::rngs::StdRng, smin: f64, smax: f64) -> Mat3 {
        let u = random_rotation(r);
        let v = random_rotation(r);
        let s = Mat3::from_diagonal(&crate::Vec3::new(r.random_range(smin..smax), r.random_range(smin..smax), r.random_range(smin..smax)));
        u * s * v.transpose()
    }

    /// Central-difference gradient of `f` at `c` with step `h`.
    pub fn fd_gradient(f: impl Fn(&Mat3) -> f64, c: &Mat3, h: f64) -> Mat3 {
        let mut g = Mat3::zeros();
        for i in 0..3 {
            for j in 0..3 {
                let mut cp = *c;
                let mut cm = *c;
                cp[(i, j)] += h;
                cm[(i, j)] -= h;
                g[(i, j)] = (f(&cp) - f(&cm)) / (2.0 * h);
            }
        }
        g
    }
}
