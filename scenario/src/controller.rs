//! `[controller]`: the law, the rough model it believes in, and each law's own table of
//! gains. The law table of the scenario: [`LawName`] names every law the controller has.

use model::ModelParameters;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The control laws the controller can run: the scenario's law table (each variant's doc
/// comment documents `controller.law`). How to add a law: `controller/src/laws/mod.rs`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
#[repr(u32)]
pub enum LawName {
    /// PD-type kinematic prescription through the rough model (paper section 4).
    Pd = 1,
    /// Smoothed variable structure / sliding mode.
    SlidingMode = 2,
    /// Adaptive Slotine-Li.
    SlotineLi = 3,
    /// Robust Fixed Point Transformation, per coordinate.
    #[default]
    Rfpt = 4,
    /// Robust Fixed Point Transformation, norm-based MIMO variant.
    RfptNorm = 5,
}

impl LawName {
    pub const ALL: [LawName; 5] = [
        LawName::Pd,
        LawName::SlidingMode,
        LawName::SlotineLi,
        LawName::Rfpt,
        LawName::RfptNorm,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            LawName::Pd => "pd",
            LawName::SlidingMode => "sliding-mode",
            LawName::SlotineLi => "slotine-li",
            LawName::Rfpt => "rfpt",
            LawName::RfptNorm => "rfpt-norm",
        }
    }

    pub fn from_id(id: u32) -> Option<LawName> {
        Self::ALL.into_iter().find(|l| *l as u32 == id)
    }

    pub fn from_name(name: &str) -> Option<LawName> {
        Self::ALL.into_iter().find(|l| l.as_str() == name)
    }
}

fn rough() -> ModelParameters {
    ModelParameters::ROUGH
}

/// VS/SM parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct SlidingModeParameters {
    /// Width w of the smoothed sign `tanh(S/w)` [rad/s, m/s].
    pub width: f64,
    /// Relaxation gain K of `S' = -K tanh(S/w)` [rad/s², m/s²].
    pub gain: f64,
}

/// Slotine-Li parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct SlotineLiParameters {
    /// Damping gain K_D on the sliding surface [N m s, N s/m].
    pub kd: f64,
    /// Γ of the Lyapunov function (Γ = gamma I); the adaptation gain is Γ⁻¹.
    pub gamma: f64,
}

/// RFPT parameters (both variants).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RfptParameters {
    /// A [s²/rad, s²/m]: scales the response error inside tanh.
    pub a: f64,
    /// B [1]: size of the deformation, 0 < |B| ≤ 1.
    pub b: f64,
    /// K [rad/s², m/s²]: the false fixed point sits at r = -K.
    pub k: f64,
    /// Cycles at start-up with `r = a_des`, before there is a response to learn from.
    #[serde(default = "default_startup_cycles")]
    pub startup_cycles: u32,
    /// rfpt-norm only: below this |h| the deformation is not updated [rad/s², m/s²].
    #[serde(default = "default_epsilon")]
    pub epsilon: f64,
}

fn default_startup_cycles() -> u32 {
    10
}
fn default_epsilon() -> f64 {
    1e-9
}

/// The controller, its law and the model it believes in. Each law reads only its own table;
/// the others may be left out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ControllerConfig {
    /// The control law.
    #[serde(default)]
    pub law: LawName,
    /// Λ of the error relaxation [1/s].
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// The rough model the controller believes in.
    #[serde(default = "rough")]
    pub model: ModelParameters,
    #[serde(default = "default_sliding_mode")]
    pub sliding_mode: SlidingModeParameters,
    #[serde(default = "default_slotine_li")]
    pub slotine_li: SlotineLiParameters,
    #[serde(default = "default_rfpt")]
    pub rfpt: RfptParameters,
}

fn default_lambda() -> f64 {
    30.0
}
fn default_sliding_mode() -> SlidingModeParameters {
    SlidingModeParameters {
        width: 0.1,
        gain: 800.0,
    }
}
fn default_slotine_li() -> SlotineLiParameters {
    SlotineLiParameters {
        kd: 200.0,
        gamma: 0.05,
    }
}
fn default_rfpt() -> RfptParameters {
    RfptParameters {
        a: 1e-3,
        b: 0.8,
        k: -2000.0,
        startup_cycles: default_startup_cycles(),
        epsilon: default_epsilon(),
    }
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            law: LawName::default(),
            lambda: default_lambda(),
            model: ModelParameters::ROUGH,
            sliding_mode: default_sliding_mode(),
            slotine_li: default_slotine_li(),
            rfpt: default_rfpt(),
        }
    }
}
