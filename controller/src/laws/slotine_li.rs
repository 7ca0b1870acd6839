use bus::scenario::{LawName, ModelParameters, SlotineLiParameters};
use bus::wire::DiagnosticsV1;
use nalgebra::{Matrix2x5, SVector, Vector2};
use plant::WheelModel;

use super::{ControlLaw, LawInput, sliding_mode::sliding_surface};

/// The parameters the Slotine-Li law adapts, `p = [Θ, m, m g, k, k r0]`.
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

/// Adaptive Slotine-Li controller:
/// `v = q_nom' - Λ e`, `Q = Y(q, q', v, v') p^ - K_D S`, `p^' = -Γ⁻¹ Yᵀ S`.
///
/// The adaptation law is integrated with explicit Euler over the tick. The exact model is kept
/// only for the Lyapunov function diagnostic `V = ½ Sᵀ H S + ½ p~ᵀ Γ p~`; the control never uses it.
#[derive(Debug, Clone)]
pub struct SlotineLi {
    parameter_estimate: Parameters,
    exact: WheelModel,
    exact_parameters: Parameters,
    parameters: SlotineLiParameters,
    period: f64,
}

impl SlotineLi {
    pub fn new(
        rough: &ModelParameters,
        exact: WheelModel,
        parameters: SlotineLiParameters,
        period: f64,
    ) -> Self {
        Self {
            parameter_estimate: parameter_vector(rough),
            exact_parameters: parameter_vector(&exact.parameters),
            exact,
            parameters,
            period,
        }
    }

    pub fn parameter_estimate(&self) -> &Parameters {
        &self.parameter_estimate
    }
}

impl ControlLaw for SlotineLi {
    fn name(&self) -> LawName {
        LawName::SlotineLi
    }

    fn control(&mut self, input: &LawInput, diagnostics: &mut DiagnosticsV1) -> Vector2<f64> {
        let SlotineLiParameters { kd, gamma } = self.parameters;
        let s = sliding_surface(input);
        let v = input.qd_nominal - input.lambda * input.error;
        let vd = input.qdd_nominal - input.lambda * input.error_rate;
        let y = regressor(&input.q, &input.qd, &v, &vd);
        let force = y * self.parameter_estimate - kd * s;

        let mismatch = self.parameter_estimate - self.exact_parameters;
        let h = self.exact.inertia_matrix(&input.q);
        diagnostics.sliding_surface = s.into();
        diagnostics.parameter_estimate = self.parameter_estimate.into();
        diagnostics.lyapunov =
            0.5 * (s.transpose() * h * s)[0] + 0.5 * gamma * mismatch.norm_squared();

        self.parameter_estimate -= self.period / gamma * (y.transpose() * s);
        force
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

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
