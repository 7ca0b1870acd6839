//! `[disturbance]`: the external force, unknown to the controllers.

use model::{Sine, axes, sum_of_sines};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Kind of external disturbance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceKind {
    /// No disturbance at all.
    None,
    /// `offset + Σ sines`.
    #[default]
    Sines,
}

/// External disturbance force, unknown to the controllers, held constant over each tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Disturbance {
    /// Kind of disturbance.
    #[serde(default)]
    pub kind: DisturbanceKind,
    /// Constant part per axis [N m, N].
    #[serde(default, deserialize_with = "axes::deserialize")]
    pub offset: [f64; 2],
    /// Sine terms [N m, N; rad/s; rad].
    #[serde(default)]
    pub sines: Vec<Sine>,
}

impl Default for Disturbance {
    /// The rig's default disturbance `[100 sin(2t), 30 cos(3t)]`.
    fn default() -> Self {
        Self {
            kind: DisturbanceKind::Sines,
            offset: [0.0, 0.0],
            sines: vec![Sine {
                amplitude: [100.0, 30.0],
                omega: [2.0, 3.0],
                phase: [0.0, core::f64::consts::FRAC_PI_2],
            }],
        }
    }
}

impl Disturbance {
    pub const NONE: Disturbance = Disturbance {
        kind: DisturbanceKind::None,
        offset: [0.0, 0.0],
        sines: Vec::new(),
    };

    pub fn is_none(&self) -> bool {
        self.kind == DisturbanceKind::None
    }

    /// Disturbance force at `t` [s].
    pub fn at(&self, t: f64) -> [f64; 2] {
        match self.kind {
            DisturbanceKind::None => [0.0; 2],
            DisturbanceKind::Sines => sum_of_sines(self.offset, &self.sines, t).value,
        }
    }
}
