//! Timing kernels for `gelatina bench`: the force loop, the mass solve, and a memory-bandwidth
//! baseline, each on a chosen number of threads. The Python side repeats and takes medians.

use std::time::Instant;

use gelatina::dynamics::DynamicsWorkspace;
use gelatina::force::{tet_forces_with, ForceKernel};
use gelatina::Vec3;
use pyo3::prelude::*;

use crate::errors::GelatinaError;
use crate::model::Model;

fn pool(threads: usize) -> PyResult<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| GelatinaError::new_err(e.to_string()))
}

/// The force kernel named `name`: "lanes" (what runs use: SIMD on the widest instruction set
/// found) or "per-tet" (the scalar reference).
fn kernel(name: &str) -> PyResult<ForceKernel> {
    match name {
        "lanes" => Ok(ForceKernel::native()),
        "per-tet" => Ok(ForceKernel::PerTet),
        _ => Err(GelatinaError::new_err(format!("unknown force kernel {name:?}: use \"lanes\" or \"per-tet\""))),
    }
}

/// Tets the lane kernel computes at once on this machine (8 with AVX-512, 4 with AVX2, else 1).
#[pyfunction]
fn force_kernel_lanes() -> usize {
    ForceKernel::native().lanes()
}

/// Seconds per evaluation of the force loop (elastic + viscous forces on every vertex) by
/// `kernel` ("lanes" or "per-tet") over `evaluations` evaluations on `threads` threads, at a
/// slightly deformed state.
#[pyfunction]
#[pyo3(signature = (model, evaluations, threads, kernel_name = "lanes"))]
fn bench_force_loop(py: Python<'_>, model: &Model, evaluations: usize, threads: usize, kernel_name: &str) -> PyResult<f64> {
    let m = model.inner.clone();
    let pool = pool(threads)?;
    let kernel = kernel(kernel_name)?;
    Ok(py.detach(|| {
        let x: Vec<Vec3> = m.mesh.vertex_rest_x.iter().map(|p| Vec3::new(1.01 * p.x, p.y, 0.99 * p.z)).collect();
        let v = vec![Vec3::zeros(); m.vertex_count()];
        let mut ws = DynamicsWorkspace::new(&m);
        pool.install(|| {
            // Warm up once (the pool's threads start, caches fill).
            tet_forces_with(&m.elastic, kernel, &x, &v, &mut ws.force);
            let start = Instant::now();
            for _ in 0..evaluations {
                std::hint::black_box(tet_forces_with(&m.elastic, kernel, &x, &v, &mut ws.force));
            }
            start.elapsed().as_secs_f64() / evaluations.max(1) as f64
        })
    }))
}

/// Seconds per full right-hand side evaluation (force loop, gather, gravity, mass solve).
#[pyfunction]
fn bench_acceleration(py: Python<'_>, model: &Model, evaluations: usize, threads: usize) -> PyResult<f64> {
    let m = model.inner.clone();
    let pool = pool(threads)?;
    Ok(py.detach(|| {
        let x = m.mesh.vertex_rest_x.clone();
        let v = vec![Vec3::zeros(); m.vertex_count()];
        let mut a = vec![Vec3::zeros(); m.vertex_count()];
        let mut ws = DynamicsWorkspace::new(&m);
        pool.install(|| {
            let _ = gelatina::dynamics::acceleration(&m, 0.0, 0.0, &x, &v, &mut ws, &mut a);
            let start = Instant::now();
            for _ in 0..evaluations {
                let _ = std::hint::black_box(gelatina::dynamics::acceleration(&m, 0.0, 0.0, &x, &v, &mut ws, &mut a));
            }
            start.elapsed().as_secs_f64() / evaluations.max(1) as f64
        })
    }))
}

/// Relative change of the force between two benchmarked mass solves: about what it is between
/// stages of a step (the solve starts from the last solution, and an iterative one stops sooner
/// the closer that is).
const SOLVE_FORCE_DRIFT: f64 = 1e-3;

/// Seconds per mass solve (3 right-hand sides) of the free block, and the iterations per solve
/// (Chebyshev; 0 for a direct solve), each force `SOLVE_FORCE_DRIFT` away from the last.
#[pyfunction]
fn bench_mass_solve(py: Python<'_>, model: &Model, evaluations: usize) -> PyResult<(f64, f64)> {
    let m = model.inner.clone();
    Ok(py.detach(|| {
        let n = m.vertex_count();
        let base: Vec<Vec3> = (0..n).map(|i| Vec3::new(1.0, (i as f64).sin(), -1.0)).collect();
        let drift: Vec<Vec3> = (0..n).map(|i| Vec3::new((0.7 * i as f64).cos(), 1.0, (1.3 * i as f64).sin()) * SOLVE_FORCE_DRIFT).collect();
        let forces: Vec<Vec<Vec3>> =
            (0..=evaluations).map(|k| base.iter().zip(&drift).map(|(b, d)| b + d * b.norm() * k as f64).collect()).collect();
        let mut a = vec![Vec3::zeros(); n];
        let mut ws = DynamicsWorkspace::new(&m);
        m.mass.solver.solve(&forces[0], &mut a, &mut ws.mass);
        let before = ws.mass.total_iterations;
        let start = Instant::now();
        for f in &forces[1..] {
            m.mass.solver.solve(std::hint::black_box(f), &mut a, &mut ws.mass);
        }
        let count = evaluations.max(1) as f64;
        (start.elapsed().as_secs_f64() / count, (ws.mass.total_iterations - before) as f64 / count)
    }))
}

/// Memory bandwidth baseline [bytes/s]: a STREAM-like triad `a = b + s c` over `megabytes` MB
/// per array, on `threads` threads.
#[pyfunction]
fn bench_stream(py: Python<'_>, megabytes: usize, repeats: usize, threads: usize) -> PyResult<f64> {
    use rayon::prelude::*;
    let pool = pool(threads)?;
    Ok(py.detach(|| {
        let n = megabytes * (1 << 20) / 8;
        let b = vec![1.0f64; n];
        let c = vec![2.0f64; n];
        let mut a = vec![0.0f64; n];
        pool.install(|| {
            let triad = |a: &mut [f64]| {
                a.par_chunks_mut(1 << 16).zip(b.par_chunks(1 << 16)).zip(c.par_chunks(1 << 16)).for_each(|((a, b), c)| {
                    for ((ai, bi), ci) in a.iter_mut().zip(b).zip(c) {
                        *ai = bi + 3.0 * ci;
                    }
                })
            };
            triad(&mut a);
            let start = Instant::now();
            for _ in 0..repeats {
                triad(std::hint::black_box(&mut a));
            }
            (3 * 8 * n * repeats) as f64 / start.elapsed().as_secs_f64()
        })
    }))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(bench_force_loop, m)?)?;
    m.add_function(wrap_pyfunction!(force_kernel_lanes, m)?)?;
    m.add_function(wrap_pyfunction!(bench_acceleration, m)?)?;
    m.add_function(wrap_pyfunction!(bench_mass_solve, m)?)?;
    m.add_function(wrap_pyfunction!(bench_stream, m)?)?;
    Ok(())
}
