//! The equations of motion as a first-order system `y' = f(t, y)`, and the layout of the state
//! vector `y = (x, v, e)`: positions and velocities of every vertex, then the audit integrals.

use std::sync::Arc;

use crate::dynamics::{acceleration, DynamicsWorkspace, StageFailure};
use crate::integrator::OdeSystem;
use crate::model::Model;
use crate::Vec3;

/// Audit integrals after x and v in y, in this order.
pub(super) const AUDIT_VISCOUS: usize = 0;
pub(super) const AUDIT_DRAG: usize = 1;
pub(super) const AUDIT_EXTERNAL: usize = 2;
pub(super) const AUDIT_PRESCRIBED: usize = 3;
pub(super) const AUDIT_CONSTRAINT: usize = 4;
pub(super) const AUDIT_CONTACT: usize = 5;
/// Energy the implicit methods' numerical damping took (zero rate in the explicit equations).
pub(super) const AUDIT_NUMERICAL: usize = 6;
/// Change of the energy stored in the implicit methods' contact barrier (zero rate in the
/// explicit equations).
pub(super) const AUDIT_BARRIER: usize = 7;
pub(super) const AUDIT_COMPONENTS: usize = 8;

/// Typed views of a state vector (or its derivative) of a model of `n` vertices:
/// `y = (x [m], v [m/s], e [J])`, x and v of shape (n, 3), e of length [`AUDIT_COMPONENTS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct StateVector {
    /// Number of vertices.
    pub n: usize,
}

impl StateVector {
    /// Length of y.
    pub fn dim(self) -> usize {
        6 * self.n + AUDIT_COMPONENTS
    }

    /// The components the error test covers: x and v (the audit integrals follow them).
    pub fn error_dim(self) -> usize {
        6 * self.n
    }

    /// Positions.
    pub fn x(self, y: &[f64]) -> &[Vec3] {
        bytemuck::cast_slice(&y[..3 * self.n])
    }

    /// Velocities (of a derivative: accelerations).
    pub fn v(self, y: &[f64]) -> &[Vec3] {
        bytemuck::cast_slice(&y[3 * self.n..6 * self.n])
    }

    /// Positions, and velocities to change.
    pub fn x_v_mut(self, y: &mut [f64]) -> (&[Vec3], &mut [Vec3]) {
        let (x, v) = y[..6 * self.n].split_at_mut(3 * self.n);
        (bytemuck::cast_slice(x), bytemuck::cast_slice_mut(v))
    }

    /// Positions and velocities to change.
    pub fn x_v_both_mut(self, y: &mut [f64]) -> (&mut [Vec3], &mut [Vec3]) {
        let (x, v) = y[..6 * self.n].split_at_mut(3 * self.n);
        (bytemuck::cast_slice_mut(x), bytemuck::cast_slice_mut(v))
    }

    /// The three blocks to change.
    pub fn blocks_mut(self, y: &mut [f64]) -> (&mut [Vec3], &mut [Vec3], &mut [f64]) {
        let (x, rest) = y.split_at_mut(3 * self.n);
        let (v, e) = rest.split_at_mut(3 * self.n);
        (bytemuck::cast_slice_mut(x), bytemuck::cast_slice_mut(v), e)
    }

    /// The audit integrals.
    pub fn audit(self, y: &[f64]) -> &[f64] {
        &y[6 * self.n..]
    }

    /// Index of audit integral `k` in y.
    pub fn audit_index(self, k: usize) -> usize {
        6 * self.n + k
    }

    /// y from positions and velocities (audit integrals zero).
    pub fn vector_of(self, x: &[Vec3], v: &[Vec3]) -> Vec<f64> {
        let mut y = vec![0.0; self.dim()];
        let (yx, yv, _) = self.blocks_mut(&mut y);
        yx.copy_from_slice(x);
        yv.copy_from_slice(v);
        y
    }
}

/// The equations of motion of a model as a first-order system.
pub(super) struct ElasticSystem {
    pub model: Arc<Model>,
    pub ws: DynamicsWorkspace,
    pub layout: StateVector,
    /// Start of the step being taken (paths take their left limit at a key that ends it).
    pub t_ref: f64,
}

impl OdeSystem for ElasticSystem {
    fn dim(&self) -> usize {
        self.layout.dim()
    }
    fn error_dim(&self) -> usize {
        self.layout.error_dim()
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> std::result::Result<(), StageFailure> {
        let layout = self.layout;
        let (x, v) = (layout.x(y), layout.v(y));
        let (dx, a, de) = layout.blocks_mut(dy);
        dx.copy_from_slice(v);
        let p = acceleration(&self.model, t, self.t_ref, x, v, &mut self.ws, a)?;
        self.model.for_each_prescribed(t, self.t_ref, |i, k| dx[i] = k.v);
        de[AUDIT_VISCOUS] = p.viscous_dissipation;
        de[AUDIT_DRAG] = -p.drag;
        de[AUDIT_EXTERNAL] = p.external;
        de[AUDIT_PRESCRIBED] = p.prescribed;
        de[AUDIT_CONSTRAINT] = p.constraint;
        de[AUDIT_CONTACT] = -p.contact;
        // The explicit equations have no numerical-damping or barrier line.
        de[AUDIT_NUMERICAL] = 0.0;
        de[AUDIT_BARRIER] = 0.0;
        Ok(())
    }
}

/// Puts the prescribed vertices of `y` on their paths at time t.
pub(super) fn place_prescribed(model: &Model, layout: StateVector, t: f64, t_ref: f64, y: &mut [f64]) {
    let (x, v) = layout.x_v_both_mut(y);
    model.for_each_prescribed(t, t_ref, |i, k| {
        x[i] = k.x;
        v[i] = k.v;
    });
}
