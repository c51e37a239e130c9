//! Materials: hyperelastic energy densities ψ(C) with their first Piola–Kirchhoff stress
//! P = ∂ψ/∂C and its derivative ∂P/∂C (for implicit steps), density, and internal viscosity.
//!
//! C is the deformation gradient of a tet (the paper's name; elsewhere F), a 3×3 matrix that maps
//! rest edges to current edges.

mod elastic_moduli;
mod fixed_corotated;
mod lame;
mod liesenfeld_stolfi;
mod neo_hookean;
mod projection_lanes;
mod st_venant_kirchhoff;
mod stable_neo_hookean;
mod stress_derivative;

pub use elastic_moduli::ElasticModuli;
pub use fixed_corotated::FixedCorotated;
pub use lame::Lame;
pub use liesenfeld_stolfi::LiesenfeldStolfi;
pub use neo_hookean::NeoHookean;
pub use projection_lanes::project_isotropic_lanes;
pub use st_venant_kirchhoff::StVenantKirchhoff;
pub use stable_neo_hookean::StableNeoHookean;
pub use stress_derivative::{from_differential, project_psd, project_psd_isotropic, Mat9};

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
    /// `∂P/∂C` [Pa] as a 9×9 matrix over C's entries in column order (the layout of
    /// `stress_derivative.rs`); symmetric, since it is ψ's Hessian.
    fn stress_derivative(&self, c: &Mat3) -> Mat9;
}

/// The elastic model of a material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ElasticModel {
    /// The paper's invariant-based model with its volume barrier.
    LiesenfeldStolfi(LiesenfeldStolfi),
    /// Stable neo-Hookean (Smith, de Goes & Kim 2018).
    StableNeoHookean(StableNeoHookean),
    /// Neo-Hookean with a logarithmic volume barrier.
    NeoHookean(NeoHookean),
    /// St. Venant–Kirchhoff.
    StVenantKirchhoff(StVenantKirchhoff),
    /// Fixed corotated (Stomakhin et al. 2012).
    FixedCorotated(FixedCorotated),
}

/// `$body` with `$m` bound to the model inside whichever variant `$self` is.
macro_rules! each_model {
    ($self:expr, $m:ident => $body:expr) => {
        match $self {
            ElasticModel::LiesenfeldStolfi($m) => $body,
            ElasticModel::StableNeoHookean($m) => $body,
            ElasticModel::NeoHookean($m) => $body,
            ElasticModel::StVenantKirchhoff($m) => $body,
            ElasticModel::FixedCorotated($m) => $body,
        }
    };
}

impl Hyperelastic for ElasticModel {
    #[inline]
    fn energy_density(&self, c: &Mat3) -> f64 {
        each_model!(self, m => m.energy_density(c))
    }
    #[inline]
    fn stress_with_cofactor(&self, c: &Mat3, cof: &Mat3, det: f64) -> Mat3 {
        each_model!(self, m => m.stress_with_cofactor(c, cof, det))
    }
    #[inline]
    fn stress_derivative(&self, c: &Mat3) -> Mat9 {
        each_model!(self, m => m.stress_derivative(c))
    }
}

/// The names of the elastic models, as the Python layer and the scene file spell them.
pub const MATERIAL_NAMES: [&str; 5] = ["liesenfeld-stolfi", "stable-neo-hookean", "neo-hookean", "st-venant-kirchhoff", "fixed-corotated"];

/// Builds a model from checked Lamé parameters.
type LameConstructor = fn(Lame) -> Result<ElasticModel>;

/// The models given by Lamé parameters (from Young's modulus and Poisson's ratio), by name.
const LAME_MODELS: [(&str, LameConstructor); 4] = [
    ("stable-neo-hookean", |l| Ok(ElasticModel::StableNeoHookean(StableNeoHookean::from_lame(l.lambda, l.mu)?))),
    ("neo-hookean", |l| Ok(ElasticModel::NeoHookean(NeoHookean { lame: l }))),
    ("st-venant-kirchhoff", |l| Ok(ElasticModel::StVenantKirchhoff(StVenantKirchhoff { lame: l }))),
    ("fixed-corotated", |l| Ok(ElasticModel::FixedCorotated(FixedCorotated { lame: l }))),
];

impl ElasticModel {
    /// The model's name (one of [`MATERIAL_NAMES`]).
    pub fn name(&self) -> &'static str {
        match self {
            ElasticModel::LiesenfeldStolfi(_) => MATERIAL_NAMES[0],
            ElasticModel::StableNeoHookean(_) => MATERIAL_NAMES[1],
            ElasticModel::NeoHookean(_) => MATERIAL_NAMES[2],
            ElasticModel::StVenantKirchhoff(_) => MATERIAL_NAMES[3],
            ElasticModel::FixedCorotated(_) => MATERIAL_NAMES[4],
        }
    }

    /// Whether the model named `name` is given by Lamé parameters (Young's modulus and
    /// Poisson's ratio); the paper's model takes its own α, β or those.
    pub fn takes_lame(name: &str) -> bool {
        LAME_MODELS.iter().any(|(n, _)| *n == name)
    }

    /// Whether the energy is defined for inverted tets (det C ≤ 0). The paper's energy and
    /// neo-Hookean have a volume barrier (ψ → ∞ as det C → 0), so a stage or Newton step that
    /// inverts one of their tets is rejected; stable neo-Hookean, St. Venant–Kirchhoff and fixed
    /// corotated are finite and smooth through zero volume, so their tets may invert and recover
    /// (the run records how many are inverted at each frame).
    pub fn allows_inversion(&self) -> bool {
        !matches!(self, ElasticModel::LiesenfeldStolfi(_) | ElasticModel::NeoHookean(_))
    }

    /// Small-strain moduli of the model.
    pub fn moduli(&self) -> ElasticModuli {
        match self {
            ElasticModel::LiesenfeldStolfi(m) => ElasticModuli::from_bulk_shear(8.0 * m.alpha, 6.0 * m.beta),
            ElasticModel::StableNeoHookean(m) => ElasticModuli::from_bulk_shear(m.lambda + 2.0 * m.mu / 3.0, m.mu),
            ElasticModel::NeoHookean(m) => m.lame.moduli(),
            ElasticModel::StVenantKirchhoff(m) => m.lame.moduli(),
            ElasticModel::FixedCorotated(m) => m.lame.moduli(),
        }
    }

    /// `∂P/∂C` projected onto the positive semi-definite matrices (every model is isotropic,
    /// so by [`project_psd_isotropic`]): what Newton's matrix is assembled from.
    #[inline]
    pub fn projected_stress_derivative(&self, c: &Mat3) -> Mat9 {
        let mut h = self.stress_derivative(c);
        project_psd_isotropic(&mut h, c);
        h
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
        Self::from_young("stable-neo-hookean", young, poisson, density)
    }

    /// The model named `model`, one given by Lamé parameters ([`ElasticModel::takes_lame`]),
    /// from Young's modulus [Pa] and Poisson's ratio.
    pub fn from_young(model: &str, young: f64, poisson: f64, density: f64) -> Result<Self> {
        let make = LAME_MODELS.iter().find(|(n, _)| *n == model).ok_or_else(|| GelatinaError::UnknownMaterial(model.to_owned()))?.1;
        let moduli = ElasticModuli::from_young_poisson(young, poisson)?;
        Self::new(make(Lame::new(moduli.lame_lambda(), moduli.shear)?)?, density)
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
    use super::Hyperelastic;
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

    /// One of each model with a lane form (every model but fixed corotated), as the
    /// projection tests use them.
    pub fn lane_models() -> [super::ElasticModel; 4] {
        use super::{ElasticModel, Lame, LiesenfeldStolfi, NeoHookean, StVenantKirchhoff, StableNeoHookean};
        let lame = Lame::new(4e5, 1e5).unwrap();
        [
            ElasticModel::LiesenfeldStolfi(LiesenfeldStolfi::new(3e4, 1e4).unwrap()),
            ElasticModel::StableNeoHookean(StableNeoHookean::from_lame(4e5, 1e5).unwrap()),
            ElasticModel::NeoHookean(NeoHookean { lame }),
            ElasticModel::StVenantKirchhoff(StVenantKirchhoff { lame }),
        ]
    }

    /// A random deformation with singular values in `[smin, smax]`, positive determinant.
    pub fn random_deformation(r: &mut rand::rngs::StdRng, smin: f64, smax: f64) -> Mat3 {
        let u = random_rotation(r);
        let v = random_rotation(r);
        let s = Mat3::from_diagonal(&crate::Vec3::new(r.random_range(smin..smax), r.random_range(smin..smax), r.random_range(smin..smax)));
        u * s * v.transpose()
    }

    /// Checks P against central differences of ψ on moderate and on near-degenerate deformations
    /// (a singular value down to 0.05), and on inverted ones when `inverted`.
    pub fn check_stress(m: &impl Hyperelastic, seed: u64, inverted: bool) {
        for_each_deformation(seed, inverted, |c, smin| {
            let p = m.stress(c);
            // Central differences err by O(h² ψ‴); h relative to the smallest singular value.
            let fd = fd_gradient(|c| m.energy_density(c), c, 1e-6 * smin);
            assert!((p - fd).norm() / p.norm().max(1.0) < 1e-6, "P {p} fd {fd}");
        });
    }

    /// Checks ∂P/∂C against central differences of P, as [`check_stress`], and its symmetry.
    pub fn check_stress_derivative(m: &impl Hyperelastic, seed: u64, inverted: bool) {
        use crate::material::stress_derivative::test_support::fd_stress_derivative;
        for_each_deformation(seed, inverted, |c, smin| {
            let h = m.stress_derivative(c);
            let fd = fd_stress_derivative(|c| m.stress(c), c, 1e-6 * smin);
            let scale = h.norm().max(1.0);
            assert!((h - fd).norm() / scale < 1e-6, "dP/dC\n{h}\nfd\n{fd}");
            assert!((h - h.transpose()).norm() / scale < 1e-12);
        });
    }

    /// 50 random deformations per range of singular values (and mirrored ones when
    /// `inverted`), with the smallest singular value allowed.
    fn for_each_deformation(seed: u64, inverted: bool, mut check: impl FnMut(&Mat3, f64)) {
        let mut r = rng(seed);
        for (smin, smax) in [(0.6, 1.5), (0.05, 0.2)] {
            for flip in [false, true] {
                if flip && !inverted {
                    continue;
                }
                for _ in 0..50 {
                    let mut c = random_deformation(&mut r, smin, smax);
                    if flip {
                        c.column_mut(0).neg_mut();
                    }
                    check(&c, smin);
                }
            }
        }
    }

    /// ψ and P vanish at rest and under rotations, and ψ tends to linear elasticity with bulk
    /// modulus `k` and shear modulus `mu` [Pa].
    pub fn check_rest_and_small_strain(m: &impl Hyperelastic, (k, mu): (f64, f64), seed: u64) {
        let mut r = rng(seed);
        for _ in 0..20 {
            let q = random_rotation(&mut r);
            assert!(m.energy_density(&q).abs() < 1e-9 * mu, "ψ(R) = {}", m.energy_density(&q));
            assert!(m.stress(&q).norm() < 1e-9 * mu);
        }
        for _ in 0..20 {
            let mut e = random_deformation(&mut r, 0.5, 1.5);
            e = (e + e.transpose()) * 0.5e-5;
            let tr = e.trace();
            let dev = e - Mat3::identity() * (tr / 3.0);
            let linear = 0.5 * k * tr * tr + mu * dev.norm_squared();
            let psi = m.energy_density(&(Mat3::identity() + e));
            // The next term is cubic in the strain: relative error O(|ε|).
            assert!((psi - linear).abs() <= 1e-4 * linear, "{psi} vs {linear}");
        }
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
