//! Assembly of the scalar mass matrix.
//!
//! For a linear tet of mass m, `M_T[i][j] = (m/20)(1 + δij)`, so `½vᵀM_T v` equals
//! `(m/20)(Σ|vi|² + Σ_{i<j} vi·vj)`. The full 3n×3n matrix is `M_s ⊗ I₃`; only the scalar n×n
//! matrix M_s is stored. Lumped mass puts the row sums (m/4 per tet corner) on the diagonal.

use crate::Vec3;

/// Which mass matrix drives the dynamics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MassKind {
    /// The consistent mass matrix of linear tets (the paper's; the default).
    #[default]
    Consistent,
    /// Row sums on the diagonal.
    Lumped,
}

/// The scalar n×n mass matrix in compressed sparse row form (symmetric, so also CSC).
#[derive(Debug, Clone)]
pub struct MassMatrix {
    /// Which matrix the dynamics use; [`MassMatrix::mul`] follows it.
    pub kind: MassKind,
    /// Row start offsets into `col` and `val`, length vertex_count + 1.
    pub row_start: Vec<usize>,
    /// Column index of each stored entry, sorted within each row.
    pub col: Vec<usize>,
    /// Consistent-mass value of each stored entry [kg].
    pub val: Vec<f64>,
    /// Lumped mass of each vertex (row sums) [kg], length vertex_count.
    pub lumped: Vec<f64>,
}

impl MassMatrix {
    /// Assembles the matrix from tets (global vertex indices) and their masses [kg].
    pub fn assemble(vertex_count: usize, tet_vertices: &[[u32; 4]], tet_mass: &[f64], kind: MassKind) -> MassMatrix {
        // Pattern: each row lists the vertices sharing a tet with it.
        let mut triplets: Vec<(u32, u32, f64)> = Vec::with_capacity(tet_vertices.len() * 16);
        let mut lumped = vec![0.0; vertex_count];
        for (t, &m) in tet_vertices.iter().zip(tet_mass) {
            for (i, &a) in t.iter().enumerate() {
                lumped[a as usize] += m / 4.0;
                for (j, &b) in t.iter().enumerate() {
                    let value = if i == j { m / 10.0 } else { m / 20.0 };
                    triplets.push((a, b, value));
                }
            }
        }
        triplets.sort_unstable_by_key(|&(r, c, _)| (r, c));
        let mut row_start = vec![0usize; vertex_count + 1];
        let mut col = Vec::with_capacity(triplets.len() / 3);
        let mut val: Vec<f64> = Vec::with_capacity(triplets.len() / 3);
        let mut last: Option<(u32, u32)> = None;
        for (r, c, v) in triplets {
            if last == Some((r, c)) {
                *val.last_mut().expect("an entry was pushed for this key") += v;
            } else {
                col.push(c as usize);
                val.push(v);
                row_start[r as usize + 1] += 1;
                last = Some((r, c));
            }
        }
        for i in 0..vertex_count {
            row_start[i + 1] += row_start[i];
        }
        MassMatrix { kind, row_start, col, val, lumped }
    }

    /// Number of rows (vertices).
    pub fn vertex_count(&self) -> usize {
        self.lumped.len()
    }

    /// `out = M v` with the matrix of [`MassMatrix::kind`]; v, out shape (vertex_count, 3).
    pub fn mul(&self, v: &[Vec3], out: &mut [Vec3]) {
        match self.kind {
            MassKind::Lumped => {
                for ((o, vi), m) in out.iter_mut().zip(v).zip(&self.lumped) {
                    *o = vi * *m;
                }
            }
            MassKind::Consistent => {
                for (i, o) in out.iter_mut().enumerate() {
                    let range = self.row_start[i]..self.row_start[i + 1];
                    *o = self.col[range.clone()].iter().zip(&self.val[range]).map(|(&j, &m)| v[j] * m).sum();
                }
            }
        }
    }

    /// Kinetic energy ½vᵀMv [J].
    pub fn kinetic_energy(&self, v: &[Vec3]) -> f64 {
        match self.kind {
            MassKind::Lumped => 0.5 * v.iter().zip(&self.lumped).map(|(vi, m)| m * vi.norm_squared()).sum::<f64>(),
            MassKind::Consistent => {
                let mut e = 0.0;
                for (i, vi) in v.iter().enumerate() {
                    let range = self.row_start[i]..self.row_start[i + 1];
                    let mv: Vec3 = self.col[range.clone()].iter().zip(&self.val[range]).map(|(&j, &m)| v[j] * m).sum();
                    e += vi.dot(&mv);
                }
                0.5 * e
            }
        }
    }

    /// Total mass [kg].
    pub fn total(&self) -> f64 {
        self.lumped.iter().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_tet_kinetic_energy_formula() {
        // One tet of mass 2 kg: compare ½vᵀMv with (m/20)(Σ|vi|² + Σ_{i<j} vi·vj).
        let m = MassMatrix::assemble(4, &[[0, 1, 2, 3]], &[2.0], MassKind::Consistent);
        let v = [Vec3::new(1.0, 0.5, -2.0), Vec3::new(0.3, 0.0, 1.0), Vec3::new(-1.0, 2.0, 0.0), Vec3::new(0.0, 0.7, 0.2)];
        let mut formula = v.iter().map(|x| x.norm_squared()).sum::<f64>();
        for i in 0..4 {
            for j in 0..i {
                formula += v[i].dot(&v[j]);
            }
        }
        formula *= 2.0 / 20.0;
        assert!((m.kinetic_energy(&v) - formula).abs() < 1e-14);
        assert!((m.val.iter().sum::<f64>() - 2.0).abs() < 1e-14);
    }
}
