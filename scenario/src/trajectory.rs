//! `[trajectory]`: the nominal motion the controller tracks.

use model::{Derivatives, Sine, axes, sum_of_sines};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The nominal trajectory the controller tracks (default: the rig's reference motion).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Trajectory {
    /// Constant part per axis [rad, m].
    #[serde(default, deserialize_with = "axes::deserialize")]
    pub offset: [f64; 2],
    /// Sine terms [rad, m; rad/s; rad].
    #[serde(default)]
    pub sines: Vec<Sine>,
}

impl Default for Trajectory {
    fn default() -> Self {
        Self {
            offset: [0.0, 1.0],
            sines: vec![Sine {
                amplitude: [1.0, 0.2],
                omega: [0.5, 1.0],
                phase: [0.0, 0.0],
            }],
        }
    }
}

impl Trajectory {
    /// Nominal position, velocity and acceleration at `t` [s].
    pub fn at(&self, t: f64) -> Derivatives {
        sum_of_sines(self.offset, &self.sines, t)
    }
}
