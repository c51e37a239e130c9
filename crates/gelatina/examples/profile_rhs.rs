//! Evaluates the right-hand side of the benchmark torus many times: a harness for profilers
//! (`valgrind --tool=callgrind target/release/examples/profile_rhs`), whose instruction counts do
//! not depend on how busy the machine is.

use gelatina::dynamics::{acceleration, DynamicsWorkspace};
use gelatina::mesh::{torus, TorusParams};
use gelatina::{Material, ModelBuilder, Vec3};

/// Evaluations per run.
const EVALUATIONS: usize = 2000;

fn main() {
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let material = Material::liesenfeld_stolfi_from_young(1e5, 0.3, 1000.0).expect("valid material");
    let body = b.add_body("torus", torus(&TorusParams::default()).expect("valid torus"), material).expect("one body");
    b.pin(body, &[0]).expect("vertex 0 exists");
    let model = b.finalize().expect("the model builds");
    let x: Vec<Vec3> = model.mesh.vertex_rest_x.iter().map(|p| Vec3::new(1.01 * p.x, p.y, 0.99 * p.z)).collect();
    let v = vec![Vec3::zeros(); model.vertex_count()];
    let mut a = vec![Vec3::zeros(); model.vertex_count()];
    let mut ws = DynamicsWorkspace::new(&model);
    let mut check = 0.0;
    for _ in 0..EVALUATIONS {
        acceleration(&model, 0.0, 0.0, &x, &v, &mut ws, &mut a).expect("the state is admissible");
        check += a[1].z;
    }
    println!("{EVALUATIONS} evaluations, checksum {check:.6e}");
}
