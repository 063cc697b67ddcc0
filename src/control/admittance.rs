//! Eq. 8, the admittance model M_d ẍ + B_d ẋ + K_d x = T_e for the angle correction
//! x = P_d − P₀, integrated exactly for a torque held constant over each control step.

use nalgebra::{Matrix2, Matrix3, Vector2};

/// The exact zero-order-hold discretisation of Eq. 8 for a fixed step `dt`:
/// [x, ẋ]ₖ₊₁ = Φ [x, ẋ]ₖ + Γ T_e. Unconditionally stable for positive M_d, B_d, K_d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdmittanceModel {
    phi: Matrix2<f64>,
    gamma: Vector2<f64>,
}

impl AdmittanceModel {
    /// Eq. 8's M_d·ë + B_d·ė + K_d·e = T_e, discretized exactly (zero-order hold) at step `dt`.
    pub fn new(inertia: f64, damping: f64, stiffness: f64, dt: f64) -> Self {
        // exp of the augmented matrix [[A, B], [0, 0]]·dt gives Φ and Γ together.
        let a = Matrix3::new(
            0.0,
            1.0,
            0.0, //
            -stiffness / inertia,
            -damping / inertia,
            1.0 / inertia, //
            0.0,
            0.0,
            0.0,
        ) * dt;
        let e = a.exp();
        Self {
            phi: Matrix2::new(e[(0, 0)], e[(0, 1)], e[(1, 0)], e[(1, 1)]),
            gamma: Vector2::new(e[(0, 2)], e[(1, 2)]),
        }
    }

    /// One step of one joint's state (x, ẋ) under external torque `t_e`.
    pub fn step(&self, state: Vector2<f64>, t_e: f64) -> Vector2<f64> {
        self.phi * state + self.gamma * t_e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Closed-form step response of M ẍ + B ẋ + K x = T from rest, overdamped case.
    fn overdamped(m: f64, b: f64, k: f64, torque: f64, t: f64) -> f64 {
        let disc = (b * b - 4.0 * m * k).sqrt();
        let r1 = (-b + disc) / (2.0 * m);
        let r2 = (-b - disc) / (2.0 * m);
        let xs = torque / k;
        xs * (1.0 + (r2 * (r1 * t).exp() - r1 * (r2 * t).exp()) / (r1 - r2))
    }

    #[test]
    fn step_response_matches_closed_form_table3() {
        // Table 3: M_d = 0.4, B_d = 20, K_d = 4; a 1 N·m step, 10 ms steps.
        let m = AdmittanceModel::new(0.4, 20.0, 4.0, 0.01);
        let mut s = Vector2::zeros();
        for k in 1..=6000 {
            s = m.step(s, 1.0);
            let t = k as f64 * 0.01;
            let exact = overdamped(0.4, 20.0, 4.0, 1.0, t);
            assert!((s[0] - exact).abs() < 1e-9, "t = {t}: {} vs {exact}", s[0]);
        }
        // Settles at T/K_d = 0.25 rad.
        assert!((s[0] - 0.25).abs() < 1e-3);
    }

    #[test]
    fn underdamped_step_response_and_large_steps_stay_stable() {
        // M = 1, B = 0.4, K = 4: ω_d = √(4 − 0.04) , σ = 0.2.
        let m = AdmittanceModel::new(1.0, 0.4, 4.0, 0.05);
        let mut s = Vector2::zeros();
        let wd = (4.0f64 - 0.04).sqrt();
        for k in 1..=200 {
            s = m.step(s, 2.0);
            let t = k as f64 * 0.05;
            let exact =
                0.5 * (1.0 - (-0.2 * t).exp() * ((wd * t).cos() + 0.2 / wd * (wd * t).sin()));
            assert!((s[0] - exact).abs() < 1e-9);
        }
        // A step far longer than the time constants (explicit Euler would blow up).
        let big = AdmittanceModel::new(0.4, 20.0, 4.0, 10.0);
        let mut s = Vector2::new(1.0, 0.0);
        for _ in 0..100 {
            s = big.step(s, 0.0);
        }
        assert!(s.norm() < 1e-6);
    }
}
