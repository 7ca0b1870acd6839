use bus::scenario::{LawName, SlidingModeParameters};
use bus::wire::DiagnosticsV1;
use nalgebra::Vector2;
use plant::WheelModel;

use super::{ControlLaw, LawInput};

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
    fn name(&self) -> LawName {
        LawName::SlidingMode
    }

    fn control(&mut self, input: &LawInput, diagnostics: &mut DiagnosticsV1) -> Vector2<f64> {
        let SlidingModeParameters { width, gain } = self.parameters;
        let s = sliding_surface(input);
        let a = input.qdd_nominal
            - input.lambda * input.error_rate
            - s.map(|x| gain * libm::tanh(x / width));
        diagnostics.sliding_surface = s.into();
        self.model.inverse_dynamics(&input.q, &input.qd, &a)
    }
}
