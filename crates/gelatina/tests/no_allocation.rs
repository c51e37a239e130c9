//! The step loop allocates nothing: every buffer lives in the Simulator's workspace.
//! A binary of its own, because it installs a counting global allocator.

#[allow(dead_code)] // this binary uses only part of the shared builders
#[path = "engine/common.rs"]
mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use gelatina::constraint::{Constraint, ConstraintKind, Interpolation, Keyframes, Motion};
use gelatina::force::Drag;
use gelatina::mass::MassSolveMethod;
use gelatina::mesh::{box_grid, BoxParams};
use gelatina::{IntegratorKind, ModelBuilder, Simulator, Tolerances, Vec3, VertexId};

/// Counts every allocation of the test process.
struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_while_stepping(model: Arc<gelatina::Model>, kind: IntegratorKind) -> usize {
    let fixed_step = (!kind.is_adaptive()).then_some(2e-3);
    let mut sim = Simulator::new(model, kind, Tolerances { rtol: 1e-5, atol: 1e-8, fixed_step, ..Default::default() }).unwrap();
    // Warm up: the first parallel call starts rayon's thread pool.
    sim.advance_to(0.01).unwrap();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    sim.advance_to(0.05).unwrap();
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(sim.stats().steps > 5);
    after - before
}

#[test]
fn stepping_allocates_nothing() {
    // One test function, so that no other test allocates while we count.
    for kind in [IntegratorKind::Rkf45, IntegratorKind::Dopri5] {
        // Small model: sequential loop, Cholesky mass solve; self-collision on, so that contact
        // detection (refits, broad phase, CCD) runs at every step.
        let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
        let material = common::torus_material().with_viscosity(1.0, 1.0).unwrap();
        let body = b.add_body("torus", gelatina::mesh::torus(&gelatina::mesh::TorusParams::default()).unwrap(), material).unwrap();
        b.pin(body, &[0]).unwrap();
        let small = Arc::new(b.finalize().unwrap());
        assert!(!small.collision.surfaces.pairs.is_empty());
        assert_eq!(allocations_while_stepping(small, kind), 0, "{kind:?}, torus");
    }
    // Every kind of constraint and external force, with events (a linear path, an impulse).
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let mesh = common::small_box();
    let x = mesh.vertex_x.clone();
    let body = b.add_body("box", mesh, common::torus_material()).unwrap();
    let keys = [(0.0, Vec3::zeros()), (0.02, Vec3::new(0.0, 0.0, 0.01)), (0.04, Vec3::zeros())];
    b.prescribe(&[VertexId(0)], Motion::Displacement(Keyframes::new(&keys, Interpolation::Linear, "path").unwrap())).unwrap();
    b.add_constraint(Constraint {
        name: "rod".into(),
        kind: ConstraintKind::Distance { a: 1, b: 5, length: (x[1] - x[5]).norm() },
        compliance: 0.0,
    })
    .unwrap();
    b.add_constraint(Constraint {
        name: "slide".into(),
        kind: ConstraintKind::Plane { vertex: 2, point: x[2], normal: Vec3::z() },
        compliance: 0.0,
    })
    .unwrap();
    b.add_constraint(Constraint {
        name: "soft".into(),
        kind: ConstraintKind::Plane { vertex: 3, point: x[3], normal: Vec3::x() },
        compliance: 1e-4,
    })
    .unwrap();
    b.drag(Drag { linear: 0.5, quadratic: 1.0, medium_density: 1.2, wind: Vec3::new(1.0, 0.0, 0.0) }).unwrap();
    b.add_spring(VertexId(4), Keyframes::new(&keys, Interpolation::Smooth, "anchor").unwrap(), 10.0, 0.1).unwrap();
    b.add_impulse(&[VertexId(6)], Vec3::new(0.0, 0.01, 0.0), 0.03).unwrap();
    let _ = body;
    let model = Arc::new(b.finalize().unwrap());
    assert_eq!(allocations_while_stepping(model, IntegratorKind::Rkf45), 0, "constraints and external forces");
    // Large enough for the parallel loop, with the Chebyshev solve.
    let mesh = box_grid(&BoxParams { size: [2.0, 1.0, 1.0], cells: [16, 8, 8], ..Default::default() }).unwrap();
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    b.mass_solve(MassSolveMethod::Chebyshev);
    let body = b.add_body("box", mesh, common::torus_material()).unwrap();
    b.pin(body, &[0]).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    assert!(model.tet_count() >= gelatina::force::PARALLEL_MIN_TETS);
    let n = allocations_while_stepping(model, IntegratorKind::Dopri5);
    assert_eq!(n, 0, "parallel loop allocated {n} times");
    // The implicit methods: Newton, its sparse factorization and line search, with viscosity,
    // drag, a spring, a prescribed path, an impulse and a plane barrier.
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    let material = gelatina::Material::from_young("neo-hookean", 1e5, 0.3, 1000.0).unwrap().with_viscosity(1.0, 1.0).unwrap();
    let mut mesh = common::small_box();
    mesh.translate(Vec3::new(0.0, 0.0, 0.26));
    let body = b.add_body("box", mesh, material).unwrap();
    b.disable_collision(body, body).unwrap();
    b.prescribe(&[VertexId(0)], Motion::Displacement(Keyframes::new(&keys, Interpolation::Linear, "path").unwrap())).unwrap();
    b.drag(Drag { linear: 0.5, quadratic: 1.0, medium_density: 1.2, wind: Vec3::new(1.0, 0.0, 0.0) }).unwrap();
    b.add_spring(VertexId(4), Keyframes::new(&keys, Interpolation::Smooth, "anchor").unwrap(), 10.0, 0.1).unwrap();
    b.add_impulse(&[VertexId(6)], Vec3::new(0.0, 0.01, 0.0), 0.03).unwrap();
    b.add_distance("rod", VertexId(1), VertexId(5), 0.0).unwrap();
    let x3 = common::small_box().vertex_x[3];
    b.add_plane_constraint("soft slide", VertexId(3), x3 + Vec3::new(0.0, 0.0, 0.26), Vec3::x(), 1e-4).unwrap();
    b.add_plane(
        [0.0; 3],
        [0.0, 0.0, 1.0],
        gelatina::collision::ContactMaterial { static_friction: 0.0, kinetic_friction: 0.0, restitution: 0.0 },
    )
    .unwrap();
    let model = Arc::new(b.finalize().unwrap());
    for kind in [IntegratorKind::TrBdf2, IntegratorKind::ImplicitEuler, IntegratorKind::Bdf2] {
        let n = allocations_while_stepping(model.clone(), kind);
        assert_eq!(n, 0, "{kind:?} allocated {n} times");
    }
}
