//! What the drive reports of the plant: encoder quantisation, velocity from encoder
//! differences, Gaussian noise, a transport delay of N ticks, and whether the acceleration is
//! reported at all. Pure and deterministic: the noise comes from a seeded generator, and
//! everything is allocated when the sensors are built (the delay ring holds
//! [`scenario::MAX_DELAY`] + 1 measurements).
//!
//! With the default scenario every option is off and the measurement is the true state, bit for
//! bit, so a run without sensor options is the run it was before they existed.

use scenario::{MAX_DELAY, SensorConfig, VelocitySource};

/// One measurement of both axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    pub q: [f64; 2],
    pub qd: [f64; 2],
    /// 0 when the acceleration is not reported.
    pub qdd: [f64; 2],
}

/// SplitMix64 (Steele, Lea, Flood 2014): a small generator with a documented output sequence,
/// so a seed gives the same noise on every machine.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1]: 53 random bits.
    fn unit(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal sample (Box-Muller, with `libm` for the same bits everywhere).
    pub fn gaussian(&mut self) -> f64 {
        let (u1, u2) = (self.unit(), self.unit());
        libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(core::f64::consts::TAU * u2)
    }
}

/// The sensors of both axes.
#[derive(Debug, Clone)]
pub struct Sensors {
    config: SensorConfig,
    period: f64,
    rng: SplitMix64,
    /// Measurements of the last `delay + 1` ticks, oldest overwritten.
    ring: [Measurement; MAX_DELAY as usize + 1],
    /// Measurements taken so far.
    taken: u64,
    /// The previous measured position, for the encoder difference.
    previous_q: Option<[f64; 2]>,
}

impl Sensors {
    pub fn new(config: &SensorConfig, period: f64) -> Self {
        Self {
            config: *config,
            period,
            rng: SplitMix64::new(u64::from(config.seed)),
            ring: [Measurement::default(); MAX_DELAY as usize + 1],
            taken: 0,
            previous_q: None,
        }
    }

    /// Whether the acceleration is reported.
    pub fn reports_acceleration(&self) -> bool {
        self.config.acceleration
    }

    /// Measures the true state of this tick and returns what the controller sees now: the
    /// measurement of `delay` ticks ago (of the first tick while there is none that old).
    pub fn measure(&mut self, q: [f64; 2], qd: [f64; 2], qdd: [f64; 2]) -> Measurement {
        let c = self.config;
        let mut m = Measurement { q, qd, qdd };
        for i in 0..2 {
            if c.position_noise[i] > 0.0 {
                m.q[i] += c.position_noise[i] * self.rng.gaussian();
            }
            if let Some(res) = c.encoder_resolution {
                m.q[i] = libm::round(m.q[i] * res[i]) / res[i];
            }
            match c.velocity {
                VelocitySource::Exact => {
                    if c.velocity_noise[i] > 0.0 {
                        m.qd[i] += c.velocity_noise[i] * self.rng.gaussian();
                    }
                }
                VelocitySource::EncoderDifference => {
                    m.qd[i] = self
                        .previous_q
                        .map_or(0.0, |p| (m.q[i] - p[i]) / self.period);
                }
            }
            if !c.acceleration {
                m.qdd[i] = 0.0;
            }
        }
        self.previous_q = Some(m.q);
        let len = self.ring.len() as u64;
        self.ring[(self.taken % len) as usize] = m;
        self.taken += 1;
        let newest = self.taken - 1;
        let seen = newest.saturating_sub(u64::from(c.delay));
        self.ring[(seen % len) as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensors(f: impl FnOnce(&mut SensorConfig)) -> Sensors {
        let mut c = SensorConfig::default();
        f(&mut c);
        Sensors::new(&c, 1e-3)
    }

    #[test]
    fn ideal_sensors_report_the_true_state_bit_for_bit() {
        let mut s = sensors(|_| {});
        let m = s.measure([0.1 + 0.2, 1.0 / 3.0], [-0.0, 5e-324], [1e300, -2.0]);
        assert_eq!(m.q[0].to_bits(), (0.1f64 + 0.2).to_bits());
        assert_eq!(m.qd[0].to_bits(), (-0.0f64).to_bits());
        assert_eq!((m.qd[1], m.qdd), (5e-324, [1e300, -2.0]));
    }

    #[test]
    fn encoders_quantise_and_the_velocity_is_their_difference() {
        let mut s = sensors(|c| {
            c.encoder_resolution = Some([1000.0, 100.0]);
            c.velocity = VelocitySource::EncoderDifference;
        });
        let m0 = s.measure([0.12345, 1.234], [9.0, 9.0], [0.0; 2]);
        assert_eq!(m0.q, [0.123, 1.23]);
        assert_eq!(m0.qd, [0.0, 0.0], "no difference at the first tick");
        let m1 = s.measure([0.12449, 1.236], [9.0, 9.0], [0.0; 2]);
        assert_eq!(m1.q, [0.124, 1.24]);
        assert!((m1.qd[0] - 1.0).abs() < 1e-9 && (m1.qd[1] - 10.0).abs() < 1e-9);
    }

    /// Noise is Gaussian with the configured deviation, and the same seed gives the same bits.
    #[test]
    fn noise_is_seeded_and_has_its_deviation() {
        let run = |seed| {
            let mut s = sensors(|c| {
                c.position_noise = [0.01, 0.0];
                c.velocity_noise = [0.0, 0.5];
                c.seed = seed;
            });
            (0..20_000)
                .map(|_| s.measure([1.0, 2.0], [0.0; 2], [0.0; 2]))
                .collect::<Vec<_>>()
        };
        let (a, b, c) = (run(7), run(7), run(8));
        assert_eq!(a, b);
        assert_ne!(a, c);
        let sd = |xs: Vec<f64>| {
            let n = xs.len() as f64;
            let mean = xs.iter().sum::<f64>() / n;
            (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt()
        };
        let sd_q = sd(a.iter().map(|m| m.q[0]).collect());
        let sd_qd = sd(a.iter().map(|m| m.qd[1]).collect());
        assert!((sd_q - 0.01).abs() < 0.0005, "{sd_q}");
        assert!((sd_qd - 0.5).abs() < 0.025, "{sd_qd}");
        assert!(a.iter().all(|m| m.q[1] == 2.0 && m.qd[0] == 0.0));
    }

    #[test]
    fn a_transport_delay_shows_the_measurement_of_n_ticks_ago() {
        let mut s = sensors(|c| c.delay = 3);
        let seen: Vec<f64> = (0..8)
            .map(|k| s.measure([k as f64, 0.0], [0.0; 2], [0.0; 2]).q[0])
            .collect();
        assert_eq!(seen, [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0]);
        let mut s = sensors(|c| c.delay = MAX_DELAY);
        for k in 0..200 {
            let m = s.measure([k as f64, 0.0], [0.0; 2], [0.0; 2]);
            assert_eq!(m.q[0], (k as f64 - f64::from(MAX_DELAY)).max(0.0));
        }
    }

    #[test]
    fn without_acceleration_none_is_reported() {
        let mut s = sensors(|c| c.acceleration = false);
        assert_eq!(s.measure([0.0; 2], [0.0; 2], [3.0, 4.0]).qdd, [0.0; 2]);
        assert!(!s.reports_acceleration());
    }
}
