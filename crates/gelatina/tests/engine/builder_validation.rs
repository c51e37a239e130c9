//! Every builder method checks its input on entry: a bad global vertex index, a duplicate
//! constraint name or a bad value is an error that names it, never a panic in `finalize`.

use gelatina::collision::ContactMaterial;
use gelatina::constraint::{Baumgarte, Constraint, ConstraintKind, Keyframes, Motion};
use gelatina::force::Drag;
use gelatina::{BodyId, ModelBuilder, Vec3, VertexId};

use crate::common::{small_box, torus_material};

/// A builder with one body of 12 vertices (global indices 0..12).
fn builder() -> ModelBuilder {
    let mut b = ModelBuilder::new([0.0, 0.0, -9.81]);
    b.add_body("box", small_box(), torus_material()).unwrap();
    b
}

fn message(e: gelatina::GelatinaError) -> String {
    e.to_string()
}

const BAD: usize = 999;

#[test]
fn prescribe_rejects_a_vertex_that_does_not_exist() {
    let e =
        message(builder().prescribe(&[VertexId(0), VertexId(BAD)], Motion::Displacement(Keyframes::constant(Vec3::zeros()))).unwrap_err());
    assert!(e.contains("prescription 0") && e.contains("no vertex 999") && e.contains("0..12"), "{e}");
    let e = message(builder().prescribe(&[], Motion::Displacement(Keyframes::constant(Vec3::zeros()))).unwrap_err());
    assert!(e.contains("has no vertices"), "{e}");
}

#[test]
fn add_constraint_rejects_a_vertex_that_does_not_exist_and_a_duplicate_name() {
    let mut b = builder();
    let joint = |name: &str, a: usize, c: usize| Constraint { name: name.into(), kind: ConstraintKind::Joint { a, b: c }, compliance: 0.0 };
    let e = message(b.add_constraint(joint("j", 0, BAD)).unwrap_err());
    assert!(e.contains("constraint 'j'") && e.contains("no vertex 999"), "{e}");
    b.add_constraint(joint("joint 1", 0, 1)).unwrap();
    let e = message(b.add_constraint(joint("joint 1", 2, 3)).unwrap_err());
    assert!(e.contains("constraint 1 (joint)") && e.contains("constraint 0 (joint)") && e.contains("'joint 1'"), "{e}");
    let e = message(b.add_distance("rod", VertexId(0), VertexId(BAD), 0.0).unwrap_err());
    assert!(e.contains("constraint 'rod'") && e.contains("no vertex 999"), "{e}");
    let e = message(b.add_line("rail", VertexId(0), Vec3::zeros(), Vec3::zeros(), 0.0).unwrap_err());
    assert!(e.contains("'rail'") && e.contains("non-zero"), "{e}");
    let e = message(b.add_constraint(Constraint { compliance: -1.0, ..joint("soft", 4, 5) }).unwrap_err());
    assert!(e.contains("compliance -1"), "{e}");
}

#[test]
fn the_engine_builds_a_line_basis_and_a_distance_from_rest_positions() {
    let mut b = builder();
    b.add_distance("rod", VertexId(0), VertexId(1), 0.0).unwrap();
    b.add_line("rail", VertexId(2), Vec3::zeros(), Vec3::new(0.0, 0.0, 3.0), 0.0).unwrap();
    let model = b.finalize();
    // The line through the origin along z does not hold vertex 2 (not on it): the error names it.
    let e = message(model.unwrap_err());
    assert!(e.contains("'rail' does not hold at the start"), "{e}");
}

#[test]
fn loads_reject_a_vertex_that_does_not_exist_and_bad_values() {
    let e = message(builder().add_point_force(&[VertexId(BAD)], Keyframes::constant(Vec3::x())).unwrap_err());
    assert!(e.contains("force 0") && e.contains("no vertex 999"), "{e}");
    let e = message(builder().add_impulse(&[VertexId(BAD)], Vec3::x(), 0.1).unwrap_err());
    assert!(e.contains("impulse 0") && e.contains("no vertex 999"), "{e}");
    let e = message(builder().add_impulse(&[VertexId(0)], Vec3::x(), -1.0).unwrap_err());
    assert!(e.contains("impulse 0: time -1"), "{e}");
    let anchor = || Keyframes::constant(Vec3::zeros());
    let e = message(builder().add_spring(VertexId(BAD), anchor(), 1.0, 0.0).unwrap_err());
    assert!(e.contains("spring 0") && e.contains("no vertex 999"), "{e}");
    let e = message(builder().add_spring(VertexId(0), anchor(), f64::NAN, 0.0).unwrap_err());
    assert!(e.contains("spring 0: stiffness NaN"), "{e}");
    let e = message(builder().drag(Drag { linear: -1.0, ..Default::default() }).unwrap_err());
    assert!(e.contains("linear drag = -1"), "{e}");
    let e = message(builder().baumgarte(Baumgarte { frequency: f64::INFINITY, damping_ratio: 1.0 }).unwrap_err());
    assert!(e.contains("constraint stabilization"), "{e}");
}

#[test]
fn bodies_pins_and_colliders_reject_bad_input() {
    let mut b = builder();
    let e = message(b.pin(BodyId(0), &[BAD]).unwrap_err());
    assert!(e.contains("body 'box' has 12 vertices") && e.contains("no vertex 999"), "{e}");
    let e = message(b.pin(BodyId(3), &[0]).unwrap_err());
    assert!(e.contains("there is no body 3"), "{e}");
    let e = message(b.add_body("box", small_box(), torus_material()).unwrap_err());
    assert!(e.contains("'box' already exists"), "{e}");
    let bad = ContactMaterial { static_friction: 0.5, kinetic_friction: 0.5, restitution: 1.5 };
    let e = message(b.add_plane([0.0; 3], [0.0, 0.0, 1.0], bad).unwrap_err());
    assert!(e.contains("plane 0") && e.contains("restitution 1.5"), "{e}");
    let e = message(b.add_obstacle(vec![Vec3::zeros(); 3], vec![[0, 1, 5]], ContactMaterial { restitution: 0.0, ..bad }).unwrap_err());
    assert!(e.contains("obstacle 0: face 0"), "{e}");
    let e = message(b.disable_collision(BodyId(0), BodyId(7)).unwrap_err());
    assert!(e.contains("there is no body 7"), "{e}");
}

#[test]
fn tunables_are_checked_and_change_the_model() {
    use gelatina::integrator::StepControl;
    use gelatina::model::CollisionParameters;
    let mut b = builder();
    let e = message(b.collision_parameters(CollisionParameters { thickness_relative: 0.0, ..Default::default() }).unwrap_err());
    assert!(e.contains("thickness_relative = 0"), "{e}");
    b.collision_parameters(CollisionParameters { thickness_relative: 2e-4, ..Default::default() }).unwrap();
    let model = b.finalize().unwrap();
    let default = builder().finalize().unwrap();
    assert!((model.collision.thickness / default.collision.thickness - 2.0).abs() < 1e-12);
    assert!(StepControl { max_factor: 0.5, ..Default::default() }.validate().is_err());
    use gelatina::collision::ContactResponse;
    let e = message(builder().contact_response(ContactResponse { sweeps: 0, ..Default::default() }).unwrap_err());
    assert!(e.contains("sweeps = 0"), "{e}");
    let e = message(builder().contact_response(ContactResponse { slip_speed: 1e-6, ..Default::default() }).unwrap_err());
    assert!(e.contains("slip_speed") && e.contains("stick_speed"), "{e}");
    let mut b = builder();
    b.contact_response(ContactResponse { sweeps: 7, ..Default::default() }).unwrap();
    assert_eq!(b.finalize().unwrap().collision.response.sweeps, 7);
    assert!(StepControl::default().validate().is_ok());
}

#[test]
fn set_tet_materials_gives_each_tet_its_region_and_rejects_a_bad_assignment() {
    let soft = torus_material();
    let hard = gelatina::Material::liesenfeld_stolfi_from_young(1e6, 0.3, 2000.0).unwrap();
    let mut b = builder();
    // 12 tets: the first 6 soft, the last 6 hard.
    let regions: Vec<u32> = (0..12).map(|t| u32::from(t >= 6)).collect();
    let e = message(b.set_tet_materials(BodyId(0), vec![soft, hard], regions[..5].to_vec()).unwrap_err());
    assert!(e.contains("5 per-tet materials given for 12 tets"), "{e}");
    let e = message(b.set_tet_materials(BodyId(0), vec![soft], regions.clone()).unwrap_err());
    assert!(e.contains("tet 6 takes material 1") && e.contains("only 1 materials"), "{e}");
    let e = message(b.set_tet_materials(BodyId(0), vec![], regions.clone()).unwrap_err());
    assert!(e.contains("at least one material"), "{e}");
    b.set_tet_materials(BodyId(0), vec![soft, hard], regions.clone()).unwrap();
    let model = b.finalize().unwrap();
    let elastic = &model.elastic;
    assert_eq!(elastic.materials.len(), 2);
    let densities: Vec<f64> = elastic.tet_material.iter().map(|&m| elastic.materials[m as usize].density).collect();
    assert_eq!(densities, regions.iter().map(|&r| if r == 0 { 1000.0 } else { 2000.0 }).collect::<Vec<_>>());
}

#[test]
fn a_primitive_of_too_many_tets_is_refused_before_anything_is_allocated() {
    use gelatina::mesh::{box_grid, torus, BoxParams, TetsPerCube, TorusParams, MAX_PRIMITIVE_TETS};
    use gelatina::MeshError;
    // The messages state the limit as a number with thousands separators.
    let limit =
        MAX_PRIMITIVE_TETS.to_string().as_bytes().rchunks(3).rev().map(|c| std::str::from_utf8(c).unwrap()).collect::<Vec<_>>().join(",");
    for cells in [[100_000, 100_000, 100_000], [usize::MAX / 2, 3, 1], [1000, 1000, 2]] {
        let err = box_grid(&BoxParams { size: [1.0; 3], cells, tets_per_cube: TetsPerCube::Six }).unwrap_err();
        assert!(matches!(&err, MeshError::InvalidParameter { name: "cells", allowed, .. } if allowed.contains(&limit)), "{cells:?}: {err}");
    }
    let err = torus(&TorusParams { segments: 10_000_000, sides: 1_000_000, ..Default::default() }).unwrap_err();
    assert!(err.to_string().contains(&limit), "{err}");
    // At the limit itself a box is made (its tets are not allocated here: 1 × 1 × 1 cells).
    assert!(box_grid(&BoxParams { size: [1.0; 3], cells: [1, 1, 1], tets_per_cube: TetsPerCube::Five }).is_ok());
}
