//! The scenario schema: one TOML file describes a whole run.
//!
//! Every key has a default (the paper's setting), so a scenario only states what it changes.
//! Unknown keys are errors, and every number is checked (finite, in range) before any process
//! touches shared memory. Errors are one line naming the file, the key and what is allowed.
//!
//! Each key is documented once, by the doc comment of its field in the file of its table
//! (`controller.rs` for `[controller]`, ...), and checked in `validate.rs`; `configs/README.md` is
//! generated from these comments ([`docs::markdown`]) and a test fails when the two drift.
//!
//! This crate only describes runs: it never touches the bus, a file other than the one it is
//! asked to read, or a clock, and it depends on no rig crate but `model` (for the parameter
//! and signal types).

pub mod docs;
pub mod files;
pub mod toml_file;

mod controller;
mod disturbance;
mod drive;
mod plant;
mod realtime;
mod recording;
mod sensors;
mod trajectory;
mod validate;
mod viewer;

pub use controller::*;
pub use disturbance::*;
pub use drive::*;
pub use plant::*;
pub use realtime::*;
pub use recording::*;
pub use sensors::*;
pub use trajectory::*;
pub use validate::*;
pub use viewer::*;

use std::path::Path;

pub use model::{ModelParameters, Sine};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A scenario could not be used. `Display` is the one line a user sees.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{file}: cannot read: {cause}")]
    Read { file: String, cause: std::io::Error },
    #[error(
        "{file}: larger than {limit} bytes: not a rig TOML file (scenarios and sweep files are a few KiB)"
    )]
    TooLarge { file: String, limit: u64 },
    #[error("{file}{line}: {message}")]
    Parse {
        file: String,
        /// `:LINE` when known, else empty.
        line: String,
        message: String,
    },
    #[error("{file}: key `{key}`: {message}")]
    Invalid {
        file: String,
        key: String,
        message: String,
    },
}

/// How the plant paces the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The plant waits for command k before integrating: a run is a pure function of the config.
    #[default]
    Lockstep,
    /// The plant ticks on absolute deadlines of the monotonic clock and holds the last command
    /// on a miss.
    Realtime,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

/// A whole run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Scenario {
    /// Short name, shown in reports.
    #[serde(default)]
    pub name: String,
    /// One sentence on what the scenario is for.
    #[serde(default)]
    pub description: String,
    /// Tick period [s].
    #[serde(default = "default_period")]
    pub period: f64,
    /// Run length [s]; the run has `duration / period` ticks after tick 0.
    #[serde(default = "default_duration")]
    pub duration: f64,
    /// How the plant paces the run.
    #[serde(default)]
    pub mode: Mode,
    #[serde(default)]
    pub plant: PlantConfig,
    #[serde(default)]
    pub trajectory: Trajectory,
    #[serde(default)]
    pub disturbance: Disturbance,
    #[serde(default)]
    pub controller: ControllerConfig,
    #[serde(default)]
    pub realtime: RealtimeConfig,
    #[serde(default)]
    pub drive: DriveConfig,
    #[serde(default)]
    pub sensors: SensorConfig,
    #[serde(default)]
    pub recording: RecordingConfig,
    #[serde(default)]
    pub viewer: ViewerConfig,
}

fn default_period() -> f64 {
    1e-3
}
fn default_duration() -> f64 {
    10.0
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: String::new(),
            description: String::new(),
            period: default_period(),
            duration: default_duration(),
            mode: Mode::default(),
            plant: PlantConfig::default(),
            trajectory: Trajectory::default(),
            disturbance: Disturbance::default(),
            controller: ControllerConfig::default(),
            realtime: RealtimeConfig::default(),
            drive: DriveConfig::default(),
            sensors: SensorConfig::default(),
            recording: RecordingConfig::default(),
            viewer: ViewerConfig::default(),
        }
    }
}

/// Longest run a scenario may ask for, in ticks (about 11.6 days at 1 ms).
pub const MAX_TICKS: u64 = 1_000_000_000;

/// Largest amplitude of a nominal trajectory's sine [rad, m]: a million radians or metres is
/// far beyond any motion the rig models, and keeps every nominal value, and the controller's
/// arithmetic on it, finite.
pub const MAX_TRAJECTORY_AMPLITUDE: f64 = 1e6;

impl Scenario {
    /// Reads and validates a scenario file (through [`toml_file::read`]: a regular file of at
    /// most [`toml_file::MAX_TOML_BYTES`], in UTF-8).
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        Self::from_toml(&toml_file::read(path)?, &path.display().to_string())
    }

    /// Parses and validates scenario text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
        let scenario: Scenario = toml_file::parse(text, file)?;
        scenario.validate(file)?;
        Ok(scenario)
    }

    /// The scenario as TOML, exactly as it would be read back.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    /// Number of ticks after tick 0: the run publishes states 0..=ticks.
    pub fn ticks(&self) -> u64 {
        (self.duration / self.period).round() as u64
    }

    /// The watchdog in cycles: at least one.
    pub fn watchdog_ticks(&self) -> u32 {
        ((self.drive.watchdog / self.period).round() as u32).max(1)
    }

    /// Ticks of the fault reaction (and of a quick stop): at least one.
    pub fn reaction_ticks(&self) -> u32 {
        match self.drive.fault_reaction {
            FaultReaction::ZeroTorque => 1,
            FaultReaction::Brake => {
                ((self.drive.reaction_time / self.period).round() as u32).max(1)
            }
        }
    }

    /// A hash of the scenario as run (FNV-1a of its canonical TOML): two processes agree on a
    /// scenario when their hashes are equal.
    pub fn hash(&self) -> u64 {
        fnv1a(self.to_toml().as_bytes())
    }

    /// The first key, in the schema's order, whose value differs from `other`'s:
    /// `(key, mine, theirs)` with the values as TOML.
    pub fn first_difference(&self, other: &Scenario) -> Option<(String, String, String)> {
        let a = toml::Value::try_from(self).ok()?;
        let b = toml::Value::try_from(other).ok()?;
        first_difference("", &a, &b)
    }

    /// Whether a lost sample fails the run: always in lockstep, in realtime when asked for.
    pub fn lossless_recording(&self) -> bool {
        self.mode == Mode::Lockstep || self.recording.lossless
    }

    /// Logical time of tick `k` [s].
    pub fn time_of(&self, tick: u64) -> f64 {
        tick as f64 * self.period
    }
}

/// FNV-1a, 64 bit: a stable hash without a dependency.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn first_difference(
    prefix: &str,
    a: &toml::Value,
    b: &toml::Value,
) -> Option<(String, String, String)> {
    use toml::Value;
    let show = |v: Option<&Value>| v.map_or("(absent)".to_string(), |v| v.to_string());
    match (a, b) {
        (Value::Table(ta), Value::Table(tb)) => {
            let mut keys: Vec<&String> = ta.keys().collect();
            keys.extend(tb.keys().filter(|k| !ta.contains_key(*k)));
            for k in keys {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match (ta.get(k), tb.get(k)) {
                    (Some(x), Some(y)) => {
                        if let Some(d) = first_difference(&key, x, y) {
                            return Some(d);
                        }
                    }
                    (x, y) => return Some((key, show(x), show(y))),
                }
            }
            None
        }
        _ if a == b => None,
        _ => Some((prefix.to_string(), a.to_string(), b.to_string())),
    }
}

pub(crate) fn yes() -> bool {
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_is_the_paper_default() {
        let s = Scenario::from_toml("", "empty.toml").unwrap();
        assert_eq!(s, Scenario::default());
        assert_eq!(s.ticks(), 10_000);
    }

    #[test]
    fn round_trips_through_toml_exactly() {
        let mut s = Scenario {
            period: 0.1 + 0.2, // not representable in few digits
            ..Scenario::default()
        };
        s.disturbance.sines[0].phase[1] = core::f64::consts::FRAC_PI_2;
        let back = Scenario::from_toml(&s.to_toml(), "rt.toml").unwrap();
        assert_eq!(back, s);
    }

    fn err(text: &str) -> String {
        Scenario::from_toml(text, "x.toml").unwrap_err().to_string()
    }

    #[test]
    fn unknown_key_names_file_and_key() {
        let e = err("[plant]\nmas = 3\n");
        assert!(e.starts_with("x.toml:2:"), "{e}");
        assert!(e.contains("mas"), "{e}");
        assert!(!e.contains('\n'));
    }

    #[test]
    fn wrong_type_names_the_key() {
        let e = err("[controller]\nlambda = \"fast\"\n");
        assert!(e.contains("controller.lambda"), "{e}");
    }

    #[test]
    fn negative_mass_and_nan_are_rejected() {
        let e = err(
            "[plant.parameters]\ninertia = 50\nmass = -5\nspring-stiffness = 50\nspring-rest-length = 1\ngravity = 9.81\n",
        );
        assert!(
            e.contains("plant.parameters.mass") && e.contains("greater than 0"),
            "{e}"
        );
        let e = err("period = nan\n");
        assert!(e.contains("`period`") && e.contains("finite"), "{e}");
        let e = err("period = -0.001\n");
        assert!(e.contains("`period`"), "{e}");
    }

    /// Per-axis arrays have exactly two elements; a longer one was silently cut to two.
    #[test]
    fn per_axis_arrays_of_another_length_are_refused_naming_the_key() {
        for (text, key) in [
            ("[plant.initial]\nq = [0.0, 1.0, 2.0]\n", "plant.initial.q"),
            (
                "[plant.initial]\nq = [0.0, 1.0]\nqd = [0.0]\n",
                "plant.initial.qd",
            ),
            (
                "[plant]\nforce-limit = [1.0, 2.0, 3.0]\n",
                "plant.force-limit",
            ),
            ("[trajectory]\noffset = [0, 1, 2]\n", "trajectory.offset"),
            (
                "[disturbance]\nsines = [{ amplitude = [1, 2, 3], omega = [1, 1] }]\n",
                "disturbance.sines[0].amplitude",
            ),
        ] {
            let e = err(text);
            assert!(
                e.contains(&format!("`{key}`")) && e.contains("an array of 2 numbers"),
                "{text}: {e}"
            );
            assert!(!e.contains('\n'), "{e}");
        }
    }

    #[test]
    fn a_missing_value_is_named_as_such() {
        let e = err("[controller]\nlambda =\n");
        assert_eq!(
            e,
            "x.toml:2: key `controller.lambda` has no value after `=`"
        );
        let e = err("duration =   # seconds\n");
        assert!(e.contains("key `duration` has no value"), "{e}");
    }

    #[test]
    fn an_oversized_file_or_a_device_is_refused_without_reading_it_whole() {
        let e = Scenario::load(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "/dev/zero: cannot read: is a character device, not a regular file"
        );
        let dir = std::env::temp_dir().join(format!("hilrig-scenario-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let big = dir.join("big.toml");
        std::fs::write(&big, "# padding\n".repeat(120_000)).unwrap();
        let e = Scenario::load(&big).unwrap_err().to_string();
        assert!(e.contains("big.toml: larger than"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_absurd_trajectory_is_refused_naming_the_key() {
        let sine = |a: &str, w: &str| {
            format!("[trajectory]\nsines = [{{ amplitude = [0.5, {a}], omega = [1.0, {w}] }}]\n")
        };
        let e = err(&sine("-2.5e150", "1.0"));
        assert!(
            e.contains("trajectory.sines[0].amplitude[1]") && e.contains("1e6"),
            "{e}"
        );
        // 1 ms ticks: up to π / 0.001 = 3141.6 rad/s.
        let e = err(&sine("0.1", "-4000"));
        assert!(
            e.contains("trajectory.sines[0].omega[1]") && e.contains("half the tick rate"),
            "{e}"
        );
        Scenario::from_toml(&sine("1e6", "3141"), "x.toml").unwrap();
        // A disturbance is a force, of any finite size.
        Scenario::from_toml(
            "[disturbance]\nsines = [{ amplitude = [1e200, 0], omega = [1, 1] }]\n",
            "x.toml",
        )
        .unwrap();
    }

    #[test]
    fn realtime_priority_is_a_posix_priority() {
        let e = err("[realtime]\npriority = 120\n");
        assert!(e.contains("realtime.priority") && e.contains("99"), "{e}");
    }

    #[test]
    fn viewer_rate_is_whole_ticks_of_logical_time() {
        let s = Scenario::default();
        assert_eq!(s.viewer.every(s.period), 20, "50 Hz at 1 ms");
        let s = Scenario::from_toml("period = 0.003\n[viewer]\nrate = 50.0\n", "x").unwrap();
        assert_eq!(s.viewer.every(s.period), 7, "round(6.67)");
        let s = Scenario::from_toml("period = 0.01\n[viewer]\nrate = 100.0\n", "x").unwrap();
        assert_eq!(s.viewer.every(s.period), 1);
        let s = Scenario::from_toml("period = 0.01\n[viewer]\nrate = 500.0\n", "x").unwrap();
        assert_eq!(s.viewer.every(s.period), 1, "at most one per tick");
        let e = err("[viewer]\nrate = 0.0\n");
        assert!(e.contains("viewer.rate"), "{e}");
    }

    #[test]
    fn unknown_law_lists_the_known_ones() {
        let e = err("[controller]\nlaw = \"lqr\"\n");
        for law in LawName::ALL {
            assert!(e.contains(law.as_str()), "{e}");
        }
    }

    #[test]
    fn rfpt_with_expanding_k_is_rejected() {
        let e = err("[controller.rfpt]\na = 1e-3\nb = 0.8\nk = 2000\n");
        assert!(
            e.contains("controller.rfpt.k") && e.contains("contracts"),
            "{e}"
        );
        let e = err("[controller.rfpt]\na = 1e-3\nb = 0\nk = -2000\n");
        assert!(e.contains("controller.rfpt.b"), "{e}");
        // The same K is fine for a law that does not use it.
        Scenario::from_toml(
            "[controller]\nlaw = \"pd\"\n[controller.rfpt]\na = 1e-3\nb = 0.8\nk = 2000\n",
            "x",
        )
        .unwrap();
    }

    #[test]
    fn the_first_differing_key_is_named() {
        let a = Scenario::default();
        let mut b = a.clone();
        assert_eq!(a.first_difference(&b), None);
        assert_eq!(a.hash(), b.hash());
        b.controller.law = LawName::Pd;
        b.realtime.priority = 3;
        assert_ne!(a.hash(), b.hash());
        let (key, mine, theirs) = a.first_difference(&b).unwrap();
        assert_eq!(key, "controller.law");
        assert_eq!((mine.as_str(), theirs.as_str()), ("\"rfpt\"", "\"pd\""));
        let mut c = a.clone();
        c.plant.force_limit = Some([1.0, 2.0]);
        assert_eq!(a.first_difference(&c).unwrap().0, "plant.force-limit");
    }

    #[test]
    fn drive_and_sensor_keys_are_checked() {
        let e = err("[drive]\nwatchdog = 0\n");
        assert!(e.contains("drive.watchdog"), "{e}");
        let e = err("[sensors]\ndelay = 65\n");
        assert!(e.contains("sensors.delay") && e.contains("64"), "{e}");
        let e = err("[sensors]\nposition-noise = [-1.0, 0.0]\n");
        assert!(e.contains("sensors.position-noise[0]"), "{e}");
        let s = Scenario::from_toml("[drive]\nwatchdog = 0.0104\n", "x").unwrap();
        assert_eq!(s.watchdog_ticks(), 10);
        assert!(Scenario::default().sensors.is_ideal());
    }

    #[test]
    fn sines_have_the_right_derivatives() {
        let s = Trajectory::default();
        let (t, h) = (1.3, 1e-5);
        let d = s.at(t);
        let (a, b) = (s.at(t - h), s.at(t + h));
        for i in 0..2 {
            assert!(((b.value[i] - a.value[i]) / (2.0 * h) - d.rate[i]).abs() < 1e-8);
            assert!(((b.rate[i] - a.rate[i]) / (2.0 * h) - d.acceleration[i]).abs() < 1e-8);
        }
    }
}
