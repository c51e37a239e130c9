//! Hermite interpolation inside an accepted step, for frames at exact times.
//!
//! For the second-order system x'' = a, positions use the quintic Hermite interpolant of
//! (x, v, a) at both ends (local error O(h⁶)) and velocities its derivative (O(h⁵)), so the
//! interpolated v is exactly dx/dt of the interpolated x.

/// Quintic Hermite on `[0, h]` at `s = θ ∈ [0, 1]`: returns (value, d/dt value).
/// `p`, `d`, `dd`: value, first and second derivative at the start (0) and end (1).
#[inline]
pub fn hermite_quintic(s: f64, h: f64, p: [f64; 2], d: [f64; 2], dd: [f64; 2]) -> (f64, f64) {
    let (s2, s3) = (s * s, s * s * s);
    let (s4, s5) = (s3 * s, s3 * s2);
    let h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
    let h2 = 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5;
    let h3 = 0.5 * s3 - s4 + 0.5 * s5;
    let h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
    let h5 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
    let g1 = 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4;
    let g2 = s - 4.5 * s2 + 6.0 * s3 - 2.5 * s4;
    let g3 = 1.5 * s2 - 4.0 * s3 + 2.5 * s4;
    let g4 = -12.0 * s2 + 28.0 * s3 - 15.0 * s4;
    let g5 = 30.0 * s2 - 60.0 * s3 + 30.0 * s4;
    // Written in the increment p1 − p0 (the p0 basis function is 1 − h5), so that a vertex that
    // does not move is reproduced bit for bit.
    let dp = p[1] - p[0];
    let value = p[0] + h5 * dp + h1 * h * d[0] + h2 * h * h * dd[0] + h3 * h * h * dd[1] + h4 * h * d[1];
    let rate = (g5 * dp + g1 * h * d[0] + g2 * h * h * dd[0] + g3 * h * h * dd[1] + g4 * h * d[1]) / h;
    (value, rate)
}

/// Cubic Hermite on `[0, h]` at `s = θ`, from values `p` and derivatives `d` at both ends.
#[inline]
pub fn hermite_cubic(s: f64, h: f64, p: [f64; 2], d: [f64; 2]) -> f64 {
    let (s2, s3) = (s * s, s * s * s);
    p[0] + (3.0 * s2 - 2.0 * s3) * (p[1] - p[0]) + (s3 - 2.0 * s2 + s) * h * d[0] + (s3 - s2) * h * d[1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_for_quintics_and_cubics() {
        // x(t) = t⁵ − 2t³ + t on [0.3, 0.8].
        let x = |t: f64| t.powi(5) - 2.0 * t.powi(3) + t;
        let v = |t: f64| 5.0 * t.powi(4) - 6.0 * t * t + 1.0;
        let a = |t: f64| 20.0 * t.powi(3) - 12.0 * t;
        let (t0, t1) = (0.3, 0.8);
        let h = t1 - t0;
        for k in 0..=10 {
            let s = k as f64 / 10.0;
            let t = t0 + s * h;
            let (xi, vi) = hermite_quintic(s, h, [x(t0), x(t1)], [v(t0), v(t1)], [a(t0), a(t1)]);
            assert!((xi - x(t)).abs() < 1e-14 && (vi - v(t)).abs() < 1e-13);
            let c = |t: f64| t.powi(3) - t;
            let dc = |t: f64| 3.0 * t * t - 1.0;
            assert!((hermite_cubic(s, h, [c(t0), c(t1)], [dc(t0), dc(t1)]) - c(t)).abs() < 1e-14);
        }
    }
}
