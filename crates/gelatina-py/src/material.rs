//! Materials: construction from either parameter set, and batched ψ(C) and P(C).

use gelatina::material::{ElasticModel, Hyperelastic, LiesenfeldStolfi, StableNeoHookean};
use gelatina::Mat3;
use numpy::ndarray::Array5;
use numpy::ndarray::{Array1, Array3};
use numpy::PyArray5;
use numpy::{IntoPyArray, PyArray1, PyArray3, PyReadonlyArray3};
use pyo3::prelude::*;

use crate::errors::{to_py, GelatinaError};

/// A material of the engine (see `gelatina.Material` for the documented Python class).
#[pyclass(module = "gelatina._core", frozen, from_py_object)]
#[derive(Clone)]
pub struct Material {
    pub inner: gelatina::Material,
}

fn read_c(c: &PyReadonlyArray3<'_, f64>) -> PyResult<Vec<Mat3>> {
    let a = c.as_array();
    if a.shape()[1] != 3 || a.shape()[2] != 3 {
        return Err(GelatinaError::new_err(format!("C must have shape (k, 3, 3); got {:?}", a.shape())));
    }
    Ok((0..a.shape()[0]).map(|k| Mat3::from_fn(|i, j| a[[k, i, j]])).collect())
}

#[pymethods]
impl Material {
    #[new]
    #[pyo3(signature = (model, density, alpha=None, beta=None, young=None, poisson=None, shear_viscosity=0.0, bulk_viscosity=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        model: &str,
        density: f64,
        alpha: Option<f64>,
        beta: Option<f64>,
        young: Option<f64>,
        poisson: Option<f64>,
        shear_viscosity: f64,
        bulk_viscosity: f64,
    ) -> PyResult<Self> {
        let base = match (model, alpha, beta, young, poisson) {
            ("liesenfeld-stolfi", Some(a), Some(b), None, None) => gelatina::Material::liesenfeld_stolfi(a, b, density),
            ("liesenfeld-stolfi", None, None, Some(e), Some(nu)) => gelatina::Material::liesenfeld_stolfi_from_young(e, nu, density),
            ("liesenfeld-stolfi", ..) => {
                return Err(GelatinaError::new_err("material 'liesenfeld-stolfi' takes either alpha and beta, or young and poisson"));
            }
            (name, None, None, Some(e), Some(nu)) if ElasticModel::takes_lame(name) => gelatina::Material::from_young(name, e, nu, density),
            (name, ..) if ElasticModel::takes_lame(name) => {
                return Err(GelatinaError::new_err(format!("material '{name}' takes young and poisson")));
            }
            (other, ..) => return Err(to_py(gelatina::GelatinaError::UnknownMaterial(other.to_owned()))),
        }
        .map_err(to_py)?;
        let inner = base.with_viscosity(shear_viscosity, bulk_viscosity).map_err(to_py)?;
        Ok(Material { inner })
    }

    /// Model name.
    #[getter]
    fn model(&self) -> &'static str {
        self.inner.elastic.name()
    }

    /// Whether the model's tets may invert (no volume barrier).
    #[getter]
    fn allows_inversion(&self) -> bool {
        self.inner.elastic.allows_inversion()
    }

    /// Density [kg/m³].
    #[getter]
    fn density(&self) -> f64 {
        self.inner.density
    }

    /// Shear viscosity [Pa·s].
    #[getter]
    fn shear_viscosity(&self) -> f64 {
        self.inner.shear_viscosity
    }

    /// Bulk viscosity [Pa·s].
    #[getter]
    fn bulk_viscosity(&self) -> f64 {
        self.inner.bulk_viscosity
    }

    /// The model's own parameters: {"alpha", "beta"} or {"mu", "lambda"} [Pa].
    fn parameters(&self) -> Vec<(&'static str, f64)> {
        match self.inner.elastic {
            ElasticModel::LiesenfeldStolfi(LiesenfeldStolfi { alpha, beta }) => vec![("alpha", alpha), ("beta", beta)],
            ElasticModel::StableNeoHookean(m @ StableNeoHookean { .. }) => vec![("mu", m.mu), ("lambda", m.lambda)],
            ElasticModel::NeoHookean(m) => vec![("mu", m.lame.mu), ("lambda", m.lame.lambda)],
            ElasticModel::StVenantKirchhoff(m) => vec![("mu", m.lame.mu), ("lambda", m.lame.lambda)],
            ElasticModel::FixedCorotated(m) => vec![("mu", m.lame.mu), ("lambda", m.lame.lambda)],
        }
    }

    /// Small-strain moduli: (young [Pa], poisson, bulk [Pa], shear [Pa]).
    fn moduli(&self) -> (f64, f64, f64, f64) {
        let m = self.inner.elastic.moduli();
        (m.young(), m.poisson(), m.bulk, m.shear)
    }

    /// ψ(C) [J/m³] for C of shape (k,3,3); returns shape (k,).
    fn energy_density<'py>(&self, py: Python<'py>, c: PyReadonlyArray3<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let cs = read_c(&c)?;
        Ok(Array1::from_iter(cs.iter().map(|c| self.inner.elastic.energy_density(c))).into_pyarray(py))
    }

    /// P(C) = ∂ψ/∂C [Pa] for C of shape (k,3,3); returns shape (k,3,3).
    fn stress<'py>(&self, py: Python<'py>, c: PyReadonlyArray3<'py, f64>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let cs = read_c(&c)?;
        let mut out = Array3::<f64>::zeros((cs.len(), 3, 3));
        for (k, c) in cs.iter().enumerate() {
            let p = self.inner.elastic.stress(c);
            for i in 0..3 {
                for j in 0..3 {
                    out[[k, i, j]] = p[(i, j)];
                }
            }
        }
        Ok(out.into_pyarray(py))
    }

    /// ∂P/∂C [Pa] for C of shape (k,3,3); returns shape (k,3,3,3,3), entry [k,i,j,m,n] = ∂P_ij/∂C_mn.
    fn stress_derivative<'py>(&self, py: Python<'py>, c: PyReadonlyArray3<'py, f64>) -> PyResult<Bound<'py, PyArray5<f64>>> {
        let cs = read_c(&c)?;
        let mut out = Array5::<f64>::zeros((cs.len(), 3, 3, 3, 3));
        for (k, c) in cs.iter().enumerate() {
            let a = self.inner.elastic.stress_derivative(c);
            for (i, j, m, n) in itertools_product() {
                out[[k, i, j, m, n]] = a[(3 * j + i, 3 * n + m)];
            }
        }
        Ok(out.into_pyarray(py))
    }
}

/// Every (i, j, m, n) in 0..3⁴.
fn itertools_product() -> impl Iterator<Item = (usize, usize, usize, usize)> {
    (0..81).map(|k| (k / 27, (k / 9) % 3, (k / 3) % 3, k % 3))
}
