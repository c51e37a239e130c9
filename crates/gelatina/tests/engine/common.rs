//! Shared scene builders for the integration tests.

use std::sync::Arc;

use gelatina::mesh::{box_grid, torus, BoxParams, TetsPerCube, TorusParams};
use gelatina::{Material, Model, ModelBuilder};

/// A soft box of 2×1×1 cells (6 tets each) of side 0.5 m.
pub fn small_box() -> gelatina::TetMesh {
    box_grid(&BoxParams { size: [1.0, 0.5, 0.5], cells: [2, 1, 1], tets_per_cube: TetsPerCube::Six }).unwrap()
}

/// The benchmark torus material: E = 1e5 Pa, ν = 0.3, ρ = 1000 kg/m³.
pub fn torus_material() -> Material {
    Material::liesenfeld_stolfi_from_young(1e5, 0.3, 1000.0).unwrap()
}

/// The paper's torus hanging from vertex 0, under gravity.
pub fn hanging_torus(material: Material) -> Arc<Model> {
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let body = b.add_body("torus", torus(&TorusParams::default()).unwrap(), material).unwrap();
    b.pin(body, &[0]).unwrap();
    // This soft torus, hanging from one vertex, stretches until its two sides meet (after about
    // 0.9 s); the tests that use it are about the elastic system alone, so it does not collide
    // with itself.
    b.disable_collision(body, body).unwrap();
    Arc::new(b.finalize().unwrap())
}

/// The small box of 0.5 m cells under gravity, pinned at vertices 0 and 3 (a wobbling
/// cantilever), without self-collision.
pub fn wobbling_box() -> Arc<Model> {
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let body = b.add_body("box", small_box(), torus_material()).unwrap();
    b.pin(body, &[0, 3]).unwrap();
    b.disable_collision(body, body).unwrap();
    Arc::new(b.finalize().unwrap())
}

/// Positions at time `t` of a run of `model` with `kind` and `tol` (the frame at exactly t).
pub fn positions_at(model: &Arc<Model>, kind: gelatina::IntegratorKind, tol: gelatina::Tolerances, t: f64) -> Vec<gelatina::Vec3> {
    let mut sim = gelatina::Simulator::new(model.clone(), kind, tol).unwrap();
    sim.set_stop_time(t);
    sim.advance_to(t).unwrap_or_else(|e| panic!("{kind:?} {tol:?}: {e}"));
    sim.frame_positions().to_vec()
}

/// The Euclidean distance between two position arrays [m].
pub fn distance(a: &[gelatina::Vec3], b: &[gelatina::Vec3]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p - q).norm_squared()).sum::<f64>().sqrt()
}
