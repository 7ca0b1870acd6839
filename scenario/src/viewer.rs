//! `[viewer]`: what the rig sends to viewers.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// What the rig sends to viewers (Foxglove, Lichtblick): the 3D scene channels of every
/// recording and the live view.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ViewerConfig {
    /// Rate of the 3D scene channels (`/tf`, `/scene`, `/scene/nominal`) and of every channel
    /// the live view serves [Hz]: a message every round(1 / (rate · period)) ticks, on logical
    /// time, so recordings stay deterministic; at most one per tick.
    #[serde(default = "default_viewer_rate")]
    pub rate: f64,
}

fn default_viewer_rate() -> f64 {
    50.0
}

impl Default for ViewerConfig {
    fn default() -> Self {
        Self {
            rate: default_viewer_rate(),
        }
    }
}

impl ViewerConfig {
    /// Ticks between two viewer messages for a run with this `period` [s]: at least 1.
    pub fn every(&self, period: f64) -> u64 {
        ((1.0 / (self.rate * period)).round() as u64).max(1)
    }
}
