//! `[plant]`: the emulated mechanics, its integrator and its initial state.

use model::{ModelParameters, axes};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Numerical integrator of the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    /// Explicit Euler from the state at the start of the tick, as in the paper.
    #[default]
    Euler,
    /// Classical Runge-Kutta 4 with the force held constant over the tick.
    Rk4,
}

/// The emulated plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct PlantConfig {
    /// Numerical integrator of the plant.
    #[serde(default)]
    pub integrator: Integrator,
    /// Symmetric limit on the applied generalised force per axis [N m, N]; absent: none.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "axes::option"
    )]
    pub force_limit: Option<[f64; 2]>,
    /// Exact parameters of the emulated mechanics.
    #[serde(default = "exact")]
    pub parameters: ModelParameters,
    /// State at t = 0.
    #[serde(default)]
    pub initial: InitialState,
}

fn exact() -> ModelParameters {
    ModelParameters::EXACT
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            integrator: Integrator::Euler,
            force_limit: None,
            parameters: ModelParameters::EXACT,
            initial: InitialState::default(),
        }
    }
}

/// Initial state of the plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct InitialState {
    /// [rad, m]
    #[serde(deserialize_with = "axes::deserialize")]
    pub q: [f64; 2],
    /// [rad/s, m/s]
    #[serde(default, deserialize_with = "axes::deserialize")]
    pub qd: [f64; 2],
}

impl Default for InitialState {
    fn default() -> Self {
        Self {
            q: [0.0, 1.0],
            qd: [0.0, 0.0],
        }
    }
}
