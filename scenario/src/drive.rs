//! `[drive]`: the emulated CiA 402 drives.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// What a command beyond `plant.force-limit` does to the drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum OverLimit {
    /// The drive clamps it to the limit (as a drive's max torque does) and sets the saturated bit.
    #[default]
    Saturate,
    /// The drive refuses it: fault 0x8612 (reference limit), the command is not applied.
    Fault,
}

/// The drive's fault reaction (CiA 402 fault reaction option code, simplified).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum FaultReaction {
    /// Torque off at once: the axis coasts.
    #[default]
    ZeroTorque,
    /// A braking torque `-brake-gain * qd`, limited by `plant.force-limit`, for `reaction-time`.
    Brake,
}

/// The emulated drives: one CiA 402 state machine per axis, with the sync manager's watchdog.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct DriveConfig {
    /// Whether the drives start in `switch-on-disabled`, so that the controller must run the
    /// CiA 402 enable sequence first (three cycles without torque); false: they start in
    /// `operation-enabled`, as if enabled before tick 0 (the paper's setting).
    #[serde(default)]
    pub enable_sequence: bool,
    /// The watchdog: after this long without a command (consecutive missed cycles, rounded to
    /// ticks, at least one) the drives fault (0x8130) and stay faulted until a fault reset and
    /// a new enable sequence [s]. Only realtime runs can miss a command.
    #[serde(default = "default_watchdog")]
    pub watchdog: f64,
    /// What a command beyond `plant.force-limit` does.
    #[serde(default)]
    pub over_limit: OverLimit,
    /// The fault reaction, also used for a quick stop.
    #[serde(default)]
    pub fault_reaction: FaultReaction,
    /// Gain of the braking torque of `fault-reaction = "brake"` [N m s/rad, N s/m].
    #[serde(default = "default_brake_gain")]
    pub brake_gain: [f64; 2],
    /// How long the fault reaction (and a quick stop) lasts before the drive is in `fault`
    /// (`switch-on-disabled` after a quick stop) [s]; with `zero-torque` one cycle.
    #[serde(default = "default_reaction_time")]
    pub reaction_time: f64,
}

fn default_watchdog() -> f64 {
    0.010
}
fn default_brake_gain() -> [f64; 2] {
    [500.0, 50.0]
}
fn default_reaction_time() -> f64 {
    0.05
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            enable_sequence: false,
            watchdog: default_watchdog(),
            over_limit: OverLimit::Saturate,
            fault_reaction: FaultReaction::ZeroTorque,
            brake_gain: default_brake_gain(),
            reaction_time: default_reaction_time(),
        }
    }
}
