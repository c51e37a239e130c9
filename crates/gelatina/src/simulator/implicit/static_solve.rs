//! Static equilibrium (docs/physics.md §8.5): the positions that minimize the potential energy
//! `Ψ(x) − f_extᵀx (+ springs, + the plane barrier)`, by the implicit steps' Newton method with
//! no inertia. When Newton fails under the full load, the load is applied in steps: from the
//! last equilibrium found, a fraction more, halved on failure and doubled on success.

use super::potential::{coupled_vertices, minimize_held, Held, PotentialWorkspace, Stage, StagePotential, Statics};
use crate::error::{GelatinaError, Result};
use crate::integrator::{ImplicitSettings, IncrementalPotential, NewtonMatrix, NewtonStats, NewtonWorkspace, StageFailure};
use crate::model::Model;
use crate::Vec3;

/// Newton stops when the root mean square of an iteration's change falls below this fraction
/// of the model's size.
pub const STATIC_TOLERANCE_RELATIVE: f64 = 1e-11;
/// Load stepping gives up when its increment falls below this fraction of the load.
const MIN_LOAD_INCREMENT: f64 = 1.0 / 1024.0;
/// The mass matrix's weight in Newton's matrix, relative to the fastest wave's squared speed
/// over the model's size squared: far below any elastic stiffness, it only keeps the matrix
/// definite along rigid motions no support holds.
const STATIC_REGULARIZATION_RELATIVE: f64 = 1e-9;

/// An equilibrium and what holds it there.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticSolution {
    /// Positions [m], shape (vertex_count, 3).
    pub x: Vec<Vec3>,
    /// Reaction forces [N] at pinned then prescribed vertices (`Model::reaction_vertices`).
    pub reactions: Vec<Vec3>,
    /// The largest force imbalance on a free vertex [N].
    pub residual: f64,
    /// The largest external force on a vertex [N] (the residual's scale).
    pub load_scale: f64,
    /// Load steps taken (1 when the full load converged at once).
    pub load_steps: u32,
    /// Newton's counters.
    pub newton: NewtonStats,
}

/// The static equilibrium of `model` under its loads at time 0 (prescribed vertices at their
/// paths' start), from its rest positions.
pub fn solve_static(model: &Model, settings: ImplicitSettings) -> Result<StaticSolution> {
    settings.newton.validate()?;
    let n = model.vertex_count();
    let mut matrix = NewtonMatrix::new(&coupled_vertices(model), &model.holds.vertex_eliminated, settings.linear_solver)?;
    let mut ws = PotentialWorkspace::new(model, &matrix);
    let mut newton = NewtonWorkspace::new(n, matrix.dim());
    let extent = crate::model::extent(&model.mesh.vertex_rest_x);
    let wave = model.elastic.materials.iter().map(|m| m.elastic.moduli().p_wave_speed(m.density)).fold(0.0, f64::max);
    let regularization = STATIC_REGULARIZATION_RELATIVE * (wave / extent).powi(2);
    let mut stage = Stage::new(n);
    let mut x = model.initial_state().x;
    model.for_each_prescribed(0.0, 0.0, |i, k| x[i] = k.x);
    stage.x_start.copy_from_slice(&x);
    stage.x_hat.copy_from_slice(&x);
    stage.x_base.copy_from_slice(&x);
    let mut lagged = vec![Vec3::zeros(); n];
    let loads = &model.loads;
    loads.add_quadratic_drag(&x, &stage.v_start, &model.mesh.surface_faces, &mut lagged);
    stage.lagged = lagged;
    let scale = vec![STATIC_TOLERANCE_RELATIVE * extent; matrix.dim()];
    let mut stats = NewtonStats::default();
    let (mut done, mut increment, mut load_steps) = (0.0f64, 1.0f64, 0u32);
    let mut trial = x.clone();
    let constraint_tolerance = super::stepper::CONSTRAINT_TOLERANCE_RELATIVE * extent;
    let mut violation = vec![0.0; model.constraints.row_count()];
    while done < 1.0 {
        let target = (done + increment).min(1.0);
        stage.statics = Some(Statics { load_scale: target, regularization });
        trial.copy_from_slice(&x);
        let mut potential = StagePotential { model, stage: &stage, ws: &mut ws };
        let held = Held { tolerance: constraint_tolerance, penalty_per_mass: (wave / extent).powi(2), violation: &mut violation };
        match minimize_held(&mut potential, &mut matrix, &mut newton, &mut trial, &scale, settings.newton.max_iterations, &mut stats, held)
        {
            Ok(_) => {
                x.copy_from_slice(&trial);
                done = target;
                load_steps += 1;
                increment *= 2.0;
            }
            Err(failure @ (StageFailure::NotConverged { .. } | StageFailure::Inverted { .. } | StageFailure::Penetrated { .. })) => {
                increment *= 0.5;
                if increment < MIN_LOAD_INCREMENT {
                    return Err(GelatinaError::IntegrationFailed {
                        time: 0.0,
                        reason: format!(
                            "the static solve found no equilibrium beyond {:.1} % of the load ({failure:?}); is every body held (pinned, or resting on a plane)?",
                            100.0 * done
                        ),
                    });
                }
            }
            Err(other) => {
                return Err(GelatinaError::IntegrationFailed { time: 0.0, reason: format!("the static solve failed: {other:?}") })
            }
        }
    }
    // Forces at the equilibrium: the residual on free vertices, the reactions on held ones.
    let mut potential = StagePotential { model, stage: &stage, ws: &mut ws };
    let mut gradient = vec![0.0; matrix.dim()];
    potential
        .gradient_hessian(&x, &mut gradient, &mut matrix)
        .map_err(|e| GelatinaError::IntegrationFailed { time: 0.0, reason: format!("the equilibrium could not be evaluated: {e:?}") })?;
    let residual = gradient.chunks(3).map(|g| Vec3::new(g[0], g[1], g[2]).norm()).fold(0.0, f64::max);
    let reactions = model.holds.reaction_vertices.iter().map(|&p| -ws.force[p]).collect();
    let mut external = model.gravity.vertex_force.clone();
    for pf in &loads.point_forces {
        for &i in &pf.vertices {
            external[i] += pf.force.at(0.0, 0.0).value;
        }
    }
    let load_scale = external.iter().map(|f| f.norm()).fold(0.0, f64::max);
    Ok(StaticSolution { x, reactions, residual, load_scale, load_steps, newton: stats })
}
