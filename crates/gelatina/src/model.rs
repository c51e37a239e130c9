//! The read-only Model and the builder that finalizes it (DESIGN §1).

use crate::error::{GelatinaError, Result};
use crate::force::{TetColoring, PARALLEL_MIN_TETS};
use crate::mass::{MassKind, MassMatrix, MassSolveMethod, MassSolver};
use crate::material::Material;
use crate::mesh::TetMesh;
use crate::state::State;
use crate::{Mat3, Vec3};

/// Rest data of one tet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TetRest {
    /// `B = Dm⁻¹`, the inverse of the rest edge matrix [1/m]; `C = Ds B`.
    pub inverse_edges: Mat3,
    /// Rest volume V0 [m³].
    pub volume: f64,
}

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
}

/// Everything constant during a run. Built by [`ModelBuilder::finalize`]; read-only after.
#[derive(Debug)]
pub struct Model {
    /// Rest (and initial) vertex positions [m], shape (vertex_count, 3).
    pub vertex_rest_x: Vec<Vec3>,
    /// Global vertex indices of each tet, positively oriented, shape (tet_count, 4).
    pub tet_vertices: Vec<[u32; 4]>,
    /// Rest data of each tet, length tet_count.
    pub tet_rest: Vec<TetRest>,
    /// Index into `materials` of each tet, length tet_count.
    pub tet_material: Vec<u32>,
    /// Distinct materials.
    pub materials: Vec<Material>,
    /// Bodies, in the order they were added.
    pub bodies: Vec<Body>,
    /// Mass matrix (scalar, n×n).
    pub mass: MassMatrix,
    /// Factorized mass of the free vertices.
    pub mass_solver: MassSolver,
    /// Gravitational acceleration [m/s²].
    pub gravity: Vec3,
    /// Gravity as a generalized force on each vertex, `g Σ_{T∋i} m_T/4` [N].
    pub vertex_gravity_force: Vec<Vec3>,
    /// Whether each vertex is pinned, length vertex_count.
    pub vertex_pinned: Vec<bool>,
    /// Pinned vertices, sorted.
    pub pinned_vertices: Vec<usize>,
    /// The tets packed and coloured for the force loop.
    pub coloring: TetColoring,
}

impl Model {
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.vertex_rest_x.len()
    }

    /// Number of tets.
    pub fn tet_count(&self) -> usize {
        self.tet_vertices.len()
    }

    /// Whether any material is viscous.
    pub fn is_viscous(&self) -> bool {
        self.materials.iter().any(Material::is_viscous)
    }

    /// Gravitational potential energy `−Σ m_i g·x_i` [J] (zero at the origin).
    pub fn gravitational_energy(&self, x: &[Vec3]) -> f64 {
        -x.iter().zip(&self.vertex_gravity_force).map(|(xi, fi)| fi.dot(xi)).sum::<f64>()
    }

    /// The initial state: rest positions, and each body's rigid initial motion
    /// `v_i = v_body + ω × (x_i − x_cm)` (pinned vertices at rest).
    pub fn initial_state(&self) -> State {
        let x = self.vertex_rest_x.clone();
        let mut v = vec![Vec3::zeros(); self.vertex_count()];
        for body in &self.bodies {
            let range = body.vertex_start..body.vertex_start + body.vertex_count;
            let m = &self.mass.lumped[range.clone()];
            let total: f64 = m.iter().sum();
            // Lumped masses give the exact centre of mass of linear tets.
            let cm: Vec3 = x[range.clone()].iter().zip(m).map(|(xi, mi)| xi * *mi).sum::<Vec3>() / total;
            for i in range {
                v[i] = body.velocity + body.angular_velocity.cross(&(x[i] - cm));
            }
        }
        for &p in &self.pinned_vertices {
            v[p] = Vec3::zeros();
        }
        State { t: 0.0, x, v }
    }

    /// Linear momentum Σ (M v)_i [kg·m/s].
    pub fn linear_momentum(&self, v: &[Vec3]) -> Vec3 {
        let mut mv = vec![Vec3::zeros(); self.vertex_count()];
        self.mass.mul(v, &mut mv);
        mv.iter().sum()
    }

    /// Angular momentum about the origin Σ x_i × (M v)_i [kg·m²/s].
    pub fn angular_momentum(&self, x: &[Vec3], v: &[Vec3]) -> Vec3 {
        let mut mv = vec![Vec3::zeros(); self.vertex_count()];
        self.mass.mul(v, &mut mv);
        x.iter().zip(&mv).map(|(xi, p)| xi.cross(p)).sum()
    }

    /// Index of the body named `name`.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }
}

/// Collects bodies, materials and pins; [`ModelBuilder::finalize`] makes the [`Model`].
#[derive(Debug, Clone)]
pub struct ModelBuilder {
    gravity: Vec3,
    mass_kind: MassKind,
    mass_solve: MassSolveMethod,
    bodies: Vec<(Body, TetMesh, Material)>,
    pinned: Vec<usize>,
}

impl ModelBuilder {
    /// A builder with gravitational acceleration `gravity` [m/s²].
    pub fn new(gravity: [f64; 3]) -> Self {
        ModelBuilder {
            gravity: Vec3::from(gravity),
            mass_kind: MassKind::Consistent,
            mass_solve: MassSolveMethod::Auto,
            bodies: Vec::new(),
            pinned: Vec::new(),
        }
    }

    /// Chooses the consistent (default) or lumped mass matrix.
    pub fn mass_kind(&mut self, kind: MassKind) -> &mut Self {
        self.mass_kind = kind;
        self
    }

    /// Chooses how the consistent mass is solved (default: by size).
    pub fn mass_solve(&mut self, method: MassSolveMethod) -> &mut Self {
        self.mass_solve = method;
        self
    }

    /// Adds a body with its mesh already in place (world coordinates); returns its index.
    pub fn add_body(&mut self, name: &str, mesh: TetMesh, material: Material) -> Result<usize> {
        if self.bodies.iter().any(|(b, _, _)| b.name == name) {
            return Err(GelatinaError::Model(format!("a body named '{name}' already exists; body names must be unique")));
        }
        let (vertex_start, tet_start) =
            self.bodies.last().map(|(b, _, _)| (b.vertex_start + b.vertex_count, b.tet_start + b.tet_count)).unwrap_or((0, 0));
        let body = Body {
            name: name.to_owned(),
            vertex_start,
            vertex_count: mesh.vertex_count(),
            tet_start,
            tet_count: mesh.tet_count(),
            velocity: Vec3::zeros(),
            angular_velocity: Vec3::zeros(),
        };
        self.bodies.push((body, mesh, material));
        Ok(self.bodies.len() - 1)
    }

    /// Sets a body's initial linear velocity [m/s] and angular velocity about its centre of mass
    /// [rad/s].
    pub fn set_initial_motion(&mut self, body: usize, velocity: [f64; 3], angular_velocity: [f64; 3]) -> Result<()> {
        let b = self.body_mut(body)?;
        for (name, value) in [("velocity", velocity), ("angular_velocity", angular_velocity)] {
            if value.iter().any(|c| !c.is_finite()) {
                return Err(GelatinaError::Model(format!("body '{}': {name} {value:?} must have finite components", b.name)));
            }
        }
        b.velocity = Vec3::from(velocity);
        b.angular_velocity = Vec3::from(angular_velocity);
        Ok(())
    }

    fn body_mut(&mut self, body: usize) -> Result<&mut Body> {
        let count = self.bodies.len();
        self.bodies
            .get_mut(body)
            .map(|(b, _, _)| b)
            .ok_or_else(|| GelatinaError::Model(format!("there is no body {body}; the model has {count} bodies")))
    }

    /// Pins the given vertices of `body` (indices local to the body).
    pub fn pin(&mut self, body: usize, vertices: &[usize]) -> Result<()> {
        let b = self.body_mut(body)?.clone();
        for &v in vertices {
            if v >= b.vertex_count {
                return Err(GelatinaError::Model(format!(
                    "body '{}' has {} vertices (valid indices 0..{}); cannot pin vertex {v}",
                    b.name, b.vertex_count, b.vertex_count
                )));
            }
            self.pinned.push(b.vertex_start + v);
        }
        Ok(())
    }

    /// Builds the read-only model: rest data per tet, mass matrix and its factorization,
    /// gravity forces and the tet colouring used by the force loop.
    pub fn finalize(&self) -> Result<Model> {
        if self.bodies.is_empty() {
            return Err(GelatinaError::Model("the scene has no bodies; add at least one".into()));
        }
        if self.gravity.iter().any(|c| !c.is_finite()) {
            return Err(GelatinaError::Model(format!("gravity {:?} must have finite components", self.gravity)));
        }
        let mut vertex_rest_x = Vec::new();
        let mut tet_vertices = Vec::new();
        let mut tet_material = Vec::new();
        let mut materials: Vec<Material> = Vec::new();
        let mut bodies = Vec::new();
        for (body, mesh, material) in &self.bodies {
            let offset = vertex_rest_x.len();
            if offset + mesh.vertex_count() > u32::MAX as usize {
                return Err(GelatinaError::Model("more than 2³² vertices are not supported".into()));
            }
            vertex_rest_x.extend_from_slice(&mesh.vertex_x);
            tet_vertices.extend(mesh.tet_vertices.iter().map(|t| t.map(|i| (i + offset) as u32)));
            let material_index = match materials.iter().position(|m| m == material) {
                Some(i) => i,
                None => {
                    materials.push(*material);
                    materials.len() - 1
                }
            };
            tet_material.extend(std::iter::repeat_n(material_index as u32, mesh.tet_count()));
            bodies.push(body.clone());
        }
        let n = vertex_rest_x.len();
        let tet_rest: Vec<TetRest> = tet_vertices
            .iter()
            .enumerate()
            .map(|(tet, t)| {
                let [x0, x1, x2, x3] = t.map(|i| vertex_rest_x[i as usize]);
                let dm = Mat3::from_columns(&[x1 - x0, x2 - x0, x3 - x0]);
                let volume = dm.determinant() / 6.0;
                let inverse_edges = dm.try_inverse().ok_or_else(|| GelatinaError::Model(format!("tet {tet} has a singular rest shape")))?;
                Ok(TetRest { inverse_edges, volume })
            })
            .collect::<Result<_>>()?;
        let tet_mass: Vec<f64> = tet_rest.iter().zip(&tet_material).map(|(r, &m)| r.volume * materials[m as usize].density).collect();
        let mass = MassMatrix::assemble(n, &tet_vertices, &tet_mass, self.mass_kind);
        let mut vertex_pinned = vec![false; n];
        for &p in &self.pinned {
            vertex_pinned[p] = true;
        }
        let pinned_vertices: Vec<usize> = (0..n).filter(|&i| vertex_pinned[i]).collect();
        if pinned_vertices.len() == n {
            return Err(GelatinaError::Model("every vertex is pinned; nothing would move".into()));
        }
        let mass_solver = MassSolver::new(&mass, &vertex_pinned, self.mass_solve)?;
        let vertex_gravity_force = mass.lumped.iter().map(|&m| self.gravity * m).collect();
        let coloring = TetColoring::new(n, &tet_vertices, &tet_rest, &tet_material, tet_vertices.len() >= PARALLEL_MIN_TETS);
        Ok(Model {
            vertex_rest_x,
            tet_vertices,
            tet_rest,
            tet_material,
            materials,
            bodies,
            mass,
            mass_solver,
            gravity: self.gravity,
            vertex_gravity_force,
            vertex_pinned,
            pinned_vertices,
            coloring,
        })
    }
}
