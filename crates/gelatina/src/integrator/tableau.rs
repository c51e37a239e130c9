//! Butcher tableaus of the embedded pairs.

/// An explicit embedded Runge–Kutta pair.
#[derive(Debug)]
pub struct ButcherTableau {
    /// Name of the method.
    pub name: &'static str,
    /// Stage times c_i.
    pub c: &'static [f64],
    /// Lower-triangular stage coefficients a_ij (row i has i entries).
    pub a: &'static [&'static [f64]],
    /// Weights of the propagated solution.
    pub b: &'static [f64],
    /// Weights of the error estimate: propagated minus embedded solution.
    pub e: &'static [f64],
    /// Order of the propagated solution.
    pub order: u32,
    /// Lower of the two orders: the step controller uses exponent 1/(error_order + 1).
    pub error_order: u32,
    /// First-same-as-last: the last stage is evaluated at the new solution.
    pub fsal: bool,
}

impl ButcherTableau {
    /// Number of stages.
    pub fn stages(&self) -> usize {
        self.c.len()
    }
}

const RKF45_B4: [f64; 6] = [25.0 / 216.0, 0.0, 1408.0 / 2565.0, 2197.0 / 4104.0, -1.0 / 5.0, 0.0];
const RKF45_B5: [f64; 6] = [16.0 / 135.0, 0.0, 6656.0 / 12825.0, 28561.0 / 56430.0, -9.0 / 50.0, 2.0 / 55.0];

/// Runge–Kutta–Fehlberg 4(5), coefficients as in Burden & Faires; the 4th-order solution is
/// propagated and the 5th-order one estimates its error, as in the paper's reference.
pub static RKF45: ButcherTableau = ButcherTableau {
    name: "rkf45",
    c: &[0.0, 1.0 / 4.0, 3.0 / 8.0, 12.0 / 13.0, 1.0, 1.0 / 2.0],
    a: &[
        &[],
        &[1.0 / 4.0],
        &[3.0 / 32.0, 9.0 / 32.0],
        &[1932.0 / 2197.0, -7200.0 / 2197.0, 7296.0 / 2197.0],
        &[439.0 / 216.0, -8.0, 3680.0 / 513.0, -845.0 / 4104.0],
        &[-8.0 / 27.0, 2.0, -3544.0 / 2565.0, 1859.0 / 4104.0, -11.0 / 40.0],
    ],
    b: &RKF45_B4,
    e: &[
        RKF45_B4[0] - RKF45_B5[0],
        RKF45_B4[1] - RKF45_B5[1],
        RKF45_B4[2] - RKF45_B5[2],
        RKF45_B4[3] - RKF45_B5[3],
        RKF45_B4[4] - RKF45_B5[4],
        RKF45_B4[5] - RKF45_B5[5],
    ],
    order: 4,
    error_order: 4,
    fsal: false,
};

const DOPRI5_B5: [f64; 7] = [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0];
const DOPRI5_B4: [f64; 7] = [5179.0 / 57600.0, 0.0, 7571.0 / 16695.0, 393.0 / 640.0, -92097.0 / 339200.0, 187.0 / 2100.0, 1.0 / 40.0];

/// Dormand–Prince 5(4) (Hairer, Nørsett & Wanner), the method of ode45 and SciPy's RK45.
pub static DOPRI5: ButcherTableau = ButcherTableau {
    name: "dopri5",
    c: &[0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0],
    a: &[
        &[],
        &[1.0 / 5.0],
        &[3.0 / 40.0, 9.0 / 40.0],
        &[44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
        &[19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0],
        &[9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0],
        &[35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
    ],
    b: &DOPRI5_B5,
    e: &[
        DOPRI5_B5[0] - DOPRI5_B4[0],
        DOPRI5_B5[1] - DOPRI5_B4[1],
        DOPRI5_B5[2] - DOPRI5_B4[2],
        DOPRI5_B5[3] - DOPRI5_B4[3],
        DOPRI5_B5[4] - DOPRI5_B4[4],
        DOPRI5_B5[5] - DOPRI5_B4[5],
        DOPRI5_B5[6] - DOPRI5_B4[6],
    ],
    order: 5,
    error_order: 4,
    fsal: true,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn consistency_conditions() {
        for t in [&RKF45, &DOPRI5] {
            assert!((t.b.iter().sum::<f64>() - 1.0).abs() < 1e-14, "{}", t.name);
            assert!(t.e.iter().sum::<f64>().abs() < 1e-14, "{}", t.name);
            for (i, row) in t.a.iter().enumerate() {
                assert!((row.iter().sum::<f64>() - t.c[i]).abs() < 1e-14, "{} row {i}", t.name);
            }
            // Σ b_i c_i = 1/2, Σ b_i c_i² = 1/3, Σ b_i c_i³ = 1/4 (needed for order ≥ 4).
            for (p, want) in [(1, 0.5), (2, 1.0 / 3.0), (3, 0.25)] {
                let got: f64 = t.b.iter().zip(t.c).map(|(b, c)| b * c.powi(p)).sum();
                assert!((got - want).abs() < 1e-14, "{} p {p}", t.name);
            }
        }
    }
}
