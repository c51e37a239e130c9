//! Prescribed motion of vertices (docs/physics.md §7): eliminated like pins, with the prescribed
//! position, velocity and acceleration given by a path at every time.

use nalgebra::{Rotation3, Unit};

use super::keyframes::Keyframes;
use crate::Vec3;

/// How a set of prescribed vertices moves.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// Every vertex is displaced from its rest position by the same keyframed vector [m].
    Displacement(Keyframes),
    /// A rigid motion: rotation by a keyframed angle [rad] (the x component of the path) about
    /// `axis` through `pivot` [m], then a keyframed translation [m].
    Rigid {
        /// Point the rotation turns about [m].
        pivot: Vec3,
        /// Unit rotation axis.
        axis: Unit<Vec3>,
        /// Rotation angle [rad] in the x component.
        angle: Keyframes,
        /// Translation [m].
        translation: Keyframes,
    },
}

/// Position [m], velocity [m/s] and acceleration [m/s²] of one prescribed vertex.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Position.
    pub x: Vec3,
    /// Velocity.
    pub v: Vec3,
    /// Acceleration.
    pub a: Vec3,
}

/// Vertices that follow one motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Prescription {
    /// Global vertex indices.
    pub vertices: Vec<usize>,
    /// The motion they follow.
    pub motion: Motion,
}

impl Motion {
    /// Where a vertex with rest position `rest` is at time `t` (`t_ref` as in [`Keyframes::at`]).
    pub fn at(&self, rest: Vec3, t: f64, t_ref: f64) -> Kinematics {
        match self {
            Motion::Displacement(path) => {
                let p = path.at(t, t_ref);
                Kinematics { x: rest + p.value, v: p.rate, a: p.rate2 }
            }
            Motion::Rigid { pivot, axis, angle, translation } => {
                let (phi, tr) = (angle.at(t, t_ref), translation.at(t, t_ref));
                let r = Rotation3::from_axis_angle(axis, phi.value.x) * (rest - pivot);
                let omega = axis.into_inner() * phi.rate.x;
                let alpha = axis.into_inner() * phi.rate2.x;
                Kinematics {
                    x: pivot + tr.value + r,
                    v: tr.rate + omega.cross(&r),
                    a: tr.rate2 + alpha.cross(&r) + omega.cross(&omega.cross(&r)),
                }
            }
        }
    }

    /// Times at which the velocity jumps.
    pub fn rate_jumps(&self) -> Vec<f64> {
        match self {
            Motion::Displacement(path) => path.rate_jumps().to_vec(),
            Motion::Rigid { angle, translation, .. } => [angle.rate_jumps(), translation.rate_jumps()].concat(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::Interpolation;
    use super::*;

    #[test]
    fn rigid_motion_derivatives_match_differences() {
        let angle = Keyframes::new(&[(0.0, Vec3::zeros()), (1.0, Vec3::new(2.0, 0.0, 0.0))], Interpolation::Smooth, "a").unwrap();
        let translation = Keyframes::new(&[(0.0, Vec3::zeros()), (1.0, Vec3::new(0.3, -0.2, 0.5))], Interpolation::Smooth, "t").unwrap();
        let m = Motion::Rigid { pivot: Vec3::new(0.1, 0.2, 0.0), axis: Unit::new_normalize(Vec3::new(1.0, 1.0, 2.0)), angle, translation };
        let rest = Vec3::new(0.7, -0.4, 0.25);
        let d = 1e-5;
        for t in [0.2, 0.5, 0.8] {
            let k = m.at(rest, t, t);
            let v_fd = (m.at(rest, t + d, t).x - m.at(rest, t - d, t).x) / (2.0 * d);
            let a_fd = (m.at(rest, t + d, t).v - m.at(rest, t - d, t).v) / (2.0 * d);
            assert!((v_fd - k.v).norm() < 1e-8 * (1.0 + k.v.norm()), "t={t}");
            assert!((a_fd - k.a).norm() < 1e-5 * (1.0 + k.a.norm()), "t={t}");
            // A rigid motion keeps the distance to the (translated) pivot.
            assert!(((k.x - m.at(Vec3::new(0.1, 0.2, 0.0), t, t).x).norm() - (rest - Vec3::new(0.1, 0.2, 0.0)).norm()).abs() < 1e-12);
        }
    }
}
