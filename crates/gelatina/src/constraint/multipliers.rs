//! The multiplier solve of docs/physics.md §7 for the hard constraints:
//!
//! ```text
//! M_ff a_f = F_f − M_fp a_p + J_fᵀ λ,     J a = −J̇ v − 2ζω ḣ − ω² h
//! ```
//!
//! by the Schur complement: first `a⁰ = M_ff⁻¹(F_f − M_fp a_p)`, then `S λ = r` with
//! `S = J_f M_ff⁻¹ J_fᵀ` and `r = −J̇ v − 2ζω ḣ − ω² h − J a⁰`, then `a = a⁰ + M_ff⁻¹ J_fᵀ λ`.
//! The mass is scalar per coordinate, so S needs only the block of `M_ff⁻¹` among the free
//! vertices that constraints touch; it is computed once (one mass solve per such vertex). While
//! every Jacobian is constant S is factorized once; a distance constraint makes it re-assembled
//! and re-factorized per evaluation (it is small: one row per scalar constraint).
//!
//! Soft constraints (compliance α > 0) are not in S: they are stiff springs, `λ = −h/α`.

use super::bilateral::{Constraint, Row};
use crate::error::{GelatinaError, Result};
use crate::mass::{MassSolveWorkspace, MassSolver};
use crate::Vec3;

/// Baumgarte stabilization of the constraint drift: the drift obeys `ḧ + 2ζω ḣ + ω² h = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Baumgarte {
    /// ω [rad/s]: how fast drift is pulled back (1/ω is the time scale).
    pub frequency: f64,
    /// ζ (dimensionless): 1 is critical damping, the fastest return without overshoot.
    pub damping_ratio: f64,
}

impl Default for Baumgarte {
    /// ω = 50 rad/s (drift decays over ≈ 20 ms, slower than the bodies' vibrations so explicit
    /// steps stay stable), critically damped.
    fn default() -> Self {
        Baumgarte { frequency: 50.0, damping_ratio: 1.0 }
    }
}

/// A row whose Schur pivot falls below this fraction of its diagonal is (numerically) a
/// combination of the rows before it: the constraint it belongs to is redundant or conflicting.
const REDUNDANT_PIVOT_RELATIVE: f64 = 1e-9;
/// Marks a vertex that has no column in the inverse-mass block.
const NOT_LOCAL: u32 = u32::MAX;

/// The constraints of a model and what their solve needs; read-only after the build.
#[derive(Debug, Clone, Default)]
pub struct ConstraintSet {
    /// The constraints, in the order given.
    pub constraints: Vec<Constraint>,
    /// First row of each constraint (length constraints + 1).
    pub row_start: Vec<usize>,
    /// Drift stabilization.
    pub baumgarte: Baumgarte,
    /// Rows of hard constraints, in order.
    hard_rows: Vec<usize>,
    /// Per vertex: its index in the inverse-mass block, or NOT_LOCAL.
    local: Vec<u32>,
    /// Number of free constrained vertices, c.
    block_size: usize,
    /// Inverse-mass block among the free constrained vertices (c×c, row major) [1/kg].
    inverse_mass: Vec<f64>,
    /// Whether S is the same in every configuration.
    constant: bool,
    /// Cholesky factor of S when it is constant (lower, row major).
    factor: Vec<f64>,
}

/// Scratch of the constraint evaluation; one per integrator.
pub struct ConstraintWorkspace {
    /// Rows at the last evaluation.
    pub rows: Vec<Row>,
    /// Multiplier of each row at the last evaluation [N].
    pub lambda: Vec<f64>,
    /// Multipliers of a first correction pass, when there are two (with contacts).
    pub first_pass: Vec<f64>,
    s: Vec<f64>,
    r: Vec<f64>,
    g: Vec<Vec3>,
    da: Vec<Vec3>,
    mass: MassSolveWorkspace,
}

impl ConstraintSet {
    /// Prepares `constraints` for a model with free-vertex mass solver `solver` and initial
    /// positions `x0`; rejects redundant or conflicting ones.
    pub fn new(constraints: Vec<Constraint>, baumgarte: Baumgarte, x0: &[Vec3], eliminated: &[bool], solver: &MassSolver) -> Result<Self> {
        let n = x0.len();
        let mut row_start = vec![0];
        let mut hard_rows = Vec::new();
        for c in &constraints {
            let start = *row_start.last().unwrap_or(&0);
            if c.compliance == 0.0 {
                if c.kind.vertices().iter().all(|&i| eliminated[i]) {
                    return Err(GelatinaError::Model(format!(
                        "constraint '{}' involves only pinned or prescribed vertices; it can hold nothing",
                        c.name
                    )));
                }
                hard_rows.extend(start..start + c.kind.row_count());
            }
            row_start.push(start + c.kind.row_count());
        }
        let mut local = vec![NOT_LOCAL; n];
        let mut local_vertices = Vec::new();
        for c in constraints.iter().filter(|c| c.compliance == 0.0) {
            for i in c.kind.vertices() {
                if !eliminated[i] && local[i] == NOT_LOCAL {
                    local[i] = local_vertices.len() as u32;
                    local_vertices.push(i);
                }
            }
        }
        // Column j of the block: M_ff⁻¹ applied to a unit force on vertex j (x component).
        let cl = local_vertices.len();
        let mut inverse_mass = vec![0.0; cl * cl];
        let mut ws = solver.workspace();
        let (mut unit, mut column) = (vec![Vec3::zeros(); n], vec![Vec3::zeros(); n]);
        for (j, &vj) in local_vertices.iter().enumerate() {
            unit[vj] = Vec3::new(1.0, 0.0, 0.0);
            solver.solve(&unit, &mut column, &mut ws);
            unit[vj] = Vec3::zeros();
            for (i, &vi) in local_vertices.iter().enumerate() {
                inverse_mass[i * cl + j] = column[vi].x;
            }
        }
        let constant = constraints.iter().all(|c| c.compliance > 0.0 || c.kind.has_constant_jacobian());
        let mut set = ConstraintSet {
            constraints,
            row_start,
            baumgarte,
            hard_rows,
            local,
            block_size: cl,
            inverse_mass,
            constant,
            factor: Vec::new(),
        };
        let mut cws = set.workspace(solver);
        let v0 = vec![Vec3::zeros(); n];
        set.evaluate_rows(x0, &v0, &mut cws.rows);
        set.assemble(&cws.rows, &mut cws.s);
        if let Err(k) = cholesky_in_place(&mut cws.s, set.hard_rows.len()) {
            let row = set.hard_rows[k];
            let owner = set.row_owner(row);
            return Err(GelatinaError::Model(format!(
                "constraint '{}' is redundant with or conflicts with the constraints before it (or with pins and prescribed \
                 vertices): it removes no motion they leave free; remove it or one of them",
                set.constraints[owner].name
            )));
        }
        if set.constant {
            set.factor = cws.s;
        }
        Ok(set)
    }

    /// Whether there are any constraints.
    pub fn is_empty(&self) -> bool {
        self.constraints.is_empty()
    }

    /// Total number of scalar rows.
    pub fn row_count(&self) -> usize {
        *self.row_start.last().unwrap_or(&0)
    }

    /// The constraint a row belongs to.
    pub fn row_owner(&self, row: usize) -> usize {
        self.row_start.partition_point(|&s| s <= row) - 1
    }

    /// Scratch for this set.
    pub fn workspace(&self, solver: &MassSolver) -> ConstraintWorkspace {
        let m = self.hard_rows.len();
        let n = self.local.len();
        let vectors = if self.is_empty() { 0 } else { n };
        ConstraintWorkspace {
            rows: vec![Row::default(); self.row_count()],
            lambda: vec![0.0; self.row_count()],
            first_pass: vec![0.0; self.row_count()],
            s: vec![0.0; m * m],
            r: vec![0.0; m],
            g: vec![Vec3::zeros(); vectors],
            da: vec![Vec3::zeros(); vectors],
            mass: solver.workspace(),
        }
    }

    /// Evaluates every row at (x, v).
    pub fn evaluate_rows(&self, x: &[Vec3], v: &[Vec3], rows: &mut [Row]) {
        for (c, w) in self.constraints.iter().zip(self.row_start.windows(2)) {
            c.kind.rows(x, v, &mut rows[w[0]..w[1]]);
        }
    }

    /// Evaluates the rows at (x, v) and adds the soft constraints' spring forces `Jᵀ(−h/α)` [N]
    /// to `force`; returns their power [W].
    pub fn add_soft_forces(&self, x: &[Vec3], v: &[Vec3], ws: &mut ConstraintWorkspace, force: &mut [Vec3]) -> f64 {
        self.evaluate_rows(x, v, &mut ws.rows);
        let mut power = 0.0;
        for (c, w) in self.constraints.iter().zip(self.row_start.windows(2)) {
            if c.compliance > 0.0 {
                for r in w[0]..w[1] {
                    let lambda = -ws.rows[r].h / c.compliance;
                    ws.lambda[r] = lambda;
                    power += lambda * ws.rows[r].apply(v);
                    for (i, coeff) in ws.rows[r].terms() {
                        force[*i] += coeff * lambda;
                    }
                }
            }
        }
        power
    }

    /// `S_kl = Σ c_k·c_l (M_ff⁻¹)_{vu}` over the free terms of hard rows k and l.
    fn assemble(&self, rows: &[Row], s: &mut [f64]) {
        let m = self.hard_rows.len();
        let cl = self.block_size;
        for (k, &rk) in self.hard_rows.iter().enumerate() {
            for (l, &rl) in self.hard_rows.iter().enumerate().take(k + 1) {
                let mut sum = 0.0;
                for (vi, ci) in rows[rk].terms() {
                    let li = self.local[*vi];
                    if li == NOT_LOCAL {
                        continue;
                    }
                    for (vj, cj) in rows[rl].terms() {
                        let lj = self.local[*vj];
                        if lj != NOT_LOCAL {
                            sum += ci.dot(cj) * self.inverse_mass[li as usize * cl + lj as usize];
                        }
                    }
                }
                s[k * m + l] = sum;
                s[l * m + k] = sum;
            }
        }
    }

    /// Solves `S λ = r` for the hard rows (rows evaluated) and adds `M_ff⁻¹ J_fᵀ λ` to `a`;
    /// `r` must hold the right-hand side. Returns false when S is singular here.
    fn solve_and_apply(&self, solver: &MassSolver, ws: &mut ConstraintWorkspace, a: &mut [Vec3]) -> bool {
        let m = self.hard_rows.len();
        if self.constant {
            cholesky_solve(&self.factor, m, &mut ws.r);
        } else {
            self.assemble(&ws.rows, &mut ws.s);
            if cholesky_in_place(&mut ws.s, m).is_err() {
                return false;
            }
            cholesky_solve(&ws.s, m, &mut ws.r);
        }
        for (k, &row) in self.hard_rows.iter().enumerate() {
            ws.lambda[row] = ws.r[k];
            for (i, c) in ws.rows[row].terms() {
                if self.local[*i] != NOT_LOCAL {
                    ws.g[*i] += c * ws.r[k];
                }
            }
        }
        solver.solve(&ws.g, &mut ws.da, &mut ws.mass);
        for (ai, dai) in a.iter_mut().zip(&ws.da) {
            *ai += dai;
        }
        for &row in &self.hard_rows {
            for (i, _) in ws.rows[row].terms() {
                ws.g[*i] = Vec3::zeros();
            }
        }
        true
    }

    /// Corrects the unconstrained accelerations `a` (pinned and prescribed ones already set) so
    /// that the hard constraints hold with Baumgarte stabilization. Rows must have been evaluated
    /// at (x, v) by [`Self::add_soft_forces`]. Returns the power of the hard constraints'
    /// forces [W], or None when the constraints are singular in this configuration.
    pub fn correct_accelerations(&self, v: &[Vec3], solver: &MassSolver, ws: &mut ConstraintWorkspace, a: &mut [Vec3]) -> Option<f64> {
        let Baumgarte { frequency: omega, damping_ratio: zeta } = self.baumgarte;
        for (k, &row) in self.hard_rows.iter().enumerate() {
            let r = &ws.rows[row];
            let hdot = r.apply(v);
            ws.r[k] = -r.jdot_v - 2.0 * zeta * omega * hdot - omega * omega * r.h - r.apply(a);
        }
        if !self.hard_rows.is_empty() && !self.solve_and_apply(solver, ws, a) {
            return None;
        }
        Some(self.hard_rows.iter().map(|&row| ws.lambda[row] * ws.rows[row].apply(v)).sum())
    }

    /// Projects velocities onto the hard constraints' tangent space: `v += M_ff⁻¹ J_fᵀ μ` with
    /// `J v = 0` after (an impulse through the mass matrix).
    pub fn project_velocities(&self, x: &[Vec3], solver: &MassSolver, ws: &mut ConstraintWorkspace, v: &mut [Vec3]) -> bool {
        if self.hard_rows.is_empty() {
            return true;
        }
        self.evaluate_rows(x, v, &mut ws.rows);
        for (k, &row) in self.hard_rows.iter().enumerate() {
            ws.r[k] = -ws.rows[row].apply(v);
        }
        self.solve_and_apply(solver, ws, v)
    }

    /// Rows of the hard constraints.
    pub fn hard_rows(&self) -> &[usize] {
        &self.hard_rows
    }

    /// Force [N] each constraint exerts on its primary vertex, from the multipliers of the last
    /// evaluation.
    pub fn primary_forces(&self, ws: &ConstraintWorkspace) -> Vec<Vec3> {
        self.constraints
            .iter()
            .zip(self.row_start.windows(2))
            .map(|(c, w)| {
                let p = c.kind.primary_vertex();
                (w[0]..w[1])
                    .map(|r| ws.rows[r].terms().iter().filter(|(i, _)| *i == p).map(|(_, coeff)| coeff * ws.lambda[r]).sum::<Vec3>())
                    .sum()
            })
            .collect()
    }

    /// Drift |h| [m] of each constraint at the last evaluation.
    pub fn drift(&self, ws: &ConstraintWorkspace) -> Vec<f64> {
        self.row_start.windows(2).map(|w| ws.rows[w[0]..w[1]].iter().map(|r| r.h * r.h).sum::<f64>().sqrt()).collect()
    }
}

/// Dense Cholesky `A = L Lᵀ` in place (lower triangle, row major, m×m). A hand-written loop
/// rather than a library's because a failure must name the row whose pivot vanished: that row
/// is the redundant constraint. Err(k) when pivot k is not clearly positive.
fn cholesky_in_place(a: &mut [f64], m: usize) -> std::result::Result<(), usize> {
    for k in 0..m {
        let diagonal = a[k * m + k];
        let pivot = diagonal - (0..k).map(|j| a[k * m + j] * a[k * m + j]).sum::<f64>();
        // Also catches a NaN pivot.
        if pivot.is_nan() || pivot <= REDUNDANT_PIVOT_RELATIVE * diagonal {
            return Err(k);
        }
        let l_kk = pivot.sqrt();
        a[k * m + k] = l_kk;
        for i in k + 1..m {
            let s = a[i * m + k] - (0..k).map(|j| a[i * m + j] * a[k * m + j]).sum::<f64>();
            a[i * m + k] = s / l_kk;
        }
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place with the factor of [`cholesky_in_place`].
fn cholesky_solve(l: &[f64], m: usize, b: &mut [f64]) {
    for i in 0..m {
        let s = b[i] - (0..i).map(|j| l[i * m + j] * b[j]).sum::<f64>();
        b[i] = s / l[i * m + i];
    }
    for i in (0..m).rev() {
        let s = b[i] - (i + 1..m).map(|j| l[j * m + i] * b[j]).sum::<f64>();
        b[i] = s / l[i * m + i];
    }
}

/// The rows and multipliers of the last evaluation (a frame's forces are read from them) and
/// the mass solve's warm start; the rest is scratch.
impl crate::checkpoint::Persist for ConstraintWorkspace {
    fn persist(&mut self, ar: &mut crate::checkpoint::Archive<'_>) -> crate::error::Result<()> {
        ar.fixed(&mut self.rows)?;
        ar.fixed(&mut self.lambda)?;
        ar.fixed(&mut self.first_pass)?;
        ar.item(&mut self.mass)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_and_names_the_dependent_row() {
        let a = [4.0, 2.0, 0.0, 2.0, 5.0, 1.0, 0.0, 1.0, 3.0];
        let mut l = a;
        cholesky_in_place(&mut l, 3).unwrap();
        let mut b = [1.0, 2.0, 3.0];
        cholesky_solve(&l, 3, &mut b);
        for i in 0..3 {
            let ax: f64 = (0..3).map(|j| a[i * 3 + j] * b[j]).sum();
            assert!((ax - [1.0, 2.0, 3.0][i]).abs() < 1e-12);
        }
        // Row 2 = row 0 + row 1 of a Gram matrix: the third pivot vanishes.
        let rows = [[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]];
        let mut g = [0.0; 9];
        for i in 0..3 {
            for j in 0..3 {
                g[i * 3 + j] = rows[i][0] * rows[j][0] + rows[i][1] * rows[j][1];
            }
        }
        assert_eq!(cholesky_in_place(&mut g, 3), Err(2));
    }
}
