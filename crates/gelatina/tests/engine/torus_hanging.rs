//! The paper's showcase: the torus hanging from one vertex falls under gravity for 1.8 s.

use crate::common;

use gelatina::{IntegratorKind, Simulator, Tolerances};

#[test]
fn paper_torus_falls_and_swings_with_its_pin_exact() {
    let model = common::hanging_torus(common::torus_material().with_viscosity(0.5, 0.5).unwrap());
    let pin = model.holds.pinned_vertices[0];
    let x_pin = model.mesh.vertex_rest_x[pin];
    let fps = 60.0;
    let mut sim = Simulator::new(model.clone(), IntegratorKind::Rkf45, Tolerances::default()).unwrap();
    sim.set_stop_time(1.8);
    let mut frames = 0;
    let mut lowest: f64 = 0.0;
    let mut min_x: f64 = f64::INFINITY;
    for k in 0..=(1.8 * fps) as usize {
        sim.advance_to(k as f64 / fps).unwrap();
        frames += 1;
        let x = sim.frame_positions();
        assert_eq!(x[pin], x_pin, "frame {k}: the pinned vertex moved");
        assert!(x.iter().all(|p| p.iter().all(|c| c.is_finite())));
        for (t, rest) in model.mesh.tet_vertices.iter().zip(&model.mesh.tet_rest) {
            let [a, b, c, d] = t.map(|i| x[i as usize]);
            let volume = (b - a).dot(&(c - a).cross(&(d - a))) / 6.0;
            assert!(volume > 0.0 && volume > 0.05 * rest.volume, "frame {k}: a tet collapsed");
        }
        let centroid = x.iter().sum::<gelatina::Vec3>() / x.len() as f64;
        lowest = lowest.min(centroid.z);
        min_x = min_x.min(centroid.x);
    }
    assert_eq!(frames, 109);
    // The centre starts 1.3 m from the pin at the same height: it falls, and swings towards x < 0.
    assert!(lowest < -0.5, "centroid only reached z = {lowest}");
    assert!(min_x < 0.9, "the torus did not swing (centroid x ≥ {min_x})");
    let reactions = sim.frame_reactions().unwrap();
    assert_eq!(reactions.len(), 1);
}
