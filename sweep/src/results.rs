//! What a sweep leaves in its output folder, and how shards are merged.
//!
//! * `results.csv`: one row per cell and law. Numbers are written in Rust's shortest form that
//!   reads back to the same bits, so a merge that reads shards' rows loses nothing.
//! * `sweep.toml`: the manifest, the sweep file and its base scenario as run plus the shard,
//!   so `rig sweep merge` needs nothing but the folders.
//! * `report.md`: the table of basin areas per law (written from the parsed `results.csv`, so
//!   a single run and a merge of its shards write the same bytes).
//!
//! No wall-clock time enters any of them.

use std::fmt::Write as _;
use std::path::Path;

use scenario::{LawName, Scenario, ScenarioError};
use serde::{Deserialize, Serialize};

use crate::cell::Row;
pub use crate::csv::*;
use crate::execute::{Grid, Shard};
use crate::keys::axis_key;
pub use crate::merge::merge;
use crate::spec::{Sweep, SweepFile};

pub const RESULTS: &str = "results.csv";
pub const MANIFEST: &str = "sweep.toml";
pub const REPORT: &str = "report.md";

/// The manifest of an output folder: what was run, by which build, and which shard of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Manifest {
    /// `I/N`; `0/1` for a whole sweep.
    pub shard: String,
    /// Cells of the whole sweep.
    pub cells: usize,
    /// The build that computed the rows (the `rig` binary's version and SHA-256): shards of
    /// other builds may differ in their last bits, so a merge takes one build only.
    pub build: String,
    /// The base scenario as run, as TOML.
    pub base_scenario: String,
    /// The sweep file as run.
    pub sweep: SweepFile,
}

impl Manifest {
    pub fn new(sweep: &Sweep, shard: Shard, build: &str) -> Self {
        Self {
            shard: shard.to_string(),
            cells: Grid::of(sweep).cells(),
            build: build.to_string(),
            base_scenario: sweep.base.to_toml(),
            sweep: sweep.file.clone(),
        }
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a manifest always serialises")
    }

    /// Reads a folder's manifest and rebuilds its sweep.
    pub fn load(dir: &Path) -> Result<(Manifest, Sweep, Shard), ScenarioError> {
        let path = dir.join(MANIFEST);
        let file = path.display().to_string();
        let text = scenario::toml_file::read(&path)?;
        let manifest: Manifest = scenario::toml_file::parse(&text, &file)?;
        let invalid = |key: &str, message: String| ScenarioError::Invalid {
            file: file.clone(),
            key: key.to_string(),
            message,
        };
        let shard: Shard = manifest
            .shard
            .parse()
            .map_err(|e: crate::SweepError| invalid("shard", e.to_string()))?;
        let base = Scenario::from_toml(&manifest.base_scenario, &format!("{file} base-scenario"))?;
        // The sweep file's own checks, again: a manifest is input like any other.
        let sweep_file = SweepFile::from_toml(&manifest.sweep.to_toml(), &file)?;
        let sweep = Sweep::new(sweep_file, base, &path)?;
        if Grid::of(&sweep).cells() != manifest.cells {
            return Err(invalid(
                "cells",
                format!(
                    "is {}; the sweep has {} cells",
                    manifest.cells,
                    Grid::of(&sweep).cells()
                ),
            ));
        }
        Ok((manifest, sweep, shard))
    }
}

/// What the report and the heatmaps need of one run (a cell for one law): 24 bytes, so a
/// merge of millions of rows holds little more than that per row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Run {
    pub outcome: Kind,
    /// The law raised its `basin_left` flag (the row has a `basin_left_at`).
    pub basin_left: bool,
    /// log10 of the larger RMS error after t0 over its bound; NaN when the row has none.
    margin: f64,
    /// NaN when the row has none.
    time_to_converge: f64,
}

impl Run {
    pub(crate) fn of(record: &Record, bound: [f64; 2]) -> Self {
        let margin = match (record.number("rms_e1_after"), record.number("rms_e2_after")) {
            (Some(a), Some(b)) => (a / bound[0]).max(b / bound[1]).log10(),
            _ => f64::NAN,
        };
        Self {
            outcome: record.outcome,
            basin_left: record.number("basin_left_at").is_some(),
            margin,
            time_to_converge: record.number("time_to_converge").unwrap_or(f64::NAN),
        }
    }

    /// The heatmap's convergence margin, log10(max_i RMS e_i(t >= t0) / bound_i).
    pub fn margin(&self) -> Option<f64> {
        (!self.margin.is_nan()).then_some(self.margin)
    }

    pub fn time_to_converge(&self) -> Option<f64> {
        (!self.time_to_converge.is_nan()).then_some(self.time_to_converge)
    }
}

/// A sweep's rows as read from `results.csv`: what the report and the figures are drawn from.
#[derive(Debug, Clone)]
pub struct Results {
    pub sweep: Sweep,
    /// The build that computed the rows ([`Manifest::build`]).
    pub build: String,
    pub grid: Grid,
    /// Run `cell × laws + law`, in the order of `results.csv`.
    pub runs: Vec<Run>,
}

impl Results {
    /// The results of a finished whole sweep from its rows (through their CSV lines, as a
    /// merge reads them).
    pub fn of(sweep: &Sweep, rows: &[Row], build: &str) -> Self {
        let bound = sweep.file.converged.rms_error;
        let runs = rows
            .iter()
            .enumerate()
            .map(|(n, row)| {
                let r = record(&sweep.file, &line(row), RESULTS, n + 2)
                    .unwrap_or_else(|e| unreachable!("a line just written reads back: {e}"));
                Run::of(&r, bound)
            })
            .collect();
        Self {
            sweep: sweep.clone(),
            build: build.to_string(),
            grid: Grid::of(sweep),
            runs,
        }
    }

    /// The run of cell `cell` for `law`.
    pub fn get(&self, cell: usize, law: LawName) -> Option<&Run> {
        let laws = &self.sweep.file.laws;
        self.runs
            .get(cell * laws.len() + laws.iter().position(|l| *l == law)?)
    }
}

/// Counts of one law's outcomes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Basin {
    pub cells: usize,
    pub converged: usize,
    pub not_converged: usize,
    pub diverged: usize,
    pub invalid: usize,
    /// Runs in which the law reported leaving its basin; `None` for laws that do not report it.
    pub basin_left: Option<usize>,
    /// Median time to converge over the converged cells [s].
    pub median_time_to_converge: Option<f64>,
}

impl Basin {
    /// Fraction of all cells that converged: the basin's area on the sweep's grid.
    pub fn area(&self) -> f64 {
        self.converged as f64 / self.cells.max(1) as f64
    }
}

impl Results {
    pub fn basin(&self, law: LawName) -> Basin {
        let mut b = Basin::default();
        let mut times = Vec::new();
        let reports = controller::laws::spec(law)
            .diagnostics
            .iter()
            .any(|f| f.name == "basin_left");
        let mut left = 0;
        let laws = &self.sweep.file.laws;
        let Some(at) = laws.iter().position(|l| *l == law) else {
            return b;
        };
        for r in self.runs.iter().skip(at).step_by(laws.len()) {
            b.cells += 1;
            match r.outcome {
                Kind::Converged => b.converged += 1,
                Kind::NotConverged => b.not_converged += 1,
                Kind::Diverged => b.diverged += 1,
                Kind::Invalid => b.invalid += 1,
            }
            if r.outcome == Kind::Converged
                && let Some(t) = r.time_to_converge()
            {
                times.push(t);
            }
            if r.basin_left {
                left += 1;
            }
        }
        times.sort_by(f64::total_cmp);
        b.median_time_to_converge = (!times.is_empty()).then(|| times[times.len() / 2]);
        b.basin_left = reports.then_some(left);
        b
    }

    /// `report.md`: the criterion, the axes, the table of basin areas and the figures.
    pub fn report(&self, figures: &[(LawName, String)], overview: Option<&str>) -> String {
        let s = &self.sweep;
        let f = &s.file;
        let mut out = format!("# Sweep `{}`\n\n", f.name);
        if !f.description.is_empty() {
            out += &f.description;
            out += "\n\n";
        }
        let period = s.base.period;
        let _ = writeln!(
            out,
            "Base scenario `{}` ({}), each cell run for {} s per law as an in-process lockstep \
closed loop of the rig's plant and controller ({} ticks at the base period {} s).\n",
            f.base,
            if s.base.disturbance.is_none() {
                "undisturbed"
            } else {
                "disturbed"
            },
            s.duration(),
            (s.duration() / period).round(),
            period
        );
        out += "Axes:\n\n";
        for (n, axis) in f.axes.iter().enumerate() {
            let values = &self.grid.axes[n];
            let unit = axis_key(&axis.key).map_or("", |k| k.unit);
            let (lo, hi) = (values[0], values[values.len() - 1]);
            let _ = writeln!(
                out,
                "* {} `{}` [{unit}]: {} values from {} to {}{}",
                if n == 0 { "x" } else { "y" },
                axis.key,
                values.len(),
                number(lo),
                number(hi),
                if axis.values.is_none() && axis.spacing == crate::spec::Spacing::Log {
                    ", equal ratios"
                } else {
                    ""
                }
            );
        }
        let c = f.converged;
        let d = f.diverged;
        let _ = writeln!(
            out,
            "\n* **converged**: completed, and the RMS tracking error over t >= {} s below \
{} rad (axis 1) and {} m (axis 2);\n* **not converged**: completed and bounded, but not \
converged;\n* **diverged**: a non-finite state or command, |e| beyond {} rad or {} m, or a \
plant fault; the run stops there;\n* **invalid**: the cell's scenario does not pass the \
scenario's validation (e.g. an RFPT K that does not contract); not run, the reason is in \
`results.csv`.\n",
            number(c.after),
            number(c.rms_error[0]),
            number(c.rms_error[1]),
            number(d.error[0]),
            number(d.error[1]),
        );
        let _ = writeln!(
            out,
            "{} cells × {} laws. The basin area is the fraction of all cells that converged.\n",
            self.grid.cells(),
            f.laws.len()
        );
        out += &self.basin_table();
        out += "\nTime to converge: from when on |e| stayed within the convergence bound on \
both axes, median over the converged cells. RFPT left basin: runs in which the law's \
`basin_left` flag was raised at least once (its iteration nearer the false fixed point -K than \
a_des).\n";
        if overview.is_some() || !figures.is_empty() {
            out += "\n## Figures\n\n";
        }
        if let Some(o) = overview {
            let _ = writeln!(out, "![every law]({o})\n");
        }
        for (law, path) in figures {
            let _ = writeln!(out, "* `{}`: [{path}]({path})", law.as_str());
        }
        out
    }

    /// The table of basin areas per law, as markdown.
    pub fn basin_table(&self) -> String {
        let mut out = String::from(
            "| law | basin area | converged | not converged | diverged | invalid | median time to converge [s] | RFPT left basin |\n|---|---|---|---|---|---|---|---|\n",
        );
        for law in &self.sweep.file.laws {
            let b = self.basin(*law);
            let _ = writeln!(
                out,
                "| {} | {:.3} | {} | {} | {} | {} | {} | {} |",
                law.as_str(),
                b.area(),
                b.converged,
                b.not_converged,
                b.diverged,
                b.invalid,
                b.median_time_to_converge
                    .map_or("-".into(), |t| format!("{t:.3}")),
                b.basin_left.map_or("-".into(), |n| n.to_string()),
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::*;

    #[test]
    fn numbers_read_back_to_the_same_bits() {
        for x in [
            0.0,
            -0.0,
            1.0,
            0.1 + 0.2,
            1e-300,
            -2.5e-5,
            123456.789,
            1e20,
            f64::MIN_POSITIVE,
        ] {
            let back: f64 = number(x).parse().unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{x} -> {}", number(x));
        }
    }

    /// A sweep of three cells and two laws, 50 ticks each.
    fn tiny(duration: f64) -> Sweep {
        let text = format!(
            r#"
base = "base.toml"
laws = ["pd", "sliding-mode"]
duration = {duration}
[[axes]]
key = "initial-error[0]"
values = [-0.1, 0.0, 0.1]
[converged]
after = 0.01
rms-error = [1e-1, 1e-1]
"#
        );
        let file = SweepFile::from_toml(&text, "tiny.toml").unwrap();
        Sweep::new(file, Scenario::default(), Path::new("tiny.toml")).unwrap()
    }

    fn rows(sweep: &Sweep, shard: Shard) -> Vec<Row> {
        let stop = std::sync::atomic::AtomicBool::new(false);
        crate::execute::run(sweep, shard, 1, &crate::Progress::default(), &stop).unwrap()
    }

    /// A shard's folder as `rig sweep --shard` writes it.
    fn shard_dir(root: &Path, name: &str, sweep: &Sweep, shard: Shard, build: &str) -> PathBuf {
        let dir = root.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        let manifest = Manifest::new(sweep, shard, build).to_toml();
        std::fs::write(dir.join(MANIFEST), manifest).unwrap();
        std::fs::write(dir.join(RESULTS), csv(&sweep.file, &rows(sweep, shard))).unwrap();
        dir
    }

    fn merged(dirs: &[PathBuf]) -> Result<(Results, String), String> {
        let mut out = Vec::new();
        let results = merge(dirs, &mut out).map_err(|e| e.to_string())?;
        Ok((results, String::from_utf8(out).unwrap()))
    }

    #[test]
    fn shards_merge_into_the_whole_sweeps_rows() {
        let root = tempfile::tempdir().unwrap();
        let sweep = tiny(0.05);
        let dirs: Vec<PathBuf> = (0..2)
            .map(|index| {
                let shard = Shard { index, count: 2 };
                shard_dir(root.path(), &format!("s{index}"), &sweep, shard, "b1")
            })
            .collect();
        let whole = rows(&sweep, Shard::ALL);
        let (results, text) = merged(&[dirs[1].clone(), dirs[0].clone()]).unwrap();
        assert_eq!(text, csv(&sweep.file, &whole));
        // Debug text, so that the NaN of a run with no time to converge equals itself (f64's
        // Debug is its shortest exact round trip: equal text is equal bits for the others).
        assert_eq!(
            format!("{:?}", results.runs),
            format!("{:?}", Results::of(&sweep, &whole, "b1").runs)
        );
        assert_eq!(results.build, "b1");
        // A shard cut short (its last row lost) is named.
        let cut = std::fs::read_to_string(dirs[1].join(RESULTS)).unwrap();
        let cut = &cut[..cut.trim_end().rfind('\n').unwrap() + 1];
        std::fs::write(dirs[1].join(RESULTS), cut).unwrap();
        let e = merged(&dirs).unwrap_err();
        assert!(e.contains("was shard 1/2 interrupted?"), "{e}");
    }

    #[test]
    fn shards_of_another_build_or_sweep_file_are_refused() {
        let root = tempfile::tempdir().unwrap();
        let sweep = tiny(0.05);
        let zero = shard_dir(
            root.path(),
            "zero",
            &sweep,
            Shard { index: 0, count: 2 },
            "b1",
        );
        let one = Shard { index: 1, count: 2 };
        let build = shard_dir(root.path(), "build", &sweep, one, "b2");
        let e = merged(&[zero.clone(), build]).unwrap_err();
        assert!(
            e.contains("build") && e.contains("`b2`") && e.contains("`b1`"),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
        let other = shard_dir(root.path(), "other", &tiny(0.04), one, "b1");
        let e = merged(&[zero, other]).unwrap_err();
        assert!(
            e.contains("other") && e.contains("is not the sweep of"),
            "{e}"
        );
    }
}
