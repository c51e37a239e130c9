//! Numbers and 3×3 matrices in SIMD lanes: one lane per tet, so the per-tet formulas of the
//! force loop run on 1, 4 or 8 tets at once, written once.
//!
//! [`Lanes`] wraps a register of `S::f64s` ([`pulp::Simd`]: AVX-512 holds 8 lanes, AVX2 4, the
//! portable fallback 1) with the arithmetic operators; [`LaneMat3`] is a 3×3 matrix of them.
//! Every operation is one correctly rounded IEEE operation per lane, the same on every
//! instruction set, so the kernel's results do not depend on the machine it runs on. (No fused
//! multiply-add: pulp's portable path would fuse too, in software, but on AVX2 the kernel ran
//! 20 % slower with it — its longer latency lengthens each tet's chain of dependent results.)
//!
//! Everything here is `#[inline(always)]` and takes no closures: it must be compiled inside the
//! function that [`pulp::Arch::dispatch`] enables the instruction set for, and a closure is a
//! function of its own, compiled without it (its lane operations then become calls, measured
//! twelve times slower).

use std::ops::{Add, Div, Mul, Neg, Sub};

use pulp::Simd;

/// The most lanes any instruction set gives (AVX-512: 8 doubles per register).
pub const MAX_LANES: usize = 8;

/// One `f64` per lane.
#[derive(Debug, Clone, Copy)]
pub struct Lanes<S: Simd> {
    simd: S,
    value: S::f64s,
}

impl<S: Simd> Lanes<S> {
    /// Number of lanes.
    pub const COUNT: usize = S::F64_LANES;

    /// `x` in every lane.
    #[inline(always)]
    pub fn splat(simd: S, x: f64) -> Self {
        Lanes { simd, value: simd.splat_f64s(x) }
    }

    /// Lane `l` from `values[l]`; `values` holds at least [`Self::COUNT`] numbers.
    #[inline(always)]
    pub fn load(simd: S, values: &[f64]) -> Self {
        let value = bytemuck::pod_read_unaligned(bytemuck::cast_slice(&values[..Self::COUNT]));
        Lanes { simd, value }
    }

    /// The lanes, in order, into the first [`Self::COUNT`] entries of an array.
    #[inline(always)]
    pub fn to_array(self) -> [f64; MAX_LANES] {
        let mut out = [0.0; MAX_LANES];
        let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut out[..Self::COUNT]);
        bytes.copy_from_slice(bytemuck::bytes_of(&self.value));
        out
    }

    /// `f` applied to each lane (for functions with no SIMD form, such as `ln`).
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut a = self.to_array();
        a[..Self::COUNT].iter_mut().for_each(|x| *x = f(*x));
        Self::load(self.simd, &a)
    }

    /// The square root in each lane (NaN where negative).
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        Lanes { simd: self.simd, value: self.simd.sqrt_f64s(self.value) }
    }

    /// `|self|` in each lane.
    #[inline(always)]
    pub fn abs(self) -> Self {
        Lanes { simd: self.simd, value: self.simd.abs_f64s(self.value) }
    }

    /// The larger of `self` and `other` in each lane.
    #[inline(always)]
    pub fn max(self, other: Self) -> Self {
        Lanes { simd: self.simd, value: self.simd.max_f64s(self.value, other.value) }
    }

    /// `then` in the lanes where `self < bound`, `otherwise` in the others (a NaN compares
    /// false).
    #[inline(always)]
    pub fn if_less(self, bound: Self, then: Self, otherwise: Self) -> Self {
        let mask = self.simd.less_than_f64s(self.value, bound.value);
        Lanes { simd: self.simd, value: self.simd.select_f64s(mask, then.value, otherwise.value) }
    }

    /// The instruction set these lanes live in.
    #[inline(always)]
    pub fn simd(self) -> S {
        self.simd
    }
}

macro_rules! lane_binop {
    ($trait:ident, $method:ident, $op:ident) => {
        impl<S: Simd> $trait for Lanes<S> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, rhs: Self) -> Self {
                Lanes { simd: self.simd, value: self.simd.$op(self.value, rhs.value) }
            }
        }
        impl<S: Simd> $trait<f64> for Lanes<S> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, rhs: f64) -> Self {
                Lanes { simd: self.simd, value: self.simd.$op(self.value, self.simd.splat_f64s(rhs)) }
            }
        }
    };
}
lane_binop!(Add, add, add_f64s);
lane_binop!(Sub, sub, sub_f64s);
lane_binop!(Mul, mul, mul_f64s);
lane_binop!(Div, div, div_f64s);

impl<S: Simd> Neg for Lanes<S> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Lanes { simd: self.simd, value: self.simd.neg_f64s(self.value) }
    }
}

/// A 3-vector of lanes.
pub type LaneVec3<S> = [Lanes<S>; 3];

/// A 9×9 matrix of lanes over flattened 3×3 matrices (`material::Mat9`'s layout): `a[r][c]` is
/// entry (r, c).
pub type LaneMat9<S> = [[Lanes<S>; 9]; 9];

/// A 3×3 matrix of lanes, by columns: `self.0[j][i]` is entry (i, j).
#[derive(Debug, Clone, Copy)]
pub struct LaneMat3<S: Simd>(pub [LaneVec3<S>; 3]);

#[inline(always)]
fn sub3<S: Simd>(a: LaneVec3<S>, b: LaneVec3<S>) -> LaneVec3<S> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
fn cross<S: Simd>(a: LaneVec3<S>, b: LaneVec3<S>) -> LaneVec3<S> {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[inline(always)]
fn dot3<S: Simd>(a: LaneVec3<S>, b: LaneVec3<S>) -> Lanes<S> {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl<S: Simd> LaneMat3<S> {
    /// The matrix of zeros.
    #[inline(always)]
    pub fn zeros(simd: S) -> Self {
        let z = Lanes::splat(simd, 0.0);
        LaneMat3([[z; 3]; 3])
    }

    /// `[p1 − p0 | p2 − p0 | p3 − p0]`: the edge matrix of a tet's corner values.
    #[inline(always)]
    pub fn edges(p: &[LaneVec3<S>; 4]) -> Self {
        LaneMat3([sub3(p[1], p[0]), sub3(p[2], p[0]), sub3(p[3], p[0])])
    }

    /// Entry (i, j).
    #[inline(always)]
    pub fn at(&self, i: usize, j: usize) -> Lanes<S> {
        self.0[j][i]
    }

    #[inline(always)]
    fn simd(&self) -> S {
        self.0[0][0].simd()
    }

    /// `self · other`.
    #[inline(always)]
    pub fn mul(&self, other: &Self) -> Self {
        let mut m = Self::zeros(self.simd());
        for j in 0..3 {
            for i in 0..3 {
                m.0[j][i] = dot3([self.at(i, 0), self.at(i, 1), self.at(i, 2)], other.0[j]);
            }
        }
        m
    }

    /// `self · otherᵀ`.
    #[inline(always)]
    pub fn mul_tr(&self, other: &Self) -> Self {
        let mut m = Self::zeros(self.simd());
        for j in 0..3 {
            for i in 0..3 {
                m.0[j][i] = dot3([self.at(i, 0), self.at(i, 1), self.at(i, 2)], [other.at(j, 0), other.at(j, 1), other.at(j, 2)]);
            }
        }
        m
    }

    /// `self · otherᵀ` where it is known to be symmetric: six entries computed, three mirrored.
    #[inline(always)]
    pub fn mul_tr_symmetric(&self, other: &Self) -> Self {
        let mut m = Self::zeros(self.simd());
        for j in 0..3 {
            for i in 0..=j {
                m.0[j][i] = dot3([self.at(i, 0), self.at(i, 1), self.at(i, 2)], [other.at(j, 0), other.at(j, 1), other.at(j, 2)]);
                m.0[i][j] = m.0[j][i];
            }
        }
        m
    }

    /// `selfᵀ`.
    #[inline(always)]
    pub fn transpose(&self) -> Self {
        let mut m = *self;
        for j in 0..3 {
            for i in 0..3 {
                m.0[j][i] = self.0[i][j];
            }
        }
        m
    }

    /// Each entry times `s`.
    #[inline(always)]
    pub fn scale(&self, s: Lanes<S>) -> Self {
        let mut m = *self;
        for j in 0..3 {
            for i in 0..3 {
                m.0[j][i] = self.0[j][i] * s;
            }
        }
        m
    }

    /// `self + other`.
    #[inline(always)]
    pub fn add(&self, other: &Self) -> Self {
        let mut m = *self;
        for j in 0..3 {
            for i in 0..3 {
                m.0[j][i] = self.0[j][i] + other.0[j][i];
            }
        }
        m
    }

    /// `s I`.
    #[inline(always)]
    pub fn identity_times(s: Lanes<S>) -> Self {
        Self::zeros(s.simd()).add_diagonal(s)
    }

    /// `self + s I`.
    #[inline(always)]
    pub fn add_diagonal(&self, s: Lanes<S>) -> Self {
        let mut m = *self;
        for k in 0..3 {
            m.0[k][k] = self.0[k][k] + s;
        }
        m
    }

    /// The trace.
    #[inline(always)]
    pub fn trace(&self) -> Lanes<S> {
        self.0[0][0] + self.0[1][1] + self.0[2][2]
    }

    /// `self : other`, the sum of the products of entries.
    #[inline(always)]
    pub fn dot(&self, other: &Self) -> Lanes<S> {
        dot3(self.0[0], other.0[0]) + dot3(self.0[1], other.0[1]) + dot3(self.0[2], other.0[2])
    }

    /// The cofactor matrix by columns, `det · self⁻ᵀ` (as [`crate::material::cofactor`]).
    #[inline(always)]
    pub fn cofactor(&self) -> Self {
        let [c0, c1, c2] = self.0;
        LaneMat3([cross(c1, c2), cross(c2, c0), cross(c0, c1)])
    }

    /// The determinant given the cofactor matrix: column 0 of each, dotted.
    #[inline(always)]
    pub fn det_with_cofactor(&self, cof: &Self) -> Lanes<S> {
        dot3(self.0[0], cof.0[0])
    }
}

/// A first Piola–Kirchhoff stress in the spatial form `P = (K + k I) C + σ cof C`, which every
/// isotropic model has (K a function of b = C Cᵀ). The force loop needs `P Bᵀ V0`, and in this
/// form that is `V0 (K + k I) Ds W + σ cof(Ds) / 6` (with `W = B Bᵀ`, `cof C Bᵀ = det B cof Ds`,
/// `V0 det B = 1/6`): C itself is never formed.
#[derive(Debug, Clone, Copy)]
pub struct SpatialStress<S: Simd> {
    /// K [Pa], where the model has one beyond a multiple of the identity.
    pub k: Option<LaneMat3<S>>,
    /// k [Pa].
    pub k_iso: Lanes<S>,
    /// σ [Pa].
    pub sigma: Lanes<S>,
}

/// The differential of a stress in the form every isotropic model here has:
///
/// `dP = dC Q + p (C : dC) C + q (cof C : dC) cof C + r d cof(dC) + m (C dCᵀ C + b dC)`,
///
/// with Q symmetric and b = C Cᵀ. Each coefficient the model does not have is `None`, so its
/// terms are not computed. `crate::force::stiffness_lanes` builds ∂P/∂C from it.
#[derive(Debug, Clone, Copy)]
pub struct StressDifferential<S: Simd> {
    /// Q [Pa], symmetric: the term `dC Q`.
    pub right: LaneMat3<S>,
    /// p [Pa]: the term along C.
    pub along_c: Option<Lanes<S>>,
    /// q [Pa]: the term along the cofactor (the volume's second derivative).
    pub along_cofactor: Option<Lanes<S>>,
    /// r [Pa]: the cofactor's own differential, times the volume term's first derivative.
    pub cofactor_rate: Option<Lanes<S>>,
    /// m [Pa]: the terms of `C dG` with `dG = dCᵀ C + Cᵀ dC`.
    pub mixed: Option<Lanes<S>>,
}

/// A hyperelastic model with a lane form: the same functions as
/// [`crate::material::Hyperelastic`]'s, on one tet per lane, of the left Cauchy–Green tensor
/// `b = C Cᵀ` (which has G = CᵀC's invariants) and `det = det C`.
pub trait LaneHyperelastic {
    /// ψ [J/m³] in each lane (∞ where the scalar form gives ∞).
    fn energy_lanes<S: Simd>(&self, b: &LaneMat3<S>, det: Lanes<S>) -> Lanes<S>;
    /// P [Pa] in each lane, in the spatial form.
    fn stress_lanes<S: Simd>(&self, b: &LaneMat3<S>, det: Lanes<S>) -> SpatialStress<S>;
    /// dP at C (with its cofactor `cof` and `det = det C`): the differential
    /// [`crate::material::Hyperelastic::stress_derivative`] applies to the nine unit directions.
    fn stress_differential_lanes<S: Simd>(&self, c: &LaneMat3<S>, cof: &LaneMat3<S>, det: Lanes<S>) -> StressDifferential<S>;
}
