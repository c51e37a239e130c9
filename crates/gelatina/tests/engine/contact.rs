//! Contact with static planes: impacts never add energy and bounce more with more restitution,
//! a body comes to rest on the floor with the floor carrying its weight, and Coulomb friction
//! on an incline holds below tan θ = μ and slides with the analytic acceleration above.

use std::sync::Arc;

use gelatina::collision::{BodyContact, ContactMaterial, ImpactResponse};
use gelatina::mesh::{box_grid, BoxParams, TetsPerCube};
use gelatina::{IntegratorKind, Material, Model, ModelBuilder, Simulator, Tolerances, Vec3};

const G: f64 = 9.81;

fn cube(size: f64, centre: Vec3) -> gelatina::TetMesh {
    let mut m = box_grid(&BoxParams { size: [size; 3], cells: [2, 2, 2], tets_per_cube: TetsPerCube::Six }).unwrap();
    m.vertex_x.iter_mut().for_each(|p| *p += centre);
    m
}

fn lowest(x: &[Vec3]) -> f64 {
    x.iter().map(|p| p.z).fold(f64::INFINITY, f64::min)
}

fn drop_model(restitution: f64, viscosity: f64) -> Arc<Model> {
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    let material = Material::liesenfeld_stolfi_from_young(1e6, 0.3, 1000.0).unwrap().with_viscosity(viscosity, 0.0).unwrap();
    b.add_body("cube", cube(0.2, Vec3::new(0.0, 0.0, 0.4)), material).unwrap();
    let contact = ContactMaterial { static_friction: 0.5, kinetic_friction: 0.5, restitution };
    b.add_plane([0.0; 3], [0.0, 0.0, 1.0], contact).unwrap();
    Arc::new(b.finalize().unwrap())
}

/// Lowest-vertex heights and mechanical energies (kinetic + elastic + gravitational) per frame.
fn drop(model: &Arc<Model>, duration: f64, fps: f64) -> (Simulator, Vec<f64>, Vec<f64>) {
    let mut sim = Simulator::new(model.clone(), IntegratorKind::Rkf45, Tolerances { rtol: 1e-6, ..Default::default() }).unwrap();
    let (mut heights, mut energies) = (Vec::new(), Vec::new());
    for k in 0..=(duration * fps) as usize {
        sim.advance_to(k as f64 / fps).unwrap();
        heights.push(lowest(sim.frame_positions()));
        let a = sim.audit();
        energies.push(a.kinetic + a.elastic + a.gravitational);
    }
    (sim, heights, energies)
}

#[test]
fn impacts_never_add_energy_and_more_restitution_bounces_higher() {
    let mut apexes = Vec::new();
    for e in [0.0, 0.5, 1.0] {
        let model = drop_model(e, 0.0);
        let (mut sim, heights, energies) = drop(&model, 0.6, 200.0);
        // Mechanical energy never rises: impacts and friction only take it. Between frames the
        // integration error may move it by a few rtol of the energy (rtol = 1e-6 here).
        let rise = energies.windows(2).map(|w| w[1] - w[0]).fold(f64::NEG_INFINITY, f64::max);
        assert!(rise < 1e-5 * energies[0].abs(), "e = {e}: energy rose by {rise:e} J");
        let a = sim.audit();
        assert!(a.contact_dissipated >= -1e-5 * energies[0].abs(), "e = {e}: contacts added energy: {a:?}");
        assert!(!sim.take_impulses().is_empty(), "e = {e}: no impulse recorded");
        let deepest = heights.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(deepest > -1e-4, "e = {e}: it went through the floor ({deepest:e} m)");
        let impact = heights.iter().position(|&h| h < 1e-3).expect("it lands");
        apexes.push(heights[impact..].iter().cloned().fold(f64::NEG_INFINITY, f64::max));
    }
    assert!(apexes[0] < apexes[1] && apexes[1] < apexes[2], "apexes {apexes:?}");
}

/// Centre-of-mass heights per frame of a stiff cube (E = 10 MPa) with rigid impacts, dropped
/// flat from rest with its bottom `drop` above the floor, with restitution e; and mechanical
/// energies per frame.
fn rigid_drop(e: f64, rotation: f64, duration: f64, fps: f64) -> (Vec<f64>, Vec<f64>) {
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    let material = Material::liesenfeld_stolfi_from_young(1e7, 0.3, 1000.0).unwrap();
    let (s, c) = rotation.sin_cos();
    let mut mesh = cube(0.2, Vec3::zeros());
    mesh.vertex_x.iter_mut().for_each(|p| *p = Vec3::new(c * p.x + s * p.z, p.y, -s * p.x + c * p.z + 0.4));
    let body = b.add_body("cube", mesh, material).unwrap();
    b.set_contact(body, true, BodyContact { impact: ImpactResponse::Rigid, ..Default::default() }).unwrap();
    let contact = ContactMaterial { static_friction: 0.5, kinetic_friction: 0.5, restitution: e };
    b.add_plane([0.0; 3], [0.0, 0.0, 1.0], contact).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let mut sim = Simulator::new(model.clone(), IntegratorKind::Rkf45, Tolerances { rtol: 1e-6, ..Default::default() }).unwrap();
    let (mut centres, mut energies) = (Vec::new(), Vec::new());
    for k in 0..=(duration * fps) as usize {
        sim.advance_to(k as f64 / fps).unwrap();
        let x = sim.frame_positions();
        centres.push(x.iter().zip(&model.mass.matrix.lumped).map(|(p, m)| p.z * m).sum::<f64>() / model.mass.matrix.total());
        let a = sim.audit();
        energies.push(a.kinetic + a.elastic + a.gravitational);
    }
    (centres, energies)
}

#[test]
fn a_stiff_body_with_rigid_impacts_bounces_to_e_squared_of_its_drop_height() {
    // Dropped from rest with its bottom 0.3 m up, the centre falls from 0.4 m to 0.1 m and
    // rises e² · 0.3 m after the impact. What separates the measured apex from that: the impact
    // happens at a gap of at most the touching distance (1e-4 of the model's 0.7 m size, 3.5e-5
    // m, about 1e-4 of the drop) and the apex is sampled at 1 ms (½ g (0.5 ms)² ≈ 1e-6 m).
    let drop = 0.3;
    for e in [0.0, 0.5, 0.8, 1.0] {
        let (centres, energies) = rigid_drop(e, 0.0, 0.6, 1000.0);
        let impact = centres.windows(2).position(|w| w[1] > w[0]).expect("it lands");
        let rise = centres[impact..].iter().cloned().fold(f64::NEG_INFINITY, f64::max) - 0.1;
        let ratio = rise / drop;
        assert!((ratio - e * e).abs() < 5e-4, "e = {e}: bounced to {ratio} of the drop height, e² = {}", e * e);
        let up = energies.windows(2).map(|w| w[1] - w[0]).fold(f64::NEG_INFINITY, f64::max);
        assert!(up < 1e-5 * energies[0].abs(), "e = {e}: energy rose by {up:e} J");
    }
}

#[test]
fn a_tilted_stiff_body_with_rigid_impacts_never_gains_energy_at_its_impacts() {
    // Landing on an edge, the impulse turns the cube: rotation and bounces, several contacts
    // at once when it lands flat again. Mechanical energy never rises (integration error aside,
    // a few rtol of it), and the cube does not go through the floor.
    for e in [0.5, 1.0] {
        let (centres, energies) = rigid_drop(e, 0.3, 1.0, 200.0);
        let up = energies.windows(2).map(|w| w[1] - w[0]).fold(f64::NEG_INFINITY, f64::max);
        assert!(up < 1e-5 * energies[0].abs(), "e = {e}: energy rose by {up:e} J");
        assert!(
            centres.iter().all(|&z| z > 0.09),
            "e = {e}: the centre went down to {:?}",
            centres.iter().cloned().fold(f64::INFINITY, f64::min)
        );
        assert!(energies.last().unwrap() < &(energies[0] - 1e-3 * energies[0].abs()) || e == 1.0, "e = {e}: no energy taken");
    }
}

#[test]
fn a_body_comes_to_rest_on_the_floor_which_carries_its_weight() {
    let model = drop_model(0.0, 500.0);
    let (mut sim, heights, _) = drop(&model, 2.0, 50.0);
    let speed = sim.frame_velocities().iter().map(|v| v.norm()).fold(0.0, f64::max);
    assert!(speed < 1e-3, "still moving at {speed} m/s");
    assert!(heights.last().unwrap().abs() < 1e-4, "resting at z = {}", heights.last().unwrap());
    let c = sim.frame_constraints().unwrap();
    let total: Vec3 = c.contacts.iter().map(|(_, f)| f).sum();
    let weight = model.mass.matrix.total() * G;
    assert!((total - Vec3::new(0.0, 0.0, weight)).norm() < 1e-3 * weight, "floor force {total:?}, weight {weight}");
}

/// Distance a block slides down an incline of angle θ with friction μ in `duration`, from rest.
fn slide(theta: f64, mu: f64, duration: f64) -> f64 {
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    let material = Material::liesenfeld_stolfi_from_young(1e6, 0.3, 1000.0).unwrap().with_viscosity(200.0, 0.0).unwrap();
    // The block sits on the incline: rotate a cube resting on z = 0 by θ about y.
    let (s, c) = theta.sin_cos();
    let mut mesh = cube(0.1, Vec3::new(0.0, 0.0, 0.05));
    mesh.vertex_x.iter_mut().for_each(|p| *p = Vec3::new(c * p.x + s * p.z, p.y, -s * p.x + c * p.z));
    b.add_body("block", mesh, material).unwrap();
    let contact = ContactMaterial { static_friction: mu, kinetic_friction: mu, restitution: 0.0 };
    b.add_plane([0.0; 3], [s, 0.0, c], contact).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let mut sim = Simulator::new(model.clone(), IntegratorKind::Rkf45, Tolerances { rtol: 1e-6, ..Default::default() }).unwrap();
    let centre = |x: &[Vec3]| x.iter().sum::<Vec3>() / x.len() as f64;
    let start = centre(sim.frame_positions());
    sim.advance_to(duration).unwrap();
    // Downhill: gravity's component along the plane, (cos θ, 0, −sin θ).
    let down = Vec3::new(c, 0.0, -s);
    (centre(sim.frame_positions()) - start).dot(&down)
}

#[test]
fn friction_holds_below_tan_theta_equals_mu_and_slides_with_the_analytic_acceleration_above() {
    let mu = 0.4;
    let t = 0.5;
    // tan θ = 0.3 < μ: sticks. The centre still moves by the block's elastic sag under its
    // weight, about ρ g L² / E = 1e-4 m; sliding would be three orders more.
    let stuck = slide(0.3f64.atan(), mu, t);
    assert!(stuck.abs() < 5e-4, "slid {stuck} m");
    // tan θ = 0.6 > μ: s = ½ g (sin θ − μ cos θ) t².
    let theta = 0.6f64.atan();
    let expected = 0.5 * G * (theta.sin() - mu * theta.cos()) * t * t;
    let slid = slide(theta, mu, t);
    assert!((slid - expected).abs() < 0.02 * expected, "slid {slid} m, expected {expected} m");
}

#[test]
fn a_cube_rests_on_a_triangle_mesh_floor_as_on_a_plane() {
    let mut b = ModelBuilder::new([0.0, 0.0, -G]);
    let material = Material::liesenfeld_stolfi_from_young(1e6, 0.3, 1000.0).unwrap().with_viscosity(500.0, 0.0).unwrap();
    b.add_body("cube", cube(0.2, Vec3::new(0.0, 0.0, 0.4)), material).unwrap();
    let corners = vec![Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(-1.0, 1.0, 0.0)];
    let contact = ContactMaterial { static_friction: 0.5, kinetic_friction: 0.5, restitution: 0.0 };
    b.add_obstacle(corners, vec![[0, 1, 2], [0, 2, 3]], contact).unwrap();
    let model = Arc::new(b.finalize().unwrap());
    let (mut sim, heights, _) = drop(&model, 2.0, 50.0);
    let deepest = heights.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(deepest > -1e-4, "went through the mesh floor ({deepest:e} m)");
    assert!(heights.last().unwrap().abs() < 1e-4, "resting at z = {}", heights.last().unwrap());
    let c = sim.frame_constraints().unwrap();
    let total: Vec3 = c.contacts.iter().map(|(_, f)| f).sum();
    let weight = model.mass.matrix.total() * G;
    assert!((total.z - weight).abs() < 1e-3 * weight, "floor force {total:?}, weight {weight}");
}
