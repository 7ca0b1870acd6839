use model::WheelModel;
use nalgebra::Vector2;

use super::{ControlLaw, LawInput, LawOutput, LawSpec};

pub const SPEC: LawSpec = LawSpec {
    name: scenario::LawName::Pd,
    build: |s| Box::new(Pd::new(WheelModel::new(s.controller.model))),
    diagnostics: &[],
};

/// PD-type controller: the kinematic prescription realised through the rough model,
/// `Q = H^ a_des + C^ q' + g^`. Non-adaptive and non-robust: the baseline (paper Fig. 2).
#[derive(Debug, Clone)]
pub struct Pd {
    model: WheelModel,
}

impl Pd {
    pub fn new(model: WheelModel) -> Self {
        Self { model }
    }
}

impl ControlLaw for Pd {
    fn control(&mut self, input: &LawInput, _: &mut LawOutput) -> Vector2<f64> {
        self.model
            .inverse_dynamics(&input.q, &input.qd, &input.qdd_desired)
    }
}
