use bus::scenario::LawName;
use bus::wire::DiagnosticsV1;
use nalgebra::Vector2;
use plant::WheelModel;

use super::{ControlLaw, LawInput};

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
    fn name(&self) -> LawName {
        LawName::Pd
    }

    fn control(&mut self, input: &LawInput, _: &mut DiagnosticsV1) -> Vector2<f64> {
        self.model
            .inverse_dynamics(&input.q, &input.qd, &input.qdd_desired)
    }
}
