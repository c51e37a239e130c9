//! `finalize`: the bodies concatenated into one global mesh, the rest data of every tet, the
//! mass matrix and its factorization, gravity as vertex forces, the tet colouring of the force
//! loop, the holds, the constraint set, the event times and the collision view.

use super::builder::ModelBuilder;
use super::{extent, Body, Gravity, Holds, Model, ModelMesh};
use crate::collision::ImpactResponse;
use crate::constraint::ConstraintSet;
use crate::error::{GelatinaError, Result};
use crate::force::{ElasticTets, TetColoring, PARALLEL_MIN_TETS};
use crate::mass::{Mass, MassMatrix, MassSolver};
use crate::material::Material;
use crate::mesh::{Surface, TetRest};

impl ModelBuilder {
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
        let mut bodies: Vec<Body> = Vec::new();
        let mut surface_faces = Vec::new();
        for (body, mesh, material) in &self.bodies {
            let offset = vertex_rest_x.len();
            surface_faces.extend(Surface::of(mesh).face_vertices.iter().map(|f| f.map(|i| (i + offset) as u32)));
            vertex_rest_x.extend_from_slice(&mesh.vertex_x);
            tet_vertices.extend(mesh.tet_vertices.iter().map(|t| t.map(|i| (i + offset) as u32)));
            // Distinct materials once; each tet takes the index of its own.
            let indices: Vec<u32> = material
                .materials
                .iter()
                .map(|m| {
                    materials.iter().position(|known| known == m).unwrap_or_else(|| {
                        materials.push(*m);
                        materials.len() - 1
                    }) as u32
                })
                .collect();
            tet_material.extend((0..mesh.tet_count()).map(|t| indices[material.tet_material.get(t).map_or(0, |&m| m as usize)]));
            bodies.push(body.clone());
        }
        let n = vertex_rest_x.len();
        let tet_rest: Vec<TetRest> = tet_vertices
            .iter()
            .enumerate()
            .map(|(tet, t)| {
                TetRest::new(t.map(|i| vertex_rest_x[i as usize]))
                    .ok_or_else(|| GelatinaError::Model(format!("tet {tet} has a singular rest shape")))
            })
            .collect::<Result<_>>()?;
        let tet_mass: Vec<f64> = tet_rest.iter().zip(&tet_material).map(|(r, &m)| r.volume * materials[m as usize].density).collect();
        let matrix = MassMatrix::assemble(n, &tet_vertices, &tet_mass, self.mass_kind);
        let holds = self.holds(n)?;
        self.validate_initial_gaps(&vertex_rest_x, &holds.vertex_eliminated)?;
        for b in bodies.iter().filter(|b| b.contact.impact == ImpactResponse::Rigid) {
            if let Some(i) = b.vertices().find(|&i| holds.vertex_eliminated[i]) {
                return Err(GelatinaError::Model(format!(
                    "body '{}': rigid impacts need a free body, but its vertex {} is {}; use vertex impacts for it",
                    b.name,
                    i - b.vertex_start,
                    if holds.vertex_pinned[i] { "pinned" } else { "prescribed" }
                )));
            }
        }
        if holds.vertex_eliminated.iter().all(|&e| e) {
            return Err(GelatinaError::Model("every vertex is pinned or prescribed; nothing would move".into()));
        }
        let solver = MassSolver::new(&matrix, &holds.vertex_eliminated, self.mass_solve)?;
        let constraints = ConstraintSet::new(self.constraints.clone(), self.baumgarte, &vertex_rest_x, &holds.vertex_eliminated, &solver)?;
        let mut event_times: Vec<f64> = self.loads.impulses.iter().map(|i| i.time).collect();
        event_times.extend(self.prescriptions.iter().flat_map(|p| p.motion.rate_jumps()));
        event_times.sort_by(f64::total_cmp);
        event_times.dedup();
        let gravity = Gravity { acceleration: self.gravity, vertex_force: matrix.lumped.iter().map(|&m| self.gravity * m).collect() };
        let coloring = TetColoring::new(&vertex_rest_x, &tet_vertices, &tet_rest, &tet_material, tet_vertices.len() >= PARALLEL_MIN_TETS);
        let collision = self.collision_model(&bodies, &holds, &vertex_rest_x, &surface_faces, extent(&vertex_rest_x))?;
        Ok(Model {
            mesh: ModelMesh { vertex_rest_x, tet_vertices, tet_rest, surface_faces },
            bodies,
            elastic: ElasticTets::new(materials, tet_material, coloring),
            mass: Mass { matrix, solver },
            gravity,
            holds,
            constraints,
            loads: self.loads.clone(),
            event_times,
            collision,
        })
    }

    /// The pinned and prescribed vertices of a model of `n` vertices.
    fn holds(&self, n: usize) -> Result<Holds> {
        let mut vertex_pinned = vec![false; n];
        for &p in &self.pinned {
            vertex_pinned[p] = true;
        }
        let pinned_vertices: Vec<usize> = (0..n).filter(|&i| vertex_pinned[i]).collect();
        if pinned_vertices.len() == n {
            return Err(GelatinaError::Model("every vertex is pinned; nothing would move".into()));
        }
        self.validate_holds(n, &vertex_pinned)?;
        let prescribed_vertices: Vec<usize> = self.prescriptions.iter().flat_map(|p| p.vertices.iter().copied()).collect();
        let mut vertex_eliminated = vertex_pinned.clone();
        for &p in &prescribed_vertices {
            vertex_eliminated[p] = true;
        }
        let reaction_vertices = pinned_vertices.iter().chain(&prescribed_vertices).copied().collect();
        Ok(Holds {
            vertex_pinned,
            pinned_vertices,
            prescriptions: self.prescriptions.clone(),
            prescribed_vertices,
            vertex_eliminated,
            reaction_vertices,
        })
    }
}
