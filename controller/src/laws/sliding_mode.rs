use model::WheelModel;
use nalgebra::Vector2;
use scenario::{Scenario, SlidingModeParameters};

use super::{ControlLaw, Field, FieldKind, LawInput, LawOutput, LawSpec, Plot};

pub const SPEC: LawSpec = LawSpec {
    name: scenario::LawName::SlidingMode,
    build: |s| {
        Box::new(SlidingMode::new(
            WheelModel::new(s.controller.model),
            s.controller.sliding_mode,
        ))
    },
    diagnostics: &[SURFACE],
};

/// The sliding surface, drawn as in the paper's Figs. 3-4: over time, `S1` against `S2`, and
/// each axis in its phase space against the prescribed relaxation.
pub(super) const SURFACE: Field = Field {
    name: "sliding_surface",
    kind: FieldKind::PerAxis,
    description: "Sliding surface S = e' + Λ e [rad/s, m/s].",
    components: &[],
    plot: Plot {
        relaxation: Some(prescribed_relaxation),
        axes_phase: true,
        ..Plot::CLIPPED_SERIES
    },
};

/// `S' = -K tanh(S / w)` (paper eq. 2).
fn prescribed_relaxation(s: &Scenario, surface: f64) -> f64 {
    let p = s.controller.sliding_mode;
    -p.gain * libm::tanh(surface / p.width)
}

/// Smoothed VS/SM controller (paper eq. 2): sliding surface `S = e' + Λ e` relaxed as
/// `S' = -K tanh(S / w)`, hence `a = q_nom'' - Λ e' - K tanh(S / w)`, realised through the
/// rough model. The paper's `sgn(S) tanh(S/w)` is a typo for `tanh(S/w)`.
#[derive(Debug, Clone)]
pub struct SlidingMode {
    model: WheelModel,
    parameters: SlidingModeParameters,
}

impl SlidingMode {
    pub fn new(model: WheelModel, parameters: SlidingModeParameters) -> Self {
        Self { model, parameters }
    }
}

/// `S = e' + Λ e`.
pub fn sliding_surface(input: &LawInput) -> Vector2<f64> {
    input.error_rate + input.lambda * input.error
}

impl ControlLaw for SlidingMode {
    fn control(&mut self, input: &LawInput, out: &mut LawOutput) -> Vector2<f64> {
        let SlidingModeParameters { width, gain } = self.parameters;
        let s = sliding_surface(input);
        let a = input.qdd_nominal
            - input.lambda * input.error_rate
            - s.map(|x| gain * libm::tanh(x / width));
        out.push(s.as_slice());
        self.model.inverse_dynamics(&input.q, &input.qd, &a)
    }
}
