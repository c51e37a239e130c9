//! Keyframed paths of 3-vectors over time: displacements of prescribed vertices, anchor
//! positions of springs, point forces, rotation angles.
//!
//! Before the first key the value holds the first key's value; after the last, the last's.
//! `Linear` interpolation is continuous with jumps in the rate at every key (the simulator stops
//! at each key, see [`Keyframes::rate_jumps`]); `Smooth` is the cubic Hermite spline whose
//! tangents are central differences of the neighbouring keys and zero at the first and last key,
//! so the path starts and ends at rest and its rate is continuous.

use crate::error::{GelatinaError, Result};
use crate::Vec3;

/// How values between keys are interpolated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    /// Piecewise linear: constant rate between keys.
    Linear,
    /// Piecewise cubic Hermite with continuous rate (C¹).
    Smooth,
}

/// Value, rate and second rate of a path at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// Value.
    pub value: Vec3,
    /// d value / dt.
    pub rate: Vec3,
    /// d² value / dt².
    pub rate2: Vec3,
}

/// A keyframed path: strictly increasing times [s] with a 3-vector value at each.
#[derive(Debug, Clone, PartialEq)]
pub struct Keyframes {
    times: Vec<f64>,
    values: Vec<Vec3>,
    tangents: Vec<Vec3>,
    interpolation: Interpolation,
}

impl Keyframes {
    /// A path through `keys` (time [s], value); `what` names it in error messages.
    pub fn new(keys: &[(f64, Vec3)], interpolation: Interpolation, what: &str) -> Result<Self> {
        if keys.is_empty() {
            return Err(GelatinaError::Model(format!("{what}: give at least one keyframe (time, value)")));
        }
        for (k, (t, value)) in keys.iter().enumerate() {
            if !t.is_finite() || value.iter().any(|c| !c.is_finite()) {
                return Err(GelatinaError::Model(format!("{what}: keyframe {k} ({t}, {:?}) must be finite", value.as_slice())));
            }
            if k > 0 && *t <= keys[k - 1].0 {
                return Err(GelatinaError::Model(format!(
                    "{what}: keyframe times must increase strictly; keyframe {k} has t = {t} after t = {}",
                    keys[k - 1].0
                )));
            }
        }
        let times: Vec<f64> = keys.iter().map(|k| k.0).collect();
        let values: Vec<Vec3> = keys.iter().map(|k| k.1).collect();
        let last = keys.len() - 1;
        let tangents = (0..keys.len())
            .map(|k| if k == 0 || k == last { Vec3::zeros() } else { (values[k + 1] - values[k - 1]) / (times[k + 1] - times[k - 1]) })
            .collect();
        Ok(Keyframes { times, values, tangents, interpolation })
    }

    /// A path that keeps `value` for all time.
    pub fn constant(value: Vec3) -> Self {
        Keyframes { times: vec![0.0], values: vec![value], tangents: vec![Vec3::zeros()], interpolation: Interpolation::Linear }
    }

    /// Times at which the rate jumps (every key of a linear path with more than one key).
    pub fn rate_jumps(&self) -> &[f64] {
        match self.interpolation {
            Interpolation::Linear if self.times.len() > 1 => &self.times,
            _ => &[],
        }
    }

    /// The path at time `t` [s]. At a key, the rate is the one of the segment after it, unless
    /// `t_ref < t`: then it is the segment before (the left limit, for the last stage of a step
    /// that ends on a key).
    pub fn at(&self, t: f64, t_ref: f64) -> PathPoint {
        let mut after = self.times.partition_point(|&tk| tk <= t);
        if after > 0 && t_ref < t && self.times[after - 1] == t {
            after -= 1;
        }
        let hold = |value: Vec3| PathPoint { value, rate: Vec3::zeros(), rate2: Vec3::zeros() };
        if after == 0 {
            return hold(self.values[0]);
        }
        if after == self.times.len() {
            return hold(self.values[after - 1]);
        }
        let (k0, k1) = (after - 1, after);
        let dt = self.times[k1] - self.times[k0];
        let s = (t - self.times[k0]) / dt;
        let (p0, p1) = (self.values[k0], self.values[k1]);
        match self.interpolation {
            Interpolation::Linear => PathPoint { value: p0 + (p1 - p0) * s, rate: (p1 - p0) / dt, rate2: Vec3::zeros() },
            Interpolation::Smooth => {
                let (m0, m1) = (self.tangents[k0] * dt, self.tangents[k1] * dt);
                // Cubic Hermite basis and its first two derivatives in s.
                let (s2, s3) = (s * s, s * s * s);
                let h = [2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2];
                let dh = [6.0 * s2 - 6.0 * s, 3.0 * s2 - 4.0 * s + 1.0, -6.0 * s2 + 6.0 * s, 3.0 * s2 - 2.0 * s];
                let ddh = [12.0 * s - 6.0, 6.0 * s - 4.0, -12.0 * s + 6.0, 6.0 * s - 2.0];
                let combine = |w: [f64; 4]| p0 * w[0] + m0 * w[1] + p1 * w[2] + m1 * w[3];
                PathPoint { value: combine(h), rate: combine(dh) / dt, rate2: combine(ddh) / (dt * dt) }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys() -> Vec<(f64, Vec3)> {
        vec![(0.0, Vec3::zeros()), (1.0, Vec3::new(1.0, 2.0, 0.0)), (3.0, Vec3::new(0.0, 0.0, 4.0))]
    }

    #[test]
    fn passes_through_keys_and_holds_outside() {
        for interp in [Interpolation::Linear, Interpolation::Smooth] {
            let p = Keyframes::new(&keys(), interp, "test").unwrap();
            for (t, v) in keys() {
                assert!((p.at(t, t).value - v).norm() < 1e-15);
            }
            assert_eq!(p.at(-1.0, -1.0).value, Vec3::zeros());
            assert_eq!(p.at(5.0, 5.0).value, Vec3::new(0.0, 0.0, 4.0));
            assert_eq!(p.at(5.0, 5.0).rate, Vec3::zeros());
        }
    }

    #[test]
    fn rates_are_derivatives() {
        // Central differences of the value and rate inside segments; O(δ²) error.
        let d = 1e-5;
        for interp in [Interpolation::Linear, Interpolation::Smooth] {
            let p = Keyframes::new(&keys(), interp, "test").unwrap();
            for t in [0.3, 0.9, 1.7, 2.6] {
                let fd_rate = (p.at(t + d, t).value - p.at(t - d, t).value) / (2.0 * d);
                let fd_rate2 = (p.at(t + d, t).rate - p.at(t - d, t).rate) / (2.0 * d);
                assert!((fd_rate - p.at(t, t).rate).norm() < 1e-8, "{interp:?} t={t}");
                assert!((fd_rate2 - p.at(t, t).rate2).norm() < 1e-5, "{interp:?} t={t}");
            }
        }
    }

    #[test]
    fn smooth_rate_is_continuous_and_linear_takes_left_limit() {
        let smooth = Keyframes::new(&keys(), Interpolation::Smooth, "test").unwrap();
        assert!((smooth.at(1.0, 0.5).rate - smooth.at(1.0, 1.0).rate).norm() < 1e-12);
        assert!(smooth.rate_jumps().is_empty());
        let linear = Keyframes::new(&keys(), Interpolation::Linear, "test").unwrap();
        assert_eq!(linear.at(1.0, 0.5).rate, Vec3::new(1.0, 2.0, 0.0));
        assert_eq!(linear.at(1.0, 1.0).rate, Vec3::new(-0.5, -1.0, 2.0));
        assert_eq!(linear.rate_jumps(), &[0.0, 1.0, 3.0]);
    }

    #[test]
    fn rejects_bad_keys() {
        assert!(Keyframes::new(&[], Interpolation::Linear, "p").is_err());
        let e = Keyframes::new(&[(1.0, Vec3::zeros()), (1.0, Vec3::zeros())], Interpolation::Linear, "path 'a'").unwrap_err();
        assert!(e.to_string().contains("path 'a'") && e.to_string().contains("keyframe 1"), "{e}");
        assert!(Keyframes::new(&[(f64::NAN, Vec3::zeros())], Interpolation::Linear, "p").is_err());
    }
}
