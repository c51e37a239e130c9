//! Batched narrow-phase CCD on numpy arrays (without the GIL).

use gelatina::collision::{ccd, CcdOptions, PairKind};
use gelatina::Vec3;
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray3};
use pyo3::prelude::*;

use crate::errors::GelatinaError;

fn parse_kind(kind: &str) -> PyResult<PairKind> {
    match kind {
        "vertex-face" => Ok(PairKind::VertexFace),
        "edge-edge" => Ok(PairKind::EdgeEdge),
        other => Err(GelatinaError::new_err(format!("unknown query kind '{other}'; use 'vertex-face' or 'edge-edge'"))),
    }
}

fn read_queries(q: &PyReadonlyArray3<'_, f64>) -> PyResult<Vec<[Vec3; 8]>> {
    let a = q.as_array();
    if a.ndim() != 3 || a.shape()[1] != 8 || a.shape()[2] != 3 {
        return Err(GelatinaError::new_err(format!("queries must have shape (k, 8, 3); got {:?}", a.shape())));
    }
    if let Some((k, _)) = a.outer_iter().enumerate().find(|(_, row)| row.iter().any(|c| !c.is_finite())) {
        return Err(GelatinaError::new_err(format!("query {k} has a non-finite coordinate")));
    }
    Ok(a.outer_iter().map(|row| std::array::from_fn(|i| Vec3::new(row[[i, 0]], row[[i, 1]], row[[i, 2]]))).collect())
}

fn query(kind: PairKind, p: &[Vec3; 8], options: &CcdOptions) -> Option<f64> {
    ccd(kind, &[p[0], p[1], p[2], p[3]], &[p[4], p[5], p[6], p[7]], options)
}

/// Seconds per pass over all queries on one thread (for `gelatina bench`).
#[pyfunction]
pub fn bench_ccd(py: Python<'_>, kind: &str, q: PyReadonlyArray3<'_, f64>, repeats: usize) -> PyResult<f64> {
    let (kind, points) = (parse_kind(kind)?, read_queries(&q)?);
    let options = CcdOptions::default();
    Ok(py.detach(|| {
        let start = std::time::Instant::now();
        for _ in 0..repeats.max(1) {
            for p in &points {
                std::hint::black_box(query(kind, p, &options));
            }
        }
        start.elapsed().as_secs_f64() / repeats.max(1) as f64
    }))
}

/// Queries `q` (k, 8, 3): four points at t = 0, then the same four at t = 1, in the benchmark's
/// row order; returns (hit (k,), time of impact (k,), NaN where there is no hit).
#[pyfunction]
#[pyo3(signature = (kind, q, min_distance=0.0))]
#[allow(clippy::type_complexity)]
pub fn ccd_batch<'py>(
    py: Python<'py>,
    kind: &str,
    q: PyReadonlyArray3<'py, f64>,
    min_distance: f64,
) -> PyResult<(Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<f64>>)> {
    let kind = parse_kind(kind)?;
    if !(min_distance.is_finite() && min_distance >= 0.0) {
        return Err(GelatinaError::new_err(format!("min_distance = {min_distance} is invalid: use a finite distance ≥ 0")));
    }
    let points = read_queries(&q)?;
    let options = CcdOptions { min_distance };
    let toi: Vec<Option<f64>> = py.detach(|| points.iter().map(|p| query(kind, p, &options)).collect());
    let hit = Array1::from_iter(toi.iter().map(Option::is_some)).into_pyarray(py);
    let time = Array1::from_iter(toi.iter().map(|t| t.unwrap_or(f64::NAN))).into_pyarray(py);
    Ok((hit, time))
}

/// Registers the functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(ccd_batch, m)?)?;
    m.add_function(wrap_pyfunction!(bench_ccd, m)?)
}
