//! External forces (docs/physics.md §6): medium resistance, point forces, springs to moving anchors and
//! user callbacks. Each adds into the vertex forces and reports its power, so the energy audit
//! can account for it.

use std::fmt::Debug;
use std::sync::Arc;

use crate::constraint::Keyframes;
use crate::Vec3;

/// Resistance of the medium, which moves at `wind`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Drag {
    /// Linear drag rate c [1/s]: force `−c m_i (v_i − wind)` on every vertex (m_i lumped mass);
    /// a body falling in still air tends to the terminal speed g / c.
    pub linear: f64,
    /// Quadratic drag coefficient C_d (dimensionless) of surface triangles.
    pub quadratic: f64,
    /// Medium density ρ [kg/m³] for the quadratic drag.
    pub medium_density: f64,
    /// Velocity of the medium [m/s].
    pub wind: Vec3,
}

impl Drag {
    /// Whether any drag acts.
    pub fn is_active(&self) -> bool {
        self.linear > 0.0 || self.quadratic * self.medium_density > 0.0
    }
}

/// A force on each vertex of a set, constant (a one-key path) or keyframed [N].
#[derive(Debug, Clone, PartialEq)]
pub struct PointForce {
    /// Global vertex indices.
    pub vertices: Vec<usize>,
    /// Force on each vertex over time [N].
    pub force: Keyframes,
}

/// An impulse on each vertex of a set at one instant [N·s].
#[derive(Debug, Clone, PartialEq)]
pub struct Impulse {
    /// Global vertex indices.
    pub vertices: Vec<usize>,
    /// Impulse on each vertex [N·s].
    pub impulse: Vec3,
    /// When it acts [s].
    pub time: f64,
}

/// A spring with damper from a vertex to an anchor point that may move:
/// `f = −k (x − p(t)) − d (v − ṗ(t))`.
#[derive(Debug, Clone, PartialEq)]
pub struct Spring {
    /// Global vertex index.
    pub vertex: usize,
    /// Anchor position over time [m].
    pub anchor: Keyframes,
    /// Stiffness k [N/m].
    pub stiffness: f64,
    /// Damping d [N·s/m].
    pub damping: f64,
}

/// Why a user force callback failed; the callback keeps the details for its caller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CallbackFailed;

/// A user force field `f(t, x, v)`, called at every evaluation of the equations of motion (the
/// slow path: it leaves the engine's compiled loops).
pub trait ForceCallback: Send + Sync + Debug {
    /// Writes the force on every vertex [N] into `out` (shape (vertex_count, 3), zeroed).
    fn forces(&self, t: f64, x: &[Vec3], v: &[Vec3], out: &mut [Vec3]) -> Result<(), CallbackFailed>;
}

/// Every external force of a model other than gravity.
#[derive(Debug, Clone, Default)]
pub struct Loads {
    /// Medium resistance.
    pub drag: Drag,
    /// Point forces.
    pub point_forces: Vec<PointForce>,
    /// Impulses.
    pub impulses: Vec<Impulse>,
    /// Springs.
    pub springs: Vec<Spring>,
    /// User callbacks.
    pub callbacks: Vec<Arc<dyn ForceCallback>>,
}

/// Power of the external forces [W].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoadPower {
    /// Power of the drag forces (≤ 0 in still air).
    pub drag: f64,
    /// Power of point forces, springs and callbacks.
    pub other: f64,
}

impl Loads {
    /// Whether any force besides gravity acts.
    pub fn is_empty(&self) -> bool {
        !self.drag.is_active() && self.point_forces.is_empty() && self.springs.is_empty() && self.callbacks.is_empty()
    }

    /// Adds every external force at time t into `force`; `lumped_mass` [kg] per vertex,
    /// `faces` the surface triangles (outward), `scratch` a vertex-sized buffer for callbacks.
    #[allow(clippy::too_many_arguments)] // the evaluation's inputs, as everywhere in the engine
    pub fn add_forces(
        &self,
        t: f64,
        x: &[Vec3],
        v: &[Vec3],
        lumped_mass: &[f64],
        faces: &[[u32; 3]],
        scratch: &mut [Vec3],
        force: &mut [Vec3],
    ) -> Result<LoadPower, CallbackFailed> {
        let mut power = LoadPower::default();
        let drag = &self.drag;
        if drag.linear > 0.0 {
            for ((f, vi), m) in force.iter_mut().zip(v).zip(lumped_mass) {
                let fi = (vi - drag.wind) * (-drag.linear * m);
                *f += fi;
                power.drag += fi.dot(vi);
            }
        }
        power.drag += self.add_quadratic_drag(x, v, faces, force);
        for pf in &self.point_forces {
            let f = pf.force.at(t, t).value;
            for &i in &pf.vertices {
                force[i] += f;
                power.other += f.dot(&v[i]);
            }
        }
        for s in &self.springs {
            let p = s.anchor.at(t, t);
            let f = -(x[s.vertex] - p.value) * s.stiffness - (v[s.vertex] - p.rate) * s.damping;
            force[s.vertex] += f;
            power.other += f.dot(&v[s.vertex]);
        }
        power.other += self.add_callbacks(t, x, v, scratch, force)?;
        Ok(power)
    }

    /// Adds the quadratic drag on surface triangles `faces` (outward) into `force`; returns its
    /// power [W].
    pub fn add_quadratic_drag(&self, x: &[Vec3], v: &[Vec3], faces: &[[u32; 3]], force: &mut [Vec3]) -> f64 {
        let drag = &self.drag;
        let pressure = 0.5 * drag.medium_density * drag.quadratic;
        let mut power = 0.0;
        if pressure <= 0.0 {
            return power;
        }
        for face in faces {
            let [i, j, k] = face.map(|i| i as usize);
            // Area vector: outward normal times area.
            let area = (x[j] - x[i]).cross(&(x[k] - x[i])) * 0.5;
            let a = area.norm();
            if a == 0.0 {
                continue;
            }
            let normal = area / a;
            let v_face = (v[i] + v[j] + v[k]) / 3.0;
            // Only a face moving into the medium is pushed back (a windward face); the face
            // on the lee side feels none, so a plate's two faces do not count its drag twice.
            let vn = normal.dot(&(v_face - drag.wind));
            if vn <= 0.0 {
                continue;
            }
            let fi = normal * (-pressure * a * vn * vn / 3.0);
            for idx in [i, j, k] {
                force[idx] += fi;
            }
            power += fi.dot(&(v[i] + v[j] + v[k]));
        }
        power
    }

    /// Adds the user callbacks' forces at time t into `force` (`scratch`: vertex-sized);
    /// returns their power [W].
    pub fn add_callbacks(&self, t: f64, x: &[Vec3], v: &[Vec3], scratch: &mut [Vec3], force: &mut [Vec3]) -> Result<f64, CallbackFailed> {
        let mut power = 0.0;
        for cb in &self.callbacks {
            scratch.iter_mut().for_each(|s| *s = Vec3::zeros());
            cb.forces(t, x, v, scratch)?;
            for ((f, s), vi) in force.iter_mut().zip(scratch.iter()).zip(v) {
                *f += s;
                power += s.dot(vi);
            }
        }
        Ok(power)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadratic_drag_on_a_plate_moving_face_on() {
        // Two triangles of a unit square facing +z and the same square facing −z (a thin plate).
        let x = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
        let faces = vec![[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]];
        let speed = 3.0;
        let v = vec![Vec3::new(0.0, 0.0, speed); 4];
        let loads = Loads { drag: Drag { quadratic: 1.2, medium_density: 1.25, ..Default::default() }, ..Default::default() };
        let mut force = vec![Vec3::zeros(); 4];
        let mut scratch = vec![Vec3::zeros(); 4];
        let p = loads.add_forces(0.0, &x, &v, &[1.0; 4], &faces, &mut scratch, &mut force).unwrap();
        let total: Vec3 = force.iter().sum();
        // ½ ρ C_d A v², opposing the motion.
        let expected = 0.5 * 1.25 * 1.2 * 1.0 * speed * speed;
        assert!((total - Vec3::new(0.0, 0.0, -expected)).norm() < 1e-12, "{total:?}");
        assert!((p.drag + expected * speed).abs() < 1e-12);
    }
}
