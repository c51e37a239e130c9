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
