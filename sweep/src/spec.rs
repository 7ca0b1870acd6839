//! The sweep file: a base scenario, one or two axes, the laws to compare, and what counts as
//! converged and as diverged. Every key is documented once, by its doc comment here;
//! `configs/sweeps/README.md` is generated from these comments ([`crate::docs`]).
//!
//! Unknown keys are errors; every number is checked when the file loads. Errors are one line
//! naming the file and the key ([`scenario::ScenarioError`], so the rig exits with code 2).
//! Whether a cell's scenario is valid is the scenario's own validation, per cell.

use std::path::{Path, PathBuf};

use scenario::{LawName, Scenario, ScenarioError, Validator};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::keys::axis_key;

/// Most axes a sweep may have: a heatmap's x and y.
pub const MAX_AXES: usize = 2;
/// Most values one axis may have.
pub const MAX_STEPS: usize = 10_000;
/// Most runs (cells × laws) one process runs: their rows stay in memory (about 250 bytes each)
/// until the results are written. A bigger sweep runs in shards (`--shard I/N`).
pub const MAX_RUNS: usize = 1_000_000;
/// Most runs (cells × laws) one sweep may ask for: a merge keeps 24 bytes of each.
pub const MAX_SWEEP_RUNS: usize = 100_000_000;

/// A map of where each law converges: every combination of the axes' values is a cell, and
/// every cell runs each law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct SweepFile {
    /// Short name: the output folder is `sweep-out/<name>` by default. Every file in
    /// `configs/sweeps/` uses its file stem (a test checks).
    #[serde(default)]
    pub name: String,
    /// One sentence on what the sweep maps.
    #[serde(default)]
    pub description: String,
    /// The base scenario (a scenario TOML file), relative to the sweep file. A cell is this
    /// scenario with the axes' values, the law and the duration set; its `mode` is ignored (a
    /// cell is always a lockstep closed loop).
    pub base: String,
    /// The laws to compare, each run on every cell: `pd`, `sliding-mode`, `slotine-li`, `rfpt`,
    /// `rfpt-norm`.
    pub laws: Vec<LawName>,
    /// Run length of every cell [s]; absent: the base scenario's duration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
    /// The parameters to vary, one or two `[[axes]]` tables: the first is the heatmaps' x
    /// axis, the second their y axis. Cell `i + n_x j` has the i-th value of the first axis and
    /// the j-th of the second.
    pub axes: Vec<Axis>,
    /// When a run counts as converged.
    pub converged: Converged,
    /// When a run counts as diverged and is stopped (besides a non-finite state or a plant
    /// fault, which always are).
    #[serde(default)]
    pub diverged: Diverged,
}

/// One parameter and its values: a range (`from`, `to`, `steps`) or a list (`values`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Axis {
    /// The parameter: one of the axis keys listed below (`initial-error[0]`,
    /// `disturbance.scale`, `controller.rfpt.a`, ...).
    pub key: String,
    /// First value of a range.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<f64>,
    /// Last value of a range.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<f64>,
    /// Number of values of a range, both ends included.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u32>,
    /// `linear` (equal differences) or `log` (equal ratios; `from` and `to` of one sign).
    #[serde(default)]
    pub spacing: Spacing,
    /// The values, instead of a range, in the order the axis shows them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<f64>>,
}

/// How a range's values are spaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Spacing {
    /// Equal differences between neighbours.
    #[default]
    Linear,
    /// Equal ratios between neighbours.
    Log,
}

/// The convergence criterion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Converged {
    /// Start t0 of the window the criterion looks at [s]; the ticks at or after it count.
    pub after: f64,
    /// Converged: a completed run whose RMS tracking error over t >= t0 is below this on both
    /// axes [rad, m]. The time to converge is when |e| enters this band on both axes for good.
    pub rms_error: [f64; 2],
}

/// The divergence bound.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Diverged {
    /// Diverged: |e| beyond this on either axis at any tick [rad, m]; the run stops there.
    pub error: [f64; 2],
}

impl Default for Diverged {
    fn default() -> Self {
        Self {
            error: [10.0, 10.0],
        }
    }
}

/// A loaded sweep: the file and its base scenario, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub file: SweepFile,
    /// The base scenario as loaded (validated).
    pub base: Scenario,
    /// Where the sweep file is, for messages.
    pub path: PathBuf,
}

impl Sweep {
    /// Reads a sweep file and its base scenario, and checks both.
    pub fn load(path: &Path) -> Result<Sweep, ScenarioError> {
        let file = path.display().to_string();
        let text = scenario::toml_file::read(path)?;
        let mut sweep = SweepFile::from_toml(&text, &file)?;
        if sweep.name.is_empty() {
            sweep.name = path
                .file_stem()
                .map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
        }
        let base_path = path.parent().unwrap_or(Path::new(".")).join(&sweep.base);
        let base = Scenario::load(&base_path)?;
        Self::new(sweep, base, path)
    }

    /// A sweep from its parts; `path` names it in errors.
    pub fn new(file: SweepFile, base: Scenario, path: &Path) -> Result<Sweep, ScenarioError> {
        let name = path.display().to_string();
        file.check_against(&base, &name)?;
        Ok(Sweep {
            file,
            base,
            path: path.to_path_buf(),
        })
    }

    /// The duration of every cell [s].
    pub fn duration(&self) -> f64 {
        self.file.duration.unwrap_or(self.base.duration)
    }
}

impl SweepFile {
    /// Parses and checks sweep text (without its base scenario); `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<SweepFile, ScenarioError> {
        let sweep: SweepFile = scenario::toml_file::parse(text, file)?;
        let mut v = Validator::new(file);
        sweep.check(&mut v);
        v.first.map_or(Ok(sweep), Err)
    }

    /// The file as TOML, exactly as it would be read back.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a sweep file always serialises")
    }

    /// What each key allows, as the checks apply it, for the documentation.
    pub fn rules() -> Vec<(String, String)> {
        let example = SweepFile {
            name: String::new(),
            description: String::new(),
            base: "base.toml".into(),
            laws: vec![LawName::Rfpt],
            duration: Some(1.0),
            axes: vec![Axis {
                key: "period".into(),
                from: Some(1e-3),
                to: Some(2e-3),
                steps: Some(2),
                spacing: Spacing::Linear,
                values: Some(vec![1e-3]),
            }],
            converged: Converged {
                after: 0.5,
                rms_error: [1.0, 1.0],
            },
            diverged: Diverged::default(),
        };
        let mut v = Validator::new("");
        example.check(&mut v);
        v.distinct_rules()
    }

    /// The values of axis `n`, in order (the file has been checked).
    pub fn values(&self, n: usize) -> Vec<f64> {
        self.axes[n].values()
    }

    fn check(&self, v: &mut Validator) {
        v.rule("laws", "at least one law, each at most once");
        if self.laws.is_empty() {
            v.fail("laws", "is empty; name at least one law".into());
        }
        for (i, law) in self.laws.iter().enumerate() {
            if self.laws[..i].contains(law) {
                v.fail(
                    &format!("laws[{i}]"),
                    format!("`{}` is listed twice", law.as_str()),
                );
            }
        }
        if let Some(d) = self.duration {
            v.positive("duration", d);
        }
        v.rule(
            "axes",
            &format!("1 to {MAX_AXES} axes, each key at most once"),
        );
        if self.axes.is_empty() || self.axes.len() > MAX_AXES {
            v.fail(
                "axes",
                format!(
                    "has {} axes; a sweep has 1 to {MAX_AXES} (the heatmaps' x and y): run one sweep per value of a third parameter",
                    self.axes.len()
                ),
            );
        }
        let mut runs = self.laws.len().max(1);
        for (n, axis) in self.axes.iter().enumerate() {
            axis.check(n, v);
            if self.axes[..n].iter().any(|a| a.key == axis.key) {
                v.fail(
                    &format!("axes[{n}].key"),
                    format!("`{}` is swept twice", axis.key),
                );
            }
            if let Some(key) = axis_key(&axis.key) {
                for law in &self.laws {
                    if !key.affects(*law) {
                        v.fail(
                            &format!("axes[{n}].key"),
                            format!(
                                "`{}` changes nothing for law `{}`: list only the laws it affects",
                                axis.key,
                                law.as_str()
                            ),
                        );
                    }
                }
            }
            runs = runs.saturating_mul(axis.len().max(1));
        }
        v.rule(
            "axes",
            &format!(
                "at most {MAX_SWEEP_RUNS} runs (cells × laws); over {MAX_RUNS}, only in shards (`--shard`)"
            ),
        );
        if runs > MAX_SWEEP_RUNS {
            v.fail(
                "axes",
                format!("asks for {runs} runs (cells × laws); at most {MAX_SWEEP_RUNS}"),
            );
        }
        v.non_negative("converged.after", self.converged.after);
        for i in 0..2 {
            v.positive(
                &format!("converged.rms-error[{i}]"),
                self.converged.rms_error[i],
            );
            v.positive(&format!("diverged.error[{i}]"), self.diverged.error[i]);
        }
        v.rule("converged.after", "less than the duration");
        if let Some(d) = self.duration
            && self.converged.after >= d
        {
            v.fail(
                "converged.after",
                format!(
                    "is {}; must be less than the duration {d} s",
                    self.converged.after
                ),
            );
        }
    }

    /// The checks that need the base scenario.
    fn check_against(&self, base: &Scenario, file: &str) -> Result<(), ScenarioError> {
        let mut v = Validator::new(file);
        self.check(&mut v);
        let duration = self.duration.unwrap_or(base.duration);
        if self.duration.is_none() && self.converged.after >= duration {
            v.fail(
                "converged.after",
                format!(
                    "is {}; must be less than the base scenario's duration {duration} s",
                    self.converged.after
                ),
            );
        }
        for (n, axis) in self.axes.iter().enumerate() {
            if let Some(why) = axis_key(&axis.key).and_then(|k| (k.requires)(base)) {
                v.fail(
                    &format!("axes[{n}].key"),
                    format!("`{}` needs more of the base: {why}", axis.key),
                );
            }
        }
        v.first.map_or(Ok(()), Err)
    }
}

impl Axis {
    /// Number of values.
    pub fn len(&self) -> usize {
        match (&self.values, self.steps) {
            (Some(values), _) => values.len(),
            (None, Some(steps)) => steps as usize,
            (None, None) => 0,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values in order. A range's ends are exactly `from` and `to`, and a linear range
    /// symmetric about 0 has an exact 0 in the middle (odd `steps`).
    pub fn values(&self) -> Vec<f64> {
        if let Some(values) = &self.values {
            return values.clone();
        }
        let (Some(from), Some(to), Some(steps)) = (self.from, self.to, self.steps) else {
            return Vec::new();
        };
        let last = steps.saturating_sub(1).max(1) as f64;
        (0..steps)
            .map(|i| {
                if i == 0 {
                    from
                } else if i + 1 == steps {
                    to
                } else {
                    match self.spacing {
                        // One rounding where the ends are integers or simple decimals: a grid
                        // from -3 to 3 has the values 0.15 and 0.45, not 0.44999999999999996.
                        Spacing::Linear => (from * (last - i as f64) + to * i as f64) / last,
                        // In decades, so a range between powers of ten meets every power
                        // of ten on its way exactly (1e-5 to 1e-1 in 41 steps has 0.001).
                        Spacing::Log => {
                            let decades = (libm::log10(from.abs()) * (last - i as f64)
                                + libm::log10(to.abs()) * i as f64)
                                / last;
                            from.signum() * libm::pow(10.0, decades)
                        }
                    }
                }
            })
            .collect()
    }

    fn check(&self, n: usize, v: &mut Validator) {
        let at = |k: &str| format!("axes[{n}].{k}");
        let known: Vec<&str> = crate::keys::AXIS_KEYS.iter().map(|k| k.name).collect();
        v.rule(&at("key"), "one of the axis keys below");
        if axis_key(&self.key).is_none() {
            v.fail(
                &at("key"),
                format!(
                    "`{}` is not a sweepable key; the keys are: {}",
                    self.key,
                    known.join(", ")
                ),
            );
        }
        v.rule(
            &at("values"),
            &format!("1 to {MAX_STEPS} finite numbers; instead of `from`, `to`, `steps`"),
        );
        v.rule(&at("steps"), &format!("1 to {MAX_STEPS}"));
        v.rule(&at("from"), "finite; with `to` and `steps`");
        v.rule(&at("to"), "finite; with `from` and `steps`");
        v.rule(
            &at("spacing"),
            "`log` needs `from` and `to` non-zero and of one sign",
        );
        let range = self.from.is_some() || self.to.is_some() || self.steps.is_some();
        match (&self.values, range) {
            (Some(_), true) => v.fail(
                &at("values"),
                "is given together with `from`/`to`/`steps`: give a list or a range".into(),
            ),
            (None, false) => v.fail(
                &format!("axes[{n}]"),
                "has neither `values` nor `from`, `to` and `steps`".into(),
            ),
            (Some(values), false) => {
                if values.is_empty() || values.len() > MAX_STEPS {
                    v.fail(
                        &at("values"),
                        format!("has {} values; allowed: 1 to {MAX_STEPS}", values.len()),
                    );
                }
                for (i, x) in values.iter().enumerate() {
                    v.finite(&format!("axes[{n}].values[{i}]"), *x);
                }
            }
            (None, true) => {
                for (k, x) in [("from", self.from), ("to", self.to)] {
                    match x {
                        None => v.fail(
                            &at(k),
                            "is missing: a range needs `from`, `to` and `steps`".into(),
                        ),
                        Some(x) => {
                            v.finite(&at(k), x);
                        }
                    }
                }
                match self.steps {
                    None => v.fail(
                        &at("steps"),
                        "is missing: a range needs `from`, `to` and `steps`".into(),
                    ),
                    Some(s) if s == 0 || s as usize > MAX_STEPS => {
                        v.fail(&at("steps"), format!("is {s}; allowed: 1 to {MAX_STEPS}"))
                    }
                    Some(_) => {}
                }
                if let (Some(a), Some(b)) = (self.from, self.to)
                    && self.spacing == Spacing::Log
                    && !(a != 0.0 && b != 0.0 && a.signum() == b.signum())
                {
                    v.fail(
                        &at("spacing"),
                        format!("is `log` but `from` = {a} and `to` = {b}: both must be non-zero and of one sign"),
                    );
                }
            }
        }
    }
}

/// Collects the first problem and every rule checked (for the documentation).
#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
base = "base.toml"
laws = ["pd", "rfpt"]
duration = 2.0
[[axes]]
key = "initial-error[0]"
from = -1.0
to = 1.0
steps = 5
[[axes]]
key = "initial-error[1]"
values = [0.0, 0.1]
[converged]
after = 1.0
rms-error = [1e-2, 1e-2]
"#;

    fn err(text: &str) -> String {
        SweepFile::from_toml(text, "s.toml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_good_file_parses_with_its_values() {
        let s = SweepFile::from_toml(GOOD, "s.toml").unwrap();
        assert_eq!(s.values(0), [-1.0, -0.5, 0.0, 0.5, 1.0]);
        let grid = Axis {
            from: Some(-3.0),
            to: Some(3.0),
            steps: Some(41),
            ..s.axes[0].clone()
        };
        let v = grid.values();
        assert_eq!((v[20], v[23], v[29]), (0.0, 0.45, 1.35), "{v:?}");
        assert_eq!(s.values(1), [0.0, 0.1]);
        assert_eq!(s.diverged, Diverged::default());
        assert_eq!(SweepFile::from_toml(&s.to_toml(), "rt").unwrap(), s);
    }

    #[test]
    fn log_ranges_end_exactly_at_their_ends() {
        let a = Axis {
            key: "controller.rfpt.a".into(),
            from: Some(1e-4),
            to: Some(1e-2),
            steps: Some(3),
            spacing: Spacing::Log,
            values: None,
        };
        let v = a.values();
        assert_eq!(v, [1e-4, 1e-3, 1e-2]);
        let paper = Axis {
            from: Some(1e-5),
            to: Some(1e-1),
            steps: Some(41),
            ..a
        };
        assert_eq!(paper.values()[20], 1e-3, "the paper's A is a cell");
    }

    #[test]
    fn bad_input_names_the_file_and_the_key() {
        for (edit, key) in [
            (GOOD.replace("steps = 5", "steps = 0"), "axes[0].steps"),
            (
                GOOD.replace("\"initial-error[0]\"", "\"plant.mass\""),
                "axes[0].key",
            ),
            (
                GOOD.replace("\"initial-error[1]\"", "\"initial-error[0]\""),
                "axes[1].key",
            ),
            (
                GOOD.replace("laws = [\"pd\", \"rfpt\"]", "laws = []"),
                "laws",
            ),
            (
                GOOD.replace("laws = [\"pd\", \"rfpt\"]", "laws = [\"pd\", \"pd\"]"),
                "laws[1]",
            ),
            (
                GOOD.replace("after = 1.0", "after = 2.0"),
                "converged.after",
            ),
            (
                GOOD.replace("rms-error = [1e-2, 1e-2]", "rms-error = [1e-2, -1]"),
                "converged.rms-error[1]",
            ),
            (
                GOOD.replace("values = [0.0, 0.1]", "values = [0.0, nan]"),
                "axes[1].values[1]",
            ),
            (
                GOOD.replace("values = [0.0, 0.1]", "values = [0.0]\nsteps = 3"),
                "axes[1].values",
            ),
            (GOOD.replace("to = 1.0\n", ""), "axes[0].to"),
            (
                GOOD.replace("steps = 5", "steps = 5\nspacing = \"log\""),
                "axes[0].spacing",
            ),
            (
                GOOD.replace("\"initial-error[0]\"", "\"controller.rfpt.a\""),
                "axes[0].key",
            ),
        ] {
            let e = err(&edit);
            assert!(e.starts_with("s.toml"), "{e}");
            assert!(e.contains(&format!("`{key}`")), "expected `{key}` in: {e}");
            assert!(!e.contains('\n'), "{e}");
        }
        let e = err(&format!("{GOOD}\nbogus = 1\n"));
        assert!(e.contains("bogus"), "{e}");
        let e = err(&GOOD.replace("[[axes]]\nkey = \"initial-error[1]\"\nvalues = [0.0, 0.1]\n", "[[axes]]\nkey = \"period\"\nvalues = [1e-3]\n[[axes]]\nkey = \"controller.lambda\"\nvalues = [1]\n"));
        assert!(e.contains("`axes`") && e.contains("1 to 2"), "{e}");
    }

    /// Sweep files go through the scenario's loader: the size cap, the UTF-8 check and the
    /// missing-value hint hold for them too.
    #[test]
    fn a_sweep_file_is_read_as_a_scenario_is() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("base.toml"), "").unwrap();
        let load = |name: &str, bytes: &[u8]| {
            let path = dir.path().join(name);
            std::fs::write(&path, bytes).unwrap();
            Sweep::load(&path).unwrap_err().to_string()
        };
        let padding = "# padding\n".repeat(120_000);
        let e = load("big.toml", format!("{GOOD}{padding}").as_bytes());
        assert!(e.contains("big.toml: larger than 1048576 bytes"), "{e}");
        let mut latin1 = GOOD.as_bytes().to_vec();
        latin1.extend(b"# na\xefve\n");
        let e = load("latin1.toml", &latin1);
        assert!(
            e.contains("latin1.toml: cannot read: not UTF-8 text (byte"),
            "{e}"
        );
        let e = load(
            "missing.toml",
            GOOD.replace("after = 1.0", "after =").as_bytes(),
        );
        assert!(
            e.ends_with("missing.toml:14: key `converged.after` has no value after `=`"),
            "{e}"
        );
        std::fs::write(dir.path().join("good.toml"), GOOD).unwrap();
        Sweep::load(&dir.path().join("good.toml")).unwrap();
    }

    #[test]
    fn an_axis_needs_what_it_scales_in_the_base() {
        let base = Scenario {
            disturbance: scenario::Disturbance::NONE,
            ..Scenario::default()
        };
        let text = GOOD.replace("\"initial-error[1]\"", "\"disturbance.scale\"");
        let file = SweepFile::from_toml(&text, "s.toml").unwrap();
        let e = Sweep::new(file, base, Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("axes[1].key") && e.contains("no disturbance"),
            "{e}"
        );
    }
}
