//! Batched narrow-phase CCD on numpy arrays (without the GIL).

use gelatina::collision::{ccd, CcdOptions, PairKind};
use gelatina::Vec3;
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2, PyReadonlyArray3};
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
    m.add_function(wrap_pyfunction!(bench_ccd, m)?)?;
    m.add_function(wrap_pyfunction!(intersecting_triangles, m)?)
}

/// Pairs (i, j), i < j, of triangles (m, 3) over `points` (n, 3) that intersect (exact
/// predicates; touching counts), skipping pairs that share a vertex. `groups` (m,) names each
/// triangle's surface; with `between_groups_only`, triangles of one group are not checked
/// against each other.
#[pyfunction]
#[pyo3(signature = (points, triangles, groups, between_groups_only=false))]
pub fn intersecting_triangles<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    triangles: PyReadonlyArray2<'py, i64>,
    groups: Vec<usize>,
    between_groups_only: bool,
) -> PyResult<Vec<(usize, usize)>> {
    let (p, t) = (points.as_array(), triangles.as_array());
    if p.ncols() != 3 || t.ncols() != 3 {
        return Err(GelatinaError::new_err(format!("points must be (n, 3) and triangles (m, 3); got {:?} and {:?}", p.shape(), t.shape())));
    }
    if groups.len() != t.nrows() {
        return Err(GelatinaError::new_err(format!("groups has {} entries for {} triangles", groups.len(), t.nrows())));
    }
    let x: Vec<Vec3> = p.rows().into_iter().map(|r| Vec3::new(r[0], r[1], r[2])).collect();
    let mut faces = Vec::with_capacity(t.nrows());
    for (k, r) in t.rows().into_iter().enumerate() {
        if r.iter().any(|&i| i < 0 || i as usize >= x.len()) {
            return Err(GelatinaError::new_err(format!("triangle {k} has a vertex index outside 0..{}", x.len())));
        }
        faces.push([r[0] as usize, r[1] as usize, r[2] as usize]);
    }
    Ok(py.detach(|| gelatina::collision::intersecting_triangles(&x, &faces, &groups, |g, h| !between_groups_only || g != h)))
}
