//! Second derivatives of an energy density: `∂P/∂C` as a 9×9 matrix, and its projection onto
//! the positive semi-definite cone (docs/physics.md §3.3).
//!
//! Layout: a 3×3 matrix is flattened column by column (nalgebra's storage order), so entry
//! (i, j) of C is component `3j + i` of vec(C), and `(∂P/∂C)[(3j+i, 3n+m)] = ∂P_ij/∂C_mn`.
//! Each material writes its differential `dP = (∂P/∂C) : dC` in closed form; the 9×9 matrix is
//! that differential applied to the nine unit directions, so there is one formula to check.

use nalgebra::SMatrix;

use crate::Mat3;

/// A 9×9 matrix over flattened 3×3 matrices (see the module's layout).
pub type Mat9 = SMatrix<f64, 9, 9>;

/// `∂P/∂C` from the differential `dp(dC)`: column k is `vec(dp(E_k))`, E_k the k-th unit matrix.
#[inline]
pub fn from_differential(mut dp: impl FnMut(&Mat3) -> Mat3) -> Mat9 {
    let mut out = Mat9::zeros();
    for k in 0..9 {
        let mut e = Mat3::zeros();
        e.as_mut_slice()[k] = 1.0;
        out.column_mut(k).copy_from_slice(dp(&e).as_slice());
    }
    out
}

/// The differential of `cofactor(C)` (columns `c1×c2, c2×c0, c0×c1`) in direction `dc`.
#[inline]
pub fn cofactor_differential(c: &Mat3, dc: &Mat3) -> Mat3 {
    let (c0, c1, c2) = (c.column(0), c.column(1), c.column(2));
    let (d0, d1, d2) = (dc.column(0), dc.column(1), dc.column(2));
    Mat3::from_columns(&[d1.cross(&c2) + c1.cross(&d2), d2.cross(&c0) + c2.cross(&d0), d0.cross(&c1) + c0.cross(&d1)])
}

/// Replaces `h` by its nearest positive semi-definite matrix (in the Frobenius norm): the
/// symmetric part with its negative eigenvalues set to zero. A matrix that is already positive
/// definite (its Cholesky factorization exists) is returned unchanged; returns whether `h`
/// changed.
pub fn project_psd(h: &mut Mat9) -> bool {
    let sym = (*h + h.transpose()) * 0.5;
    if nalgebra::Cholesky::new(sym).is_some() {
        *h = sym;
        return false;
    }
    let mut eig = nalgebra::SymmetricEigen::new(sym);
    eig.eigenvalues.iter_mut().for_each(|l| *l = l.max(0.0));
    *h = eig.recompose();
    true
}

/// [`project_psd`] for an isotropic energy's `∂P/∂C` at C, by its structure: with the signed
/// SVD C = U Σ Vᵀ and `T = V ⊗ U` (so `vec(U M Vᵀ) = T vec(M)`), `Tᵀ A T` splits into a 3×3 block
/// over the stretches (entries (0,0), (1,1), (2,2)) and three 2×2 blocks over the pairs
/// (i,j), (j,i) (Smith, de Goes & Kim 2019, "Analytic eigensystems for isotropic distortion
/// energies"). Each block is clamped on its own, which is the same nearest PSD matrix at a
/// fraction of a 9×9 eigendecomposition's cost. Returns whether `h` changed.
pub fn project_psd_isotropic(h: &mut Mat9, c: &Mat3) -> bool {
    let sym = (*h + h.transpose()) * 0.5;
    if nalgebra::Cholesky::new(sym).is_some() {
        *h = sym;
        return false;
    }
    let svd = c.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return project_psd(h);
    };
    let v = v_t.transpose();
    // T[3q + p, 3n + m] = V[q, n] U[p, m]: column (m, n) of T is vec(u_m v_nᵀ).
    let t = Mat9::from_fn(|r, col| v[(r / 3, col / 3)] * u[(r % 3, col % 3)]);
    let mut a = t.transpose() * sym * t;
    // The stretch block, then the three pairs, by their positions in vec order.
    let stretch = [0usize, 4, 8];
    let block3 = nalgebra::Matrix3::from_fn(|i, j| a[(stretch[i], stretch[j])]);
    let mut eig = nalgebra::SymmetricEigen::new(block3);
    let mut changed = false;
    if eig.eigenvalues.min() < 0.0 {
        eig.eigenvalues.iter_mut().for_each(|l| *l = l.max(0.0));
        let fixed = eig.recompose();
        for i in 0..3 {
            for j in 0..3 {
                a[(stretch[i], stretch[j])] = fixed[(i, j)];
            }
        }
        changed = true;
    }
    for (p, q) in [(3usize, 1usize), (6, 2), (7, 5)] {
        // [[x, y], [y, z]]: eigenvalues (x + z)/2 ± √(((x − z)/2)² + y²).
        let (x, y, z) = (a[(p, p)], 0.5 * (a[(p, q)] + a[(q, p)]), a[(q, q)]);
        let (mean, radius) = (0.5 * (x + z), (0.25 * (x - z).powi(2) + y * y).sqrt());
        if mean - radius >= 0.0 {
            continue;
        }
        // The smaller eigenvalue is negative: it becomes zero, the larger one stays.
        let l1 = (mean + radius).max(0.0);
        // Eigenvector of the larger eigenvalue.
        let (ex, ey) = if radius > 0.0 {
            let (dx, dy) = (y, mean + radius - x);
            let n = (dx * dx + dy * dy).sqrt();
            if n > 0.0 {
                (dx / n, dy / n)
            } else {
                (1.0, 0.0)
            }
        } else {
            (1.0, 0.0)
        };
        a[(p, p)] = l1 * ex * ex;
        a[(p, q)] = l1 * ex * ey;
        a[(q, p)] = l1 * ex * ey;
        a[(q, q)] = l1 * ey * ey;
        changed = true;
    }
    if changed {
        // Only the blocks are kept: every other entry of Tᵀ A T is zero for an isotropic energy
        // (rounding aside).
        let mut blocks = Mat9::zeros();
        for &i in &stretch {
            for &j in &stretch {
                blocks[(i, j)] = a[(i, j)];
            }
        }
        for (p, q) in [(3usize, 1usize), (6, 2), (7, 5)] {
            for (i, j) in [(p, p), (p, q), (q, p), (q, q)] {
                blocks[(i, j)] = a[(i, j)];
            }
        }
        *h = t * blocks * t.transpose();
    } else {
        *h = sym;
    }
    changed
}

#[cfg(test)]
pub(crate) mod test_support {
    //! The finite-difference check every material's `∂P/∂C` passes.
    use super::Mat9;
    use crate::Mat3;

    /// Central-difference `∂P/∂C` of `stress` at `c` with step `h`.
    pub fn fd_stress_derivative(stress: impl Fn(&Mat3) -> Mat3, c: &Mat3, h: f64) -> Mat9 {
        let mut out = Mat9::zeros();
        for k in 0..9 {
            let (mut cp, mut cm) = (*c, *c);
            cp.as_mut_slice()[k] += h;
            cm.as_mut_slice()[k] -= h;
            out.column_mut(k).copy_from_slice(((stress(&cp) - stress(&cm)) / (2.0 * h)).as_slice());
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::cofactor;
    use crate::material::test_support::*;

    #[test]
    fn cofactor_differential_matches_central_differences() {
        let mut r = rng(31);
        for _ in 0..20 {
            let c = random_deformation(&mut r, 0.3, 2.0);
            let d = random_deformation(&mut r, 0.3, 2.0);
            let h = 1e-6;
            let fd = (cofactor(&(c + d * h)) - cofactor(&(c - d * h))) / (2.0 * h);
            // The cofactor is quadratic in C: central differences are exact but for rounding.
            assert!((cofactor_differential(&c, &d) - fd).norm() < 1e-8 * fd.norm().max(1.0));
        }
    }

    #[test]
    fn isotropic_projection_equals_the_eigendecomposition_one() {
        use crate::material::{ElasticModel, FixedCorotated, Hyperelastic, Lame};
        let fixed_corotated = ElasticModel::FixedCorotated(FixedCorotated { lame: Lame::new(4e5, 1e5).unwrap() });
        let models: Vec<ElasticModel> = lane_models().into_iter().chain([fixed_corotated]).collect();
        let mut r = rng(33);
        let mut projected = 0;
        for m in &models {
            for k in 0..200 {
                let mut c = random_deformation(&mut r, 0.3, 1.8);
                if k % 4 == 0 && m.allows_inversion() {
                    c.column_mut(0).neg_mut();
                }
                let a = m.stress_derivative(&c);
                let (mut reference, mut fast) = (a, a);
                let changed = project_psd(&mut reference);
                assert_eq!(project_psd_isotropic(&mut fast, &c), changed);
                projected += usize::from(changed);
                assert!((fast - reference).norm() <= 1e-9 * a.norm(), "{}: {:e}", m.name(), (fast - reference).norm() / a.norm());
            }
        }
        // Most of these deformations have an indefinite ∂P/∂C: the comparison is not vacuous.
        assert!(projected > 300, "{projected}");
    }

    #[test]
    fn projection_keeps_a_positive_definite_matrix_and_clamps_an_indefinite_one() {
        let mut r = rng(32);
        let a = Mat9::from_fn(|_, _| rand::RngExt::random_range(&mut r, -1.0..1.0));
        let pd = a * a.transpose() + Mat9::identity() * 0.1;
        let mut h = pd;
        assert!(!project_psd(&mut h));
        assert_eq!(h, (pd + pd.transpose()) * 0.5);
        // An indefinite matrix: eigenvalues of both signs.
        let indefinite = pd - Mat9::identity() * 3.0;
        assert!(indefinite.symmetric_eigenvalues().min() < 0.0);
        let mut h = indefinite;
        assert!(project_psd(&mut h));
        let eig = h.symmetric_eigenvalues();
        assert!(eig.min() >= -1e-12 * eig.max(), "{eig}");
        // It keeps the non-negative part of the spectrum: the same eigenvectors.
        let before = nalgebra::SymmetricEigen::new(indefinite);
        for (k, l) in before.eigenvalues.iter().enumerate() {
            let v = before.eigenvectors.column(k);
            assert!(((h * v).dot(&v) - l.max(0.0)).abs() < 1e-10 * eig.max());
        }
    }
}
