//! Sums of sines: the nominal trajectories and the disturbances of the scenarios.

use serde::{Deserialize, Serialize};

/// One term `amplitude * sin(omega t + phase)` per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Sine {
    /// Amplitude per axis [rad, m] in a trajectory, [N m, N] in a disturbance.
    #[serde(deserialize_with = "axes::deserialize")]
    pub amplitude: [f64; 2],
    /// Angular frequency per axis [rad/s].
    #[serde(deserialize_with = "axes::deserialize")]
    pub omega: [f64; 2],
    /// Phase per axis [rad].
    #[serde(default, deserialize_with = "axes::deserialize")]
    pub phase: [f64; 2],
}

/// Value and first two time derivatives of a signal at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Derivatives {
    pub value: [f64; 2],
    pub rate: [f64; 2],
    pub acceleration: [f64; 2],
}

/// `offset + Σ amplitude sin(omega t + phase)` and its first two derivatives at `t` [s].
pub fn sum_of_sines(offset: [f64; 2], sines: &[Sine], t: f64) -> Derivatives {
    let mut d = Derivatives {
        value: offset,
        ..Derivatives::default()
    };
    for s in sines {
        for i in 0..2 {
            let x = s.omega[i] * t + s.phase[i];
            let (sin, cos) = (libm::sin(x), libm::cos(x));
            d.value[i] += s.amplitude[i] * sin;
            d.rate[i] += s.amplitude[i] * s.omega[i] * cos;
            d.acceleration[i] -= s.amplitude[i] * s.omega[i] * s.omega[i] * sin;
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The analytic derivatives agree with central differences of the value (and of the rate).
    #[test]
    fn derivatives_match_central_differences() {
        let sines = [
            Sine {
                amplitude: [1.0, 0.2],
                omega: [0.5, 1.0],
                phase: [0.0, 0.3],
            },
            Sine {
                amplitude: [-0.4, 2.0],
                omega: [3.0, 0.25],
                phase: [1.0, 0.0],
            },
        ];
        let (t, h) = (1.3, 1e-5);
        let d = sum_of_sines([0.1, 1.0], &sines, t);
        let (a, b) = (
            sum_of_sines([0.1, 1.0], &sines, t - h),
            sum_of_sines([0.1, 1.0], &sines, t + h),
        );
        for i in 0..2 {
            assert!(((b.value[i] - a.value[i]) / (2.0 * h) - d.rate[i]).abs() < 1e-8);
            assert!(((b.rate[i] - a.rate[i]) / (2.0 * h) - d.acceleration[i]).abs() < 1e-8);
        }
        assert_eq!(sum_of_sines([0.1, 1.0], &[], t).value, [0.1, 1.0]);
    }
}

/// Deserialising a per-axis array `[axis 1, axis 2]` exactly: serde's `[f64; 2]` takes the
/// first two elements of a longer array and drops the rest without a word (`q = [0, 1, 2]`
/// read as `[0, 1]`); these refuse any length but 2, and the error names the key.
pub mod axes {
    use serde::de::{Deserialize, Deserializer, Error};

    const EXPECTED: &str = "an array of 2 numbers, [axis 1, axis 2]";

    fn exact<E: Error>(v: Vec<f64>) -> Result<[f64; 2], E> {
        let n = v.len();
        v.try_into().map_err(|_| E::invalid_length(n, &EXPECTED))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
        exact(Vec::<f64>::deserialize(d)?)
    }

    /// For an optional per-axis array.
    pub fn option<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 2]>, D::Error> {
        Option::<Vec<f64>>::deserialize(d)?.map(exact).transpose()
    }
}
