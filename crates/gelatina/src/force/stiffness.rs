//! Second derivatives of a tet's energy and of its viscous dissipation (docs/physics.md §3.3,
//! §5): the 12×12 matrix of a tet in 3×3 blocks between its corners, from a 9×9 matrix over C.
//!
//! With `C = Ds B`, `∂C_im/∂x_aj = δ_ij b_a[m]`, where `b_a` is row a−1 of B for corners a ≥ 1
//! and `b_0 = −(b_1 + b_2 + b_3)`. So for a 9×9 matrix A over C's entries (column order: entry
//! (i, m) at 3m + i), the block between corners a and b is
//! `K_ab[i][j] = Σ_mn b_a[m] b_b[n] A[3m+i, 3n+j]`.

use super::viscosity::viscous_stress;
use crate::material::Mat9;
use crate::mesh::TetRest;
use crate::{Mat3, Vec3};

/// The rows `b_a` of a tet's `∂C/∂x` (see the module).
#[inline]
fn corner_rows(rest: &TetRest) -> [Vec3; 4] {
    let b = &rest.inverse_edges;
    let rows = [b.row(0).transpose(), b.row(1).transpose(), b.row(2).transpose()];
    [-(rows[0] + rows[1] + rows[2]), rows[0], rows[1], rows[2]]
}

/// The 4×4 blocks `K_ab` [N/m for stiffness] of `(∂C/∂x)ᵀ A (∂C/∂x)` for a tet with rest data
/// `rest`; `a` is already scaled (by the rest volume for an energy's Hessian).
#[inline]
pub fn corner_blocks(rest: &TetRest, a: &Mat9) -> [[Mat3; 4]; 4] {
    let rows = corner_rows(rest);
    // Y_b[3m + i][j] = Σ_n A[3m + i, 3n + j] b_b[n]: A contracted on its column side.
    let mut y = [[[0.0f64; 3]; 9]; 4];
    for (b, row_b) in rows.iter().enumerate() {
        for r in 0..9 {
            for j in 0..3 {
                y[b][r][j] = (0..3).map(|n| a[(r, 3 * n + j)] * row_b[n]).sum();
            }
        }
    }
    let mut out = [[Mat3::zeros(); 4]; 4];
    for (ka, row_a) in rows.iter().enumerate() {
        for (kb, yb) in y.iter().enumerate() {
            out[ka][kb] = Mat3::from_fn(|i, j| (0..3).map(|m| row_a[m] * yb[3 * m + i][j]).sum());
        }
    }
    out
}

/// The viscous Rayleigh function's second derivative over Ċ [Pa·s·m³] at geometry `c` (held
/// fixed: the geometry of a step's start): `R(Ċ) = V (η |dev d|² + ½ ζ (tr d)²)` with
/// `d = sym(Ċ C⁻¹)`, `V = V0 det C`. `∂R/∂Ċ = V S C⁻ᵀ` is linear in Ċ, so this is exact, and
/// positive semi-definite.
pub fn viscous_derivative(c: &Mat3, rest_volume: f64, eta: f64, zeta: f64) -> Option<Mat9> {
    let c_inv = c.try_inverse()?;
    let volume = rest_volume * c.determinant();
    Some(crate::material::from_differential(|dc_dot| viscous_stress(&(dc_dot * c_inv), eta, zeta).stress * c_inv.transpose() * volume))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{ElasticModel, FixedCorotated, Hyperelastic, Lame, NeoHookean};

    fn tet() -> ([Vec3; 4], TetRest) {
        let x = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.1, 0.0), Vec3::new(0.2, 0.9, 0.1), Vec3::new(0.1, 0.2, 1.1)];
        (x, TetRest::new(x).unwrap())
    }

    fn deformation(rest: &TetRest, x: &[Vec3; 4]) -> Mat3 {
        Mat3::from_columns(&[x[1] - x[0], x[2] - x[0], x[3] - x[0]]) * rest.inverse_edges
    }

    /// ∂E/∂x at the corners, E = V0 ψ(C(x)).
    fn gradient(model: &ElasticModel, rest: &TetRest, x: &[Vec3; 4]) -> [Vec3; 4] {
        let h = model.stress(&deformation(rest, x)) * rest.inverse_edges.transpose() * rest.volume;
        let cols = [h.column(0).into_owned(), h.column(1).into_owned(), h.column(2).into_owned()];
        [-(cols[0] + cols[1] + cols[2]), cols[0], cols[1], cols[2]]
    }

    #[test]
    fn tet_hessian_matches_central_differences_of_its_gradient() {
        let lame = Lame::new(4e5, 1e5).unwrap();
        for model in [ElasticModel::NeoHookean(NeoHookean { lame }), ElasticModel::FixedCorotated(FixedCorotated { lame })] {
            let (x0, rest) = tet();
            let mut x = x0;
            x[2] += Vec3::new(0.1, -0.05, 0.2);
            x[3] += Vec3::new(-0.1, 0.1, -0.3);
            let k = corner_blocks(&rest, &(model.stress_derivative(&deformation(&rest, &x)) * rest.volume));
            let h = 1e-6;
            for b in 0..4 {
                for j in 0..3 {
                    let (mut xp, mut xm) = (x, x);
                    xp[b][j] += h;
                    xm[b][j] -= h;
                    let (gp, gm) = (gradient(&model, &rest, &xp), gradient(&model, &rest, &xm));
                    for a in 0..4 {
                        let fd = (gp[a] - gm[a]) / (2.0 * h);
                        let col = k[a][b].column(j);
                        assert!((col - fd).norm() < 1e-6 * k[a][b].norm().max(1.0), "{a}{b}{j}: {col} vs {fd}");
                    }
                }
            }
        }
    }

    #[test]
    fn viscous_derivative_gives_the_viscous_force_and_ignores_rigid_motion() {
        let (x, rest) = tet();
        let c = deformation(&rest, &x) + Mat3::new(0.1, 0.0, 0.05, 0.0, -0.1, 0.0, 0.02, 0.0, 0.1);
        let (eta, zeta) = (3.0, 5.0);
        let w = viscous_derivative(&c, rest.volume, eta, zeta).unwrap();
        let c_dot = Mat3::new(0.3, -0.2, 0.1, 0.4, 0.0, -0.1, 0.2, 0.1, -0.3);
        let expected = viscous_stress(&(c_dot * c.try_inverse().unwrap()), eta, zeta).stress
            * c.try_inverse().unwrap().transpose()
            * (rest.volume * c.determinant());
        let got = w * nalgebra::SVector::<f64, 9>::from_column_slice(c_dot.as_slice());
        assert!((got - nalgebra::SVector::<f64, 9>::from_column_slice(expected.as_slice())).norm() < 1e-12 * expected.norm());
        // A spin Ċ = Ω C (Ω skew) dissipates nothing: it lies in W's null space.
        let spin = Vec3::new(0.2, -1.0, 0.5).cross_matrix() * c;
        let v = nalgebra::SVector::<f64, 9>::from_column_slice(spin.as_slice());
        assert!((w * v).norm() < 1e-12 * w.norm());
        assert!(w.symmetric_eigenvalues().min() > -1e-12 * w.norm());
    }
}
