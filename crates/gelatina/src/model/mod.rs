//! The read-only Model and the builder that finalizes it (docs/physics.md §1), by concern:
//! - [`builder`]: the builder's API; every method checks its input on entry;
//! - [`assembly`]: `finalize`: bodies concatenated, rest data, mass, gravity, the colouring;
//! - [`validation`]: loads, constraints and holds, and bodies that start inside colliders or
//!   each other;
//! - [`collision_setup`]: the collision view ([`CollisionModel`]) of the model;
//! - [`holds`]: pinned and prescribed vertices.
//!
//! The Model's fields are grouped into values, each used by the code that needs it: the force
//! loop takes [`ElasticTets`], collision code the [`CollisionModel`], the mass solve [`Mass`].

mod assembly;
mod builder;
mod collision_setup;
mod holds;
mod ids;
mod validation;

pub use builder::ModelBuilder;
pub use collision_setup::{CollisionParameters, CAPTURE_DEPTH_RELATIVE, CONTACT_GAP_RELATIVE, THICKNESS_RELATIVE};
pub use holds::Holds;
pub use ids::{BodyId, VertexId};

use crate::collision::{BodyContact, CollisionModel};
use crate::constraint::ConstraintSet;
use crate::force::{ElasticTets, Loads};
use crate::mass::Mass;
pub use crate::mesh::TetRest;
use crate::state::State;
use crate::Vec3;

/// One body of the model: a contiguous range of vertices and tets.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// User-given name (unique in the model).
    pub name: String,
    /// First global vertex index.
    pub vertex_start: usize,
    /// Number of vertices.
    pub vertex_count: usize,
    /// First global tet index.
    pub tet_start: usize,
    /// Number of tets.
    pub tet_count: usize,
    /// Initial velocity of the centre of mass [m/s].
    pub velocity: Vec3,
    /// Initial angular velocity about the centre of mass [rad/s].
    pub angular_velocity: Vec3,
    /// Whether the body collides at all: with colliders, with other bodies and with itself.
    pub collides: bool,
    /// The body's own contact coefficients, combined with each collider's.
    pub contact: BodyContact,
}

impl Body {
    /// Its global vertex indices.
    pub fn vertices(&self) -> std::ops::Range<usize> {
        self.vertex_start..self.vertex_start + self.vertex_count
    }
}

/// The index of the body owning global vertex `vertex` among bodies sorted by `start` (bodies
/// are contiguous ranges of vertices): the one lookup every layer uses.
pub fn body_of_vertex<B>(bodies: &[B], vertex: usize, start: impl Fn(&B) -> usize) -> usize {
    bodies.partition_point(|b| start(b) <= vertex) - 1
}

/// The rest mesh of all bodies together, global vertex indices.
#[derive(Debug, Clone)]
pub struct ModelMesh {
    /// Rest (and initial) vertex positions [m], shape (vertex_count, 3).
    pub vertex_rest_x: Vec<Vec3>,
    /// Global vertex indices of each tet, positively oriented, shape (tet_count, 4).
    pub tet_vertices: Vec<[u32; 4]>,
    /// Rest data of each tet, length tet_count.
    pub tet_rest: Vec<TetRest>,
    /// Boundary triangles of every body, outward, global vertex indices, shape (face_count, 3).
    pub surface_faces: Vec<[u32; 3]>,
}

/// Gravity on the model.
#[derive(Debug, Clone)]
pub struct Gravity {
    /// Gravitational acceleration [m/s²].
    pub acceleration: Vec3,
    /// Gravity as a generalized force on each vertex, `g Σ_{T∋i} m_T/4` [N], length vertex_count.
    pub vertex_force: Vec<Vec3>,
}

/// Everything constant during a run. Built by [`ModelBuilder::finalize`]; read-only after.
#[derive(Debug)]
pub struct Model {
    /// The rest mesh.
    pub mesh: ModelMesh,
    /// Bodies, in the order they were added.
    pub bodies: Vec<Body>,
    /// The tets' materials, packed and coloured for the force loop.
    pub elastic: ElasticTets,
    /// Mass matrix and its factorized solve.
    pub mass: Mass,
    /// Gravity.
    pub gravity: Gravity,
    /// Pinned and prescribed vertices.
    pub holds: Holds,
    /// Constraints held by multipliers (or as stiff springs when compliant).
    pub constraints: ConstraintSet,
    /// External forces besides gravity.
    pub loads: Loads,
    /// Sorted times at which velocities jump (impulses, keys of linear prescribed paths) [s].
    pub event_times: Vec<f64>,
    /// The collision view: colliders, colliding surfaces, touching distances.
    pub collision: CollisionModel,
}

impl Model {
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.mesh.vertex_rest_x.len()
    }

    /// Number of tets.
    pub fn tet_count(&self) -> usize {
        self.mesh.tet_vertices.len()
    }

    /// The body that vertex `i` belongs to.
    pub fn body_of_vertex(&self, i: usize) -> usize {
        body_of_vertex(&self.bodies, i, |b| b.vertex_start)
    }

    /// Whether any material is viscous.
    pub fn is_viscous(&self) -> bool {
        self.elastic.materials.iter().any(crate::Material::is_viscous)
    }

    /// Gravitational potential energy `−Σ m_i g·x_i` [J] (zero at the origin).
    pub fn gravitational_energy(&self, x: &[Vec3]) -> f64 {
        -x.iter().zip(&self.gravity.vertex_force).map(|(xi, fi)| fi.dot(xi)).sum::<f64>()
    }

    /// The initial state: rest positions, and each body's rigid initial motion
    /// `v_i = v_body + ω × (x_i − x_cm)` (pinned vertices at rest).
    pub fn initial_state(&self) -> State {
        let x = self.mesh.vertex_rest_x.clone();
        let mut v = vec![Vec3::zeros(); self.vertex_count()];
        for body in &self.bodies {
            let range = body.vertices();
            let m = &self.mass.matrix.lumped[range.clone()];
            let total: f64 = m.iter().sum();
            // Lumped masses give the exact centre of mass of linear tets.
            let cm: Vec3 = x[range.clone()].iter().zip(m).map(|(xi, mi)| xi * *mi).sum::<Vec3>() / total;
            for i in range {
                v[i] = body.velocity + body.angular_velocity.cross(&(x[i] - cm));
            }
        }
        for &p in &self.holds.pinned_vertices {
            v[p] = Vec3::zeros();
        }
        let mut state = State { t: 0.0, x, v };
        self.holds.for_each_prescribed(&self.mesh.vertex_rest_x, 0.0, 0.0, |i, k| {
            state.x[i] = k.x;
            state.v[i] = k.v;
        });
        state
    }

    /// Linear momentum Σ (M v)_i [kg·m/s].
    pub fn linear_momentum(&self, v: &[Vec3]) -> Vec3 {
        let mut mv = vec![Vec3::zeros(); self.vertex_count()];
        self.mass.matrix.mul(v, &mut mv);
        mv.iter().sum()
    }

    /// Angular momentum about the origin Σ x_i × (M v)_i [kg·m²/s].
    pub fn angular_momentum(&self, x: &[Vec3], v: &[Vec3]) -> Vec3 {
        let mut mv = vec![Vec3::zeros(); self.vertex_count()];
        self.mass.matrix.mul(v, &mut mv);
        x.iter().zip(&mv).map(|(xi, p)| xi.cross(p)).sum()
    }

    /// Calls `f(vertex, kinematics)` for every prescribed vertex at time t (`t_ref` as in
    /// [`crate::constraint::Keyframes::at`]).
    #[inline]
    pub fn for_each_prescribed(&self, t: f64, t_ref: f64, f: impl FnMut(usize, crate::constraint::Kinematics)) {
        self.holds.for_each_prescribed(&self.mesh.vertex_rest_x, t, t_ref, f);
    }

    /// Strain energy density ψ(C) of each tet [J/m³] at positions `x` (shape (vertex_count, 3)),
    /// in tet order, into `out` (length tet_count).
    pub fn tet_energy_density(&self, x: &[Vec3], out: &mut [f64]) {
        use crate::material::Hyperelastic;
        let mesh = &self.mesh;
        for (((psi, t), rest), &m) in out.iter_mut().zip(&mesh.tet_vertices).zip(&mesh.tet_rest).zip(&self.elastic.tet_material) {
            let [a, b, c, d] = t.map(|i| x[i as usize]);
            let ds = crate::Mat3::from_columns(&[b - a, c - a, d - a]);
            *psi = self.elastic.materials[m as usize].elastic.energy_density(&(ds * rest.inverse_edges));
        }
    }

    /// Index of the body named `name`.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }
}

/// The extent of a set of points: the diagonal of their bounding box [m] (at least the smallest
/// positive number, so that fractions of it stay positive).
pub fn extent(x: &[Vec3]) -> f64 {
    let (lo, hi) = x.iter().fold((Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    (hi - lo).norm().max(f64::MIN_POSITIVE)
}
