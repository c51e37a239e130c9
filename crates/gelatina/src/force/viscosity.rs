//! Internal viscosity (docs/physics.md §5): damps deformation, never rigid motion.
//!
//! With the velocity gradient `L = Ċ C⁻¹` and rate of deformation `d = ½(L + Lᵀ)`, the Rayleigh
//! function per unit current volume is `R = η|dev d|² + ½ζ(tr d)²`. The viscous (Cauchy) stress
//! is `S = ∂R/∂d = 2η dev d + ζ (tr d) I`, the power dissipated per unit current volume is
//! `2R = S : d ≥ 0`, and the nodal forces are the columns of `−V S C⁻ᵀ Bᵀ`.

use pulp::Simd;

use crate::lanes::{LaneMat3, Lanes};
use crate::{Mat3, Vec3};

/// Viscous stress of one tet and the power it dissipates per unit current volume.
#[derive(Debug, Clone, Copy)]
pub struct ViscousStress {
    /// Viscous Cauchy stress S [Pa].
    pub stress: Mat3,
    /// Dissipated power per unit current volume S : d [W/m³].
    pub power_density: f64,
}

/// Viscous stress for velocity gradient `l` [1/s], shear viscosity `eta` and bulk viscosity
/// `zeta` [Pa·s].
#[inline]
pub fn viscous_stress(l: &Mat3, eta: f64, zeta: f64) -> ViscousStress {
    let d = (l + l.transpose()) * 0.5;
    let tr = d.trace();
    let dev = d - Mat3::from_diagonal_element(tr / 3.0);
    let stress = dev * (2.0 * eta) + Mat3::from_diagonal_element(zeta * tr);
    let power_density = 2.0 * eta * dev.norm_squared() + zeta * tr * tr;
    ViscousStress { stress, power_density }
}

/// [`viscous_stress`] in lanes: the viscous stress S [Pa] and the power density S : d [W/m³].
#[inline(always)]
pub fn viscous_stress_lanes<S: Simd>(l: &LaneMat3<S>, eta: f64, zeta: f64) -> (LaneMat3<S>, Lanes<S>) {
    let half = Lanes::splat(l.at(0, 0).simd(), 0.5);
    let d = l.add(&l.transpose()).scale(half);
    let tr = d.trace();
    let dev = d.add_diagonal(-(tr / 3.0));
    let stress = dev.scale(Lanes::splat(tr.simd(), 2.0 * eta)).add_diagonal(tr * zeta);
    let power_density = dev.dot(&dev) * (2.0 * eta) + tr * tr * zeta;
    (stress, power_density)
}

/// `[v1−v0 | v2−v0 | v3−v0]`: the edge matrix of a tet's vertex values.
#[inline]
pub(crate) fn edge_matrix(p0: Vec3, p1: Vec3, p2: Vec3, p3: Vec3) -> Mat3 {
    Mat3::from_columns(&[p1 - p0, p2 - p0, p3 - p0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_rotation_dissipates_nothing() {
        let w = Vec3::new(0.3, -1.2, 2.0);
        let skew = w.cross_matrix();
        let s = viscous_stress(&skew, 5.0, 3.0);
        assert!(s.stress.norm() < 1e-15 && s.power_density.abs() < 1e-15);
    }

    #[test]
    fn power_is_stress_dot_rate_and_positive() {
        let l = Mat3::new(0.1, 0.4, -0.2, 0.0, -0.3, 0.5, 0.2, 0.1, 0.05);
        let s = viscous_stress(&l, 2.0, 7.0);
        let d = (l + l.transpose()) * 0.5;
        assert!((s.stress.component_mul(&d).sum() - s.power_density).abs() < 1e-13);
        assert!(s.power_density > 0.0);
    }
}
