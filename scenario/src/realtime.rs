//! `[realtime]`: pacing, waiting, priorities and CPUs of a realtime run.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// How the realtime loops wait for their input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum WaitStrategy {
    /// Poll the subscriber in a busy loop (costs a core per waiting process).
    Spin,
    /// Block on an iceoryx2 event the peer notifies after each publish.
    Event,
    /// Spin for `spin` seconds, then block on the event.
    #[default]
    Hybrid,
}

impl WaitStrategy {
    pub const ALL: [WaitStrategy; 3] = [
        WaitStrategy::Spin,
        WaitStrategy::Event,
        WaitStrategy::Hybrid,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            WaitStrategy::Spin => "spin",
            WaitStrategy::Event => "event",
            WaitStrategy::Hybrid => "hybrid",
        }
    }
}

/// Pacing in `mode = "realtime"` (ignored in lockstep).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RealtimeConfig {
    /// How long after publishing state k the plant waits for command k, as a fraction of the
    /// period. Later commands are discarded and the last one is held.
    #[serde(default = "default_deadline")]
    pub command_deadline: f64,
    /// How long before each deadline the loops stop sleeping and spin [s].
    #[serde(default = "default_spin")]
    pub spin: f64,
    /// `SCHED_FIFO` priority (1-99) of the plant and controller loops; 0 keeps normal
    /// scheduling. Without the permission to raise it, the processes warn and go on.
    #[serde(default = "default_priority")]
    pub priority: u8,
    /// How the plant waits for a command and the controller for a state.
    #[serde(default)]
    pub wait: WaitStrategy,
    /// CPU the plant's loop is pinned to; absent: not pinned. Where not permitted the plant
    /// warns and goes on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_cpu: Option<u16>,
    /// CPU the controller's loop is pinned to; absent: not pinned.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller_cpu: Option<u16>,
    /// Lock the plant's and controller's memory (`mlockall`) so that no page fault delays a
    /// tick; where not permitted they warn and go on.
    #[serde(default = "crate::yes")]
    pub lock_memory: bool,
}

fn default_priority() -> u8 {
    50
}

fn default_deadline() -> f64 {
    0.5
}
fn default_spin() -> f64 {
    200e-6
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            command_deadline: default_deadline(),
            spin: default_spin(),
            priority: default_priority(),
            wait: WaitStrategy::default(),
            plant_cpu: None,
            controller_cpu: None,
            lock_memory: true,
        }
    }
}
