//! Squared distances and closest points between collision primitives (Ericson, "Real-Time
//! Collision Detection", §5.1.5 and §5.1.9), robust to degenerate triangles and parallel or
//! zero-length segments.

use crate::Vec3;

/// Below this squared-area ratio (|n|² against the longest edge⁴) a triangle counts as
/// degenerate and its distance is taken over its edges.
const DEGENERATE_TRIANGLE: f64 = 1e-24;

/// Squared distance from point `p` to the segment `a`–`b`.
pub fn point_segment_sq(p: Vec3, a: Vec3, b: Vec3) -> f64 {
    point_segment(p, a, b).0
}

/// Squared distance from `p` to the segment `a`–`b`, and the parameter t of the closest point
/// `a + t (b − a)`.
fn point_segment(p: Vec3, a: Vec3, b: Vec3) -> (f64, f64) {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 { ((p - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    ((p - (a + ab * t)).norm_squared(), t)
}

/// Squared distance from point `p` to the triangle `a`, `b`, `c`.
pub fn point_triangle_sq(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> f64 {
    point_triangle(p, a, b, c).0
}

/// Squared distance from point `p` to the triangle `a`, `b`, `c`, and the barycentric
/// coordinates (of a, b, c) of the closest point.
pub fn point_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (f64, [f64; 3]) {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let n2 = ab.cross(&ac).norm_squared();
    let longest = ab.norm_squared().max(ac.norm_squared()).max((c - b).norm_squared());
    if n2 <= DEGENERATE_TRIANGLE * longest * longest {
        let (d_ab, t_ab) = point_segment(p, a, b);
        let (d_bc, t_bc) = point_segment(p, b, c);
        let (d_ac, t_ac) = point_segment(p, a, c);
        return if d_ab <= d_bc && d_ab <= d_ac {
            (d_ab, [1.0 - t_ab, t_ab, 0.0])
        } else if d_bc <= d_ac {
            (d_bc, [0.0, 1.0 - t_bc, t_bc])
        } else {
            (d_ac, [1.0 - t_ac, 0.0, t_ac])
        };
    }
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (ap.norm_squared(), [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (bp.norm_squared(), [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let t = d1 / (d1 - d3);
        return ((p - (a + ab * t)).norm_squared(), [1.0 - t, t, 0.0]);
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (cp.norm_squared(), [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let t = d2 / (d2 - d6);
        return ((p - (a + ac * t)).norm_squared(), [1.0 - t, 0.0, t]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return ((p - (b + (c - b) * t)).norm_squared(), [0.0, 1.0 - t, t]);
    }
    // Inside the face: the distance to its plane (the barycentrics from the sub-areas).
    let n = ab.cross(&ac);
    let h = ap.dot(&n);
    let denom = va + vb + vc;
    let (beta, gamma) = (vb / denom, vc / denom);
    (h * h / n2, [1.0 - beta - gamma, beta, gamma])
}

/// Squared distance between the segments `p0`–`p1` and `q0`–`q1`.
pub fn segment_segment_sq(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> f64 {
    segment_segment(p0, p1, q0, q1).0
}

/// Squared distance between the segments `p0`–`p1` and `q0`–`q1`, and the parameters (s, t)
/// of the closest points `p0 + s (p1 − p0)` and `q0 + t (q1 − q0)`.
pub fn segment_segment(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> (f64, f64, f64) {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    if a == 0.0 && e == 0.0 {
        return (r.norm_squared(), 0.0, 0.0);
    }
    let (s, t) = if a == 0.0 {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e == 0.0 {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s = if denom > 0.0 { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (((p0 + d1 * s) - (q0 + d2 * t)).norm_squared(), s, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points in general position for the distance checks (the last lies in the plane z = 0).
    const POINTS: [Vec3; 7] = [
        Vec3::new(0.3, 0.2, 0.9),
        Vec3::new(-0.5, 0.1, 0.0),
        Vec3::new(1.2, -0.3, 0.2),
        Vec3::new(0.1, 1.1, -0.1),
        Vec3::new(2.0, 2.0, 0.5),
        Vec3::new(-1.0, -1.0, -1.0),
        Vec3::new(0.2, 0.3, 0.0),
    ];

    /// Brute force: the minimum over a fine grid of parameters.
    fn sampled<F: Fn(f64, f64) -> f64>(f: F, triangle: bool) -> f64 {
        let n = 400;
        let mut best = f64::INFINITY;
        for i in 0..=n {
            for j in 0..=n {
                let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                if triangle && u + v > 1.0 {
                    continue;
                }
                best = best.min(f(u, v));
            }
        }
        best
    }

    #[test]
    fn distances_match_sampling() {
        let pts = &POINTS[..6];
        for k in 0..6 {
            let p = pts[k];
            let (a, b, c) = (pts[(k + 1) % 6], pts[(k + 2) % 6], pts[(k + 3) % 6]);
            let exact = point_triangle_sq(p, a, b, c);
            let approx = sampled(|u, v| (p - (a + (b - a) * u + (c - a) * v)).norm_squared(), true);
            assert!(exact <= approx + 1e-12 && approx - exact < 1e-4, "pt {k}: {exact} vs {approx}");
            let (q0, q1) = (pts[(k + 4) % 6], pts[(k + 5) % 6]);
            let exact = segment_segment_sq(p, a, q0, q1);
            let approx = sampled(|u, v| ((p + (a - p) * u) - (q0 + (q1 - q0) * v)).norm_squared(), false);
            assert!(exact <= approx + 1e-12 && approx - exact < 1e-4, "ss {k}: {exact} vs {approx}");
        }
    }

    #[test]
    fn degenerate_cases() {
        let z = Vec3::zeros();
        let x = Vec3::x();
        // Parallel segments one unit apart.
        assert!((segment_segment_sq(z, x, Vec3::new(0.5, 1.0, 0.0), Vec3::new(1.5, 1.0, 0.0)) - 1.0).abs() < 1e-15);
        // A zero-length segment is a point.
        assert!((segment_segment_sq(z, z, Vec3::new(0.0, 2.0, 0.0), Vec3::new(1.0, 2.0, 0.0)) - 4.0).abs() < 1e-15);
        // A collinear (zero-area) triangle is its edges.
        assert!((point_triangle_sq(Vec3::new(0.5, 1.0, 0.0), z, x, x * 2.0) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn closest_points_are_at_the_distance() {
        let pts = &POINTS;
        for k in 0..7 {
            let p = pts[k];
            let (a, b, c) = (pts[(k + 1) % 7], pts[(k + 2) % 7], pts[(k + 3) % 7]);
            let (d2, w) = point_triangle(p, a, b, c);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-14 && w.iter().all(|&wi| (-1e-14..=1.0 + 1e-14).contains(&wi)));
            assert!(((p - (a * w[0] + b * w[1] + c * w[2])).norm_squared() - d2).abs() < 1e-12, "pt {k}");
            let (q0, q1) = (pts[(k + 4) % 7], pts[(k + 5) % 7]);
            let (d2, s, t) = segment_segment(p, a, q0, q1);
            assert!(((p + (a - p) * s - (q0 + (q1 - q0) * t)).norm_squared() - d2).abs() < 1e-12, "ss {k}");
        }
    }
}
