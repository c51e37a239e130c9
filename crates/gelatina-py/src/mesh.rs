//! Mesh building and validation.

use gelatina::mesh::{self, BoxParams, Surface, TetsPerCube, TorusParams};
use gelatina::{TetMesh, Vec3};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::errors::{to_py, GelatinaError};

type MeshArrays<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>);

/// Reads (n,3) vertices and (k,4) tets without validating the mesh.
pub fn mesh_from_arrays(vertices: &PyReadonlyArray2<'_, f64>, tets: &PyReadonlyArray2<'_, i64>) -> PyResult<TetMesh> {
    let v = vertices.as_array();
    let t = tets.as_array();
    if v.ncols() != 3 {
        return Err(GelatinaError::new_err(format!("vertices must have shape (n, 3); got (n, {})", v.ncols())));
    }
    if t.ncols() != 4 {
        return Err(GelatinaError::new_err(format!("tets must have shape (k, 4); got (k, {})", t.ncols())));
    }
    let vertex_x = v.rows().into_iter().map(|r| Vec3::new(r[0], r[1], r[2])).collect();
    let mut tet_vertices = Vec::with_capacity(t.nrows());
    for (i, r) in t.rows().into_iter().enumerate() {
        let mut tet = [0usize; 4];
        for k in 0..4 {
            if r[k] < 0 {
                return Err(GelatinaError::new_err(format!("tet {i} refers to vertex {}; vertex indices must be 0 or greater", r[k])));
            }
            tet[k] = r[k] as usize;
        }
        tet_vertices.push(tet);
    }
    Ok(TetMesh { vertex_x, tet_vertices })
}

/// Converts a mesh to numpy arrays.
pub fn mesh_to_arrays<'py>(py: Python<'py>, m: &TetMesh) -> MeshArrays<'py> {
    (vec3_array(py, &m.vertex_x), index_array(py, m.tet_vertices.iter().map(|t| t.to_vec()), 4))
}

/// (n,3) float64 array from vectors.
pub fn vec3_array<'py>(py: Python<'py>, v: &[Vec3]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = v.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    Array2::from_shape_vec((v.len(), 3), flat).expect("the shape matches the data").into_pyarray(py)
}

/// (rows, width) int64 array from index rows.
pub fn index_array(py: Python<'_>, rows: impl Iterator<Item = Vec<usize>>, width: usize) -> Bound<'_, PyArray2<i64>> {
    let flat: Vec<i64> = rows.flat_map(|r| r.into_iter().map(|i| i as i64)).collect();
    let n = flat.len() / width;
    Array2::from_shape_vec((n, width), flat).expect("the shape matches the data").into_pyarray(py)
}

/// Validates a mesh: returns (vertices, tets) with negatively oriented tets reordered (and
/// unreferenced vertices removed when asked). Raises GelatinaError naming the bad tet or vertex.
#[pyfunction]
#[pyo3(signature = (vertices, tets, drop_unreferenced=false))]
fn validate_mesh<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    tets: PyReadonlyArray2<'py, i64>,
    drop_unreferenced: bool,
) -> PyResult<MeshArrays<'py>> {
    let raw = mesh_from_arrays(&vertices, &tets)?;
    let m = if drop_unreferenced {
        TetMesh::new_dropping_unreferenced(raw.vertex_x, raw.tet_vertices)
    } else {
        TetMesh::new(raw.vertex_x, raw.tet_vertices)
    }
    .map_err(to_py)?;
    Ok(mesh_to_arrays(py, &m))
}

/// The paper's torus: (vertices, tets).
#[pyfunction]
#[pyo3(signature = (segments=20, sides=8, major_radius=1.0, minor_radius=0.3))]
fn torus_mesh(py: Python<'_>, segments: usize, sides: usize, major_radius: f64, minor_radius: f64) -> PyResult<MeshArrays<'_>> {
    let m = mesh::torus(&TorusParams { segments, sides, major_radius, minor_radius }).map_err(to_py)?;
    Ok(mesh_to_arrays(py, &m))
}

/// A box grid centred at the origin: (vertices, tets).
#[pyfunction]
#[pyo3(signature = (size=(1.0, 1.0, 1.0), cells=(1, 1, 1), tets_per_cube=6))]
fn box_mesh(py: Python<'_>, size: (f64, f64, f64), cells: (usize, usize, usize), tets_per_cube: usize) -> PyResult<MeshArrays<'_>> {
    let tets_per_cube = match tets_per_cube {
        5 => TetsPerCube::Five,
        6 => TetsPerCube::Six,
        other => return Err(GelatinaError::new_err(format!("tets_per_cube = {other} is invalid: use 5 or 6"))),
    };
    let m =
        mesh::box_grid(&BoxParams { size: [size.0, size.1, size.2], cells: [cells.0, cells.1, cells.2], tets_per_cube }).map_err(to_py)?;
    Ok(mesh_to_arrays(py, &m))
}

/// One tet with edge length `edge` [m] at the origin: (vertices, tets).
#[pyfunction]
#[pyo3(signature = (edge=1.0))]
fn single_tet_mesh(py: Python<'_>, edge: f64) -> PyResult<MeshArrays<'_>> {
    if !(edge.is_finite() && edge > 0.0) {
        return Err(GelatinaError::new_err(format!("edge = {edge} is invalid: use a positive length in metres")));
    }
    Ok(mesh_to_arrays(py, &mesh::single_tet(edge)))
}

/// Boundary of a valid mesh: (faces (f,3), face_tet (f,), edges (e,2), vertices (s,)).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn surface<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    tets: PyReadonlyArray2<'py, i64>,
) -> PyResult<(Bound<'py, PyArray2<i64>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray2<i64>>, Bound<'py, PyArray1<i64>>)> {
    let m = mesh_from_arrays(&vertices, &tets)?;
    let m = TetMesh::new(m.vertex_x, m.tet_vertices).map_err(to_py)?;
    let s = Surface::of(&m);
    let to1 = |v: &[usize]| v.iter().map(|&i| i as i64).collect::<Vec<i64>>().into_pyarray(py);
    Ok((
        index_array(py, s.face_vertices.iter().map(|f| f.to_vec()), 3),
        to1(&s.face_tet),
        index_array(py, s.edge_vertices.iter().map(|e| e.to_vec()), 2),
        to1(&s.vertices),
    ))
}

/// Welds vertices closer than `tolerance` [m]: (vertices, tets, old→new index map).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn glue_mesh<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    tets: PyReadonlyArray2<'py, i64>,
    tolerance: f64,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>, Bound<'py, PyArray1<i64>>)> {
    let m = mesh_from_arrays(&vertices, &tets)?;
    let (glued, map) = mesh::glue(&m, tolerance).map_err(to_py)?;
    let (v, t) = mesh_to_arrays(py, &glued);
    Ok((v, t, map.iter().map(|&i| i as i64).collect::<Vec<i64>>().into_pyarray(py)))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("MAX_PRIMITIVE_TETS", gelatina::mesh::MAX_PRIMITIVE_TETS)?;
    m.add_function(wrap_pyfunction!(validate_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(torus_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(box_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(single_tet_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(surface, m)?)?;
    m.add_function(wrap_pyfunction!(glue_mesh, m)?)?;
    Ok(())
}
