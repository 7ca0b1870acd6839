//! Euler-Lagrange model of the wheel + spring-mass (control.md):
//!
//! ```text
//! H(q)    = diag(Θ + m q2², m)
//! C(q,q') = [[ m q2 q2',  m q2 q1'],
//!            [-m q2 q1',  0       ]]
//! g(q)    = [m g q2 cos q1, m g sin q1 + k (q2 - r0)]
//! ```
//!
//! The paper's eq. (15) prints `+m q2 q1'` in `C[2,1]`; the minus sign is the physical one
//! (the centrifugal force pushes the mass outwards) and the one that makes `H' - 2C`
//! skew-symmetric. The same equations with the rough parameters are the controllers' model.

use nalgebra::{Matrix2, Matrix2x5, SVector, Vector2};
use serde::{Deserialize, Serialize};

/// Mechanical parameters of the wheel + spring-mass system.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ModelParameters {
    /// Moment of inertia of the wheel Θ [kg m²].
    pub inertia: f64,
    /// Mass on the spoke m [kg].
    pub mass: f64,
    /// Spring stiffness k [N/m].
    pub spring_stiffness: f64,
    /// Spring rest length r0 [m].
    pub spring_rest_length: f64,
    /// Gravitational acceleration g [m/s²].
    pub gravity: f64,
}

impl ModelParameters {
    /// The exact plant of the paper.
    pub const EXACT: Self = Self {
        inertia: 50.0,
        mass: 5.0,
        spring_stiffness: 50.0,
        spring_rest_length: 1.0,
        gravity: 9.81,
    };
    /// The controllers' rough model of the paper.
    pub const ROUGH: Self = Self {
        inertia: 5.0,
        mass: 0.5,
        spring_stiffness: 5.0,
        spring_rest_length: 0.8,
        gravity: 1.0,
    };
}

/// The model's parameters in linear form, `p = [Θ, m, m g, k, k r0]` (the order of [`regressor`]).
pub type Parameters = SVector<f64, 5>;

/// The parameter vector of a model, in the order of the regressor.
pub fn parameter_vector(p: &ModelParameters) -> Parameters {
    Parameters::from([
        p.inertia,
        p.mass,
        p.mass * p.gravity,
        p.spring_stiffness,
        p.spring_stiffness * p.spring_rest_length,
    ])
}

/// The regressor `Y(q, q', v, v')` with `Y p = H v' + C v + g` (eq. 16, with the sign of
/// `q2 q1' v1` in `Y[2,2]` corrected as in control.md).
pub fn regressor(
    q: &Vector2<f64>,
    qd: &Vector2<f64>,
    v: &Vector2<f64>,
    vd: &Vector2<f64>,
) -> Matrix2x5<f64> {
    let (q1, q2) = (q[0], q[1]);
    Matrix2x5::new(
        vd[0],
        q2 * q2 * vd[0] + q2 * qd[1] * v[0] + q2 * qd[0] * v[1],
        q2 * libm::cos(q1),
        0.0,
        0.0,
        0.0,
        vd[1] - q2 * qd[0] * v[0],
        libm::sin(q1),
        q2,
        -1.0,
    )
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelModel {
    pub parameters: ModelParameters,
}

impl WheelModel {
    pub fn new(parameters: ModelParameters) -> Self {
        Self { parameters }
    }

    /// Inertia matrix `H(q)` (eq. 15).
    pub fn inertia_matrix(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        let p = &self.parameters;
        Matrix2::new(p.inertia + p.mass * q[1] * q[1], 0.0, 0.0, p.mass)
    }

    /// Time derivative of `H` along the motion.
    pub fn inertia_rate(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Matrix2<f64> {
        Matrix2::new(2.0 * self.parameters.mass * q[1] * qd[1], 0.0, 0.0, 0.0)
    }

    /// Coriolis and centrifugal matrix `C(q, q')` (eq. 15, sign corrected).
    pub fn coriolis_matrix(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Matrix2<f64> {
        let m = self.parameters.mass;
        Matrix2::new(m * q[1] * qd[1], m * q[1] * qd[0], -m * q[1] * qd[0], 0.0)
    }

    /// Gravity and spring forces `g(q)`.
    pub fn gravity_vector(&self, q: &Vector2<f64>) -> Vector2<f64> {
        let p = &self.parameters;
        Vector2::new(
            p.mass * p.gravity * q[1] * libm::cos(q[0]),
            p.mass * p.gravity * libm::sin(q[0])
                + p.spring_stiffness * (q[1] - p.spring_rest_length),
        )
    }

    /// Inverse dynamics `Q = H(q) a + C(q, q') q' + g(q)`.
    pub fn inverse_dynamics(
        &self,
        q: &Vector2<f64>,
        qd: &Vector2<f64>,
        a: &Vector2<f64>,
    ) -> Vector2<f64> {
        self.inertia_matrix(q) * a + self.coriolis_matrix(q, qd) * qd + self.gravity_vector(q)
    }

    /// Forward dynamics: acceleration under the total generalised force `force`.
    /// `H` is diagonal and positive, so the inverse is exact elementwise division.
    pub fn acceleration(
        &self,
        q: &Vector2<f64>,
        qd: &Vector2<f64>,
        force: &Vector2<f64>,
    ) -> Vector2<f64> {
        let rhs = force - self.coriolis_matrix(q, qd) * qd - self.gravity_vector(q);
        let h = self.inertia_matrix(q);
        Vector2::new(rhs[0] / h[(0, 0)], rhs[1] / h[(1, 1)])
    }

    /// Kinetic and potential energy [J].
    pub fn energy_parts(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> (f64, f64) {
        let p = &self.parameters;
        let kinetic = 0.5 * p.inertia * qd[0] * qd[0]
            + 0.5 * p.mass * (qd[1] * qd[1] + q[1] * q[1] * qd[0] * qd[0]);
        let stretch = q[1] - p.spring_rest_length;
        let potential = p.mass * p.gravity * q[1] * libm::sin(q[0])
            + 0.5 * p.spring_stiffness * stretch * stretch;
        (kinetic, potential)
    }

    pub fn energy(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> f64 {
        let (t, v) = self.energy_parts(q, qd);
        t + v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// `H' - 2C` is skew-symmetric along any motion: the property the Slotine-Li proof needs,
        /// and the check that the sign typo of eq. (15) is corrected.
        #[test]
        fn h_dot_minus_two_c_is_skew(q1 in -10.0..10.0f64, q2 in -3.0..3.0f64, v1 in -50.0..50.0f64, v2 in -50.0..50.0f64) {
            let m = WheelModel::new(ModelParameters::EXACT);
            let (q, qd) = (Vector2::new(q1, q2), Vector2::new(v1, v2));
            let n = m.inertia_rate(&q, &qd) - 2.0 * m.coriolis_matrix(&q, &qd);
            let sym = n + n.transpose();
            prop_assert!(sym.abs().max() <= 1e-12 * (1.0 + n.abs().max()), "N + Nᵀ = {sym}");
        }

        /// `inverse_dynamics` and `acceleration` are inverse to each other.
        #[test]
        fn forward_inverts_inverse(q1 in -5.0..5.0f64, q2 in 0.1..3.0f64, v1 in -5.0..5.0f64, v2 in -5.0..5.0f64, a1 in -100.0..100.0f64, a2 in -100.0..100.0f64) {
            let m = WheelModel::new(ModelParameters::EXACT);
            let (q, qd, a) = (Vector2::new(q1, q2), Vector2::new(v1, v2), Vector2::new(a1, a2));
            let back = m.acceleration(&q, &qd, &m.inverse_dynamics(&q, &qd, &a));
            prop_assert!((back - a).abs().max() < 1e-9 * (1.0 + a.abs().max()));
        }
    }

    /// `H'` is the time derivative of `H` along the motion (checked against a central
    /// difference), and `H' = C + Cᵀ`: the Coriolis matrix is consistent with the inertia's change.
    #[test]
    fn inertia_rate_matches_finite_difference_and_coriolis() {
        let m = WheelModel::new(ModelParameters::EXACT);
        let (q, qd, h) = (Vector2::new(0.4, 1.3), Vector2::new(0.7, -0.2), 1e-6);
        let fd = (m.inertia_matrix(&(q + h * qd)) - m.inertia_matrix(&(q - h * qd))) / (2.0 * h);
        let rate = m.inertia_rate(&q, &qd);
        assert!((fd - rate).abs().max() < 1e-6, "{fd} vs {rate}");
        let c = m.coriolis_matrix(&q, &qd);
        assert!(
            (rate - (c + c.transpose())).abs().max() < 1e-12,
            "{rate} vs C + Cᵀ"
        );
    }

    proptest! {
        /// The regressor reproduces the model: `Y(q,q',v,v') p = H v' + C v + g`.
        #[test]
        fn regressor_reproduces_the_model(
            q1 in -6.0..6.0f64, q2 in -3.0..3.0f64, w1 in -20.0..20.0f64, w2 in -20.0..20.0f64,
            v1 in -20.0..20.0f64, v2 in -20.0..20.0f64, a1 in -200.0..200.0f64, a2 in -200.0..200.0f64,
        ) {
            let m = WheelModel::new(ModelParameters::EXACT);
            let (q, qd, v, vd) = (Vector2::new(q1, q2), Vector2::new(w1, w2), Vector2::new(v1, v2), Vector2::new(a1, a2));
            let lhs = regressor(&q, &qd, &v, &vd) * parameter_vector(&ModelParameters::EXACT);
            let rhs = m.inertia_matrix(&q) * vd + m.coriolis_matrix(&q, &qd) * v + m.gravity_vector(&q);
            prop_assert!((lhs - rhs).abs().max() <= 1e-9 * (1.0 + rhs.abs().max()), "{lhs} vs {rhs}");
        }
    }
}
