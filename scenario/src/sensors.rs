//! `[sensors]`: what the controller sees of the plant.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// How the drive measures the velocity it reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum VelocitySource {
    /// The plant's velocity (plus `velocity-noise`).
    #[default]
    Exact,
    /// The difference of two consecutive measured positions over one period, as a drive
    /// computes it from its encoder.
    EncoderDifference,
}

/// What the controller sees of the plant: encoders, noise, a transport delay. All off by
/// default; deterministic when on (the noise is seeded). The recording keeps both the true
/// state and what the controller saw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct SensorConfig {
    /// Encoder resolution per axis: positions are rounded to whole counts [counts/rad,
    /// counts/m]; absent: exact positions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encoder_resolution: Option<[f64; 2]>,
    /// How the reported velocity is measured.
    #[serde(default)]
    pub velocity: VelocitySource,
    /// Standard deviation of Gaussian noise on the measured position, before quantisation
    /// [rad, m]; 0: none.
    #[serde(default)]
    pub position_noise: [f64; 2],
    /// Standard deviation of Gaussian noise on the reported velocity (`velocity = "exact"`)
    /// [rad/s, m/s]; 0: none.
    #[serde(default)]
    pub velocity_noise: [f64; 2],
    /// Seed of the noise generator: the same seed gives the same noise.
    #[serde(default)]
    pub seed: u32,
    /// Transport delay: state k carries the measurement of tick k - delay (of tick 0 before
    /// that) [ticks].
    #[serde(default)]
    pub delay: u32,
    /// Whether the drive reports the realised acceleration. false: it reports positions and
    /// velocities only, and the controller estimates the acceleration from the difference of
    /// two reported velocities.
    #[serde(default = "crate::yes")]
    pub acceleration: bool,
}

/// Longest transport delay a scenario may ask for [ticks]; the sensors keep this many
/// measurements in a ring allocated before the loop.
pub const MAX_DELAY: u32 = 64;

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            encoder_resolution: None,
            velocity: VelocitySource::Exact,
            position_noise: [0.0; 2],
            velocity_noise: [0.0; 2],
            seed: 0,
            delay: 0,
            acceleration: true,
        }
    }
}

impl SensorConfig {
    /// Whether the controller sees exactly the plant's state.
    pub fn is_ideal(&self) -> bool {
        *self == Self::default()
    }
}
