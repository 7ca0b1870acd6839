use model::{ModelParameters, Parameters, WheelModel, parameter_vector, regressor};
use nalgebra::Vector2;
use scenario::{Scenario, SlotineLiParameters};

use super::{
    ControlLaw, Field, FieldKind, LawInput, LawOutput, LawSpec, Plot, sliding_mode::SURFACE,
    sliding_surface,
};

pub const SPEC: LawSpec = LawSpec {
    name: scenario::LawName::SlotineLi,
    build: |s| {
        Box::new(SlotineLi::new(
            &s.controller.model,
            WheelModel::new(s.plant.parameters),
            s.controller.slotine_li,
            s.period,
        ))
    },
    diagnostics: &[
        Field {
            plot: Plot::NONE,
            ..SURFACE
        },
        Field {
            name: "parameter_estimate",
            kind: FieldKind::Vector(5),
            description: "Parameter estimate p^ = [Θ, m, m g, k, k r0] [kg m², kg, N, N/m, N].",
            components: &["Θ [kg m²]", "m [kg]", "m g [N]", "k [N/m]", "k r0 [N]"],
            plot: Plot {
                reference: Some(exact_parameters),
                ..Plot::SERIES
            },
        },
        Field {
            name: "lyapunov",
            kind: FieldKind::Scalar,
            description: "Lyapunov function V = ½ Sᵀ H S + ½ p~ᵀ Γ p~ with the exact model [J].",
            components: &[],
            plot: Plot::SERIES,
        },
    ],
};

/// The values the estimate seeks: the exact plant's.
fn exact_parameters(s: &Scenario) -> Vec<f64> {
    parameter_vector(&s.plant.parameters)
        .iter()
        .copied()
        .collect()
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
    fn control(&mut self, input: &LawInput, out: &mut LawOutput) -> Vector2<f64> {
        let SlotineLiParameters { kd, gamma } = self.parameters;
        let s = sliding_surface(input);
        let v = input.qd_nominal - input.lambda * input.error;
        let vd = input.qdd_nominal - input.lambda * input.error_rate;
        let y = regressor(&input.q, &input.qd, &v, &vd);
        let force = y * self.parameter_estimate - kd * s;

        let mismatch = self.parameter_estimate - self.exact_parameters;
        let h = self.exact.inertia_matrix(&input.q);
        let lyapunov = 0.5 * (s.transpose() * h * s)[0] + 0.5 * gamma * mismatch.norm_squared();
        out.push(s.as_slice());
        out.push(self.parameter_estimate.as_slice());
        out.push(&[lyapunov]);

        self.parameter_estimate -= self.period / gamma * (y.transpose() * s);
        force
    }
}
