//! `[recording]`: what a recording must hold.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// What the recording must hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RecordingConfig {
    /// Whether a recording that lost samples fails the run (exit code 1 from `rig-recorder`
    /// and `rig run`). In lockstep nothing can be lost (the bus holds the plant back until the
    /// recorder has taken its samples), and a loss there fails the run whatever this says. In
    /// realtime a recorder that falls more than 4096 samples behind loses the oldest: they are
    /// counted, recorded as `gap` events on `/rig/events` and printed by `rig run`, and fail the
    /// run only when this is true.
    #[serde(default)]
    pub lossless: bool,
}
