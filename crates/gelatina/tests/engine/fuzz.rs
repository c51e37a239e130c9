//! Property tests of the engine's entry points with random and hostile input (proptest): every
//! case is a result or an error that names what is wrong, never a panic, a hang or a non-finite
//! answer passed off as valid. Cases are bounded (`CASES`) so CI runs them in seconds; a failing
//! case's seed is kept by proptest in `proptest-regressions/` and becomes a regular test.

use gelatina::collision::{ccd, distance_type, triangles_intersect, CcdOptions, PairBarrier, PairKind};
use gelatina::{TetMesh, Vec3};
use proptest::prelude::*;

/// Cases per property: enough to reach the corners below, few enough for CI.
const CASES: u32 = 256;

/// Coordinates from the ordinary to the hostile: moderate values, huge and tiny magnitudes,
/// exact repeats (degenerate primitives) and non-finite values.
fn coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -2.0..2.0f64,
        1 => prop_oneof![Just(0.0), Just(1.0), Just(-1.0), Just(1e-300), Just(1e300), Just(-1e300)],
        1 => -1e12..1e12f64,
        1 => prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
    ]
}

fn point() -> impl Strategy<Value = Vec3> {
    (coordinate(), coordinate(), coordinate()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// Four points, often with repeats (a degenerate triangle or edge).
fn four_points() -> impl Strategy<Value = [Vec3; 4]> {
    (point(), point(), point(), point(), 0..6usize).prop_map(|(a, b, c, d, repeat)| {
        let mut p = [a, b, c, d];
        if repeat < 4 {
            p[(repeat + 1) % 4] = p[repeat];
        }
        p
    })
}

/// Four points within the barrier's reach of each other: offsets up to 0.1 m, often exact
/// repeats or collinear and coplanar arrangements (parallel edges, degenerate triangles).
fn near_points() -> impl Strategy<Value = [Vec3; 4]> {
    let offset = prop_oneof![4 => -0.1..0.1f64, 1 => Just(0.0), 1 => Just(0.05)];
    (prop::array::uniform4((offset.clone(), offset.clone(), offset)), 0..8usize).prop_map(|(p, shape)| {
        let mut x = p.map(|(a, b, c)| Vec3::new(a, b, c));
        match shape {
            0 => x[1] = x[0],                          // repeated point
            1 => x[3] = x[2] + (x[1] - x[0]),          // parallel edges
            2 => x[3] = x[1] + (x[2] - x[1]) * 0.5,    // collinear
            3 => x.iter_mut().for_each(|p| p.z = 0.0), // coplanar
            _ => {}
        }
        x
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: CASES, ..ProptestConfig::default() })]

    #[test]
    fn random_meshes_are_valid_or_a_named_error(
        vertices in prop::collection::vec(point(), 0..10),
        tets in prop::collection::vec(prop::array::uniform4(0..12usize), 0..6),
    ) {
        match TetMesh::new(vertices.clone(), tets.clone()) {
            Ok(mesh) => {
                // Every tet exists, is finite and positively oriented after validation.
                for t in &mesh.tet_vertices {
                    let [a, b, c, d] = t.map(|i| mesh.vertex_x[i]);
                    prop_assert!((b - a).dot(&(c - a).cross(&(d - a))) > 0.0);
                }
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    #[test]
    fn ccd_answers_every_query_within_the_step(start in four_points(), end in four_points(), edge_edge in any::<bool>()) {
        let kind = if edge_edge { PairKind::EdgeEdge } else { PairKind::VertexFace };
        // Finite queries get a time of impact in [0, 1] or none; non-finite ones must not hang
        // or panic (their answer is unspecified, conservatively a hit).
        if let Some(t) = ccd(kind, &start, &end, &CcdOptions::default()) {
            let finite = start.iter().chain(&end).all(|p| p.iter().all(|c| c.is_finite()));
            prop_assert!(!finite || (0.0..=1.0).contains(&t), "toi {t}");
        }
    }

    #[test]
    fn a_pair_that_does_not_move_and_stays_apart_is_no_hit(
        base in prop::array::uniform4((-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)),
        edge_edge in any::<bool>(),
    ) {
        let kind = if edge_edge { PairKind::EdgeEdge } else { PairKind::VertexFace };
        let x = base.map(|(a, b, c)| Vec3::new(a, b, c));
        let (d, _) = distance_type(kind, &x);
        prop_assume!(d.is_finite() && d.sqrt() > 1e-6);
        prop_assert_eq!(ccd(kind, &x, &x, &CcdOptions::default()), None);
    }

    #[test]
    fn barrier_values_are_finite_and_positive_inside_the_band(x in near_points(), edge_edge in any::<bool>()) {
        let kind = if edge_edge { PairKind::EdgeEdge } else { PairKind::VertexFace };
        let (d, distance) = distance_type(kind, &x);
        let barrier = PairBarrier { distance, mollifier: edge_edge.then_some(1e-3), d_hat: 0.1 };
        // Inside the band (0, d̂): a finite, non-negative barrier with finite derivatives (zero
        // distance is the pole, which the line search never reaches; pairs beyond d̂ are never
        // evaluated).
        if d > 1e-12 && d < 0.1 * 0.1 {
            let (b, g, h) = barrier.hessian(&x);
            prop_assert!(b.is_finite() && b >= 0.0, "d² {d}, b {b}");
            prop_assert!(g.iter().chain(h.iter()).all(|v| v.is_finite()), "d² {d}: non-finite derivative");
        }
    }

    #[test]
    fn triangle_intersection_never_panics(a in prop::array::uniform3(point()), b in prop::array::uniform3(point())) {
        let _ = triangles_intersect(a, b);
    }
}
