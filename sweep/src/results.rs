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
use std::path::{Path, PathBuf};

use scenario::{ConfigError, LawName, Scenario};
use serde::{Deserialize, Serialize};

use crate::cell::{Outcome, Row, Stats};
use crate::execute::{Grid, Shard};
use crate::keys::axis_key;
use crate::spec::{Sweep, SweepFile};

pub const RESULTS: &str = "results.csv";
pub const MANIFEST: &str = "sweep.toml";
pub const REPORT: &str = "report.md";

/// A number column of `results.csv`: its name, unit and meaning, and how a run fills it.
#[derive(Debug)]
pub struct Column {
    pub name: &'static str,
    pub unit: &'static str,
    pub meaning: &'static str,
    pub value: fn(&Stats) -> Option<f64>,
}

/// The number columns after `cell`, `law`, the axes, `outcome` and `reason`; empty in an
/// invalid cell's row.
pub const COLUMNS: &[Column] = &[
    Column {
        name: "last_tick",
        unit: "1",
        meaning: "tick of the last state (a diverged run stops early)",
        value: |s| Some(s.last_tick as f64),
    },
    Column {
        name: "rms_e1",
        unit: "rad",
        meaning: "RMS tracking error of axis 1 over every state",
        value: |s| Some(s.rms_error[0]),
    },
    Column {
        name: "rms_e2",
        unit: "m",
        meaning: "RMS tracking error of axis 2 over every state",
        value: |s| Some(s.rms_error[1]),
    },
    Column {
        name: "rms_e1_after",
        unit: "rad",
        meaning: "RMS tracking error of axis 1 over t >= t0 (the criterion)",
        value: |s| s.rms_error_after.map(|r| r[0]),
    },
    Column {
        name: "rms_e2_after",
        unit: "m",
        meaning: "RMS tracking error of axis 2 over t >= t0 (the criterion)",
        value: |s| s.rms_error_after.map(|r| r[1]),
    },
    Column {
        name: "max_e1",
        unit: "rad",
        meaning: "largest |e1|",
        value: |s| Some(s.max_error[0]),
    },
    Column {
        name: "max_e2",
        unit: "m",
        meaning: "largest |e2|",
        value: |s| Some(s.max_error[1]),
    },
    Column {
        name: "max_f1",
        unit: "N m",
        meaning: "largest applied |Q1|",
        value: |s| Some(s.max_force[0]),
    },
    Column {
        name: "max_f2",
        unit: "N",
        meaning: "largest applied |Q2|",
        value: |s| Some(s.max_force[1]),
    },
    Column {
        name: "time_to_converge",
        unit: "s",
        meaning: "from when on |e| stayed within the convergence band on both axes (empty: never, or diverged)",
        value: |s| s.time_to_converge,
    },
    Column {
        name: "diverged_at",
        unit: "s",
        meaning: "when the run diverged (empty: it did not)",
        value: |s| s.diverged_at,
    },
    Column {
        name: "basin_left_at",
        unit: "s",
        meaning: "RFPT: when the iteration first left its basin (the law's `basin_left` flag; empty: never, or a law without the flag)",
        value: |s| s.basin_left_at,
    },
];

/// The header of `results.csv` for a sweep.
pub fn header(sweep: &SweepFile) -> String {
    let mut h = String::from("cell,law");
    for axis in &sweep.axes {
        h.push(',');
        h += &field(&axis.key);
    }
    h += ",outcome,reason";
    for c in COLUMNS {
        h.push(',');
        h += c.name;
    }
    h
}

/// A number as the CSV writes it: the shortest text that parses back to the same bits.
pub fn number(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A CSV field, quoted when it must be.
fn field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// The line of one row (without the newline).
pub fn line(row: &Row) -> String {
    let mut l = format!("{},{}", row.cell, row.law.as_str());
    for x in &row.values {
        l.push(',');
        l += &number(*x);
    }
    let reason = match &row.outcome {
        Outcome::Diverged { reason, .. } => reason.describe(),
        Outcome::Invalid { reason } => reason.clone(),
        _ => String::new(),
    };
    let _ = write!(l, ",{},{}", row.outcome.as_str(), field(&reason));
    for c in COLUMNS {
        l.push(',');
        if let Some(x) = row.stats.as_ref().and_then(c.value) {
            l += &number(x);
        }
    }
    l
}

/// `results.csv` of rows in order.
pub fn csv(sweep: &SweepFile, rows: &[Row]) -> String {
    let mut out = header(sweep);
    out.push('\n');
    for r in rows {
        out += &line(r);
        out.push('\n');
    }
    out
}

/// The outcome column of a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Converged,
    NotConverged,
    Diverged,
    Invalid,
}

impl Kind {
    pub const ALL: [Kind; 4] = [
        Kind::Converged,
        Kind::NotConverged,
        Kind::Diverged,
        Kind::Invalid,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Converged => "converged",
            Kind::NotConverged => "not-converged",
            Kind::Diverged => "diverged",
            Kind::Invalid => "invalid",
        }
    }

    pub fn from_name(name: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.as_str() == name)
    }
}

/// One parsed line of `results.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub cell: usize,
    pub law: LawName,
    pub values: Vec<f64>,
    pub outcome: Kind,
    pub reason: String,
    /// The [`COLUMNS`], in order.
    pub numbers: Vec<Option<f64>>,
}

impl Record {
    pub fn number(&self, name: &str) -> Option<f64> {
        COLUMNS
            .iter()
            .position(|c| c.name == name)
            .and_then(|i| self.numbers[i])
    }

    pub fn converged(&self) -> bool {
        self.outcome == Kind::Converged
    }
}

/// Splits a CSV line into fields (quotes as [`field`] writes them); a field without quotes is
/// borrowed from the line.
fn split(line: &str) -> Vec<std::borrow::Cow<'_, str>> {
    use std::borrow::Cow;
    let mut fields = Vec::new();
    let mut rest = line;
    loop {
        if let Some(quoted) = rest.strip_prefix('"') {
            let mut text = String::new();
            let mut chars = quoted.char_indices().peekable();
            let mut end = quoted.len();
            while let Some((i, c)) = chars.next() {
                if c == '"' {
                    if chars.peek().is_some_and(|(_, c)| *c == '"') {
                        chars.next();
                        text.push('"');
                    } else {
                        end = i + 1;
                        break;
                    }
                } else {
                    text.push(c);
                }
            }
            // What follows the closing quote, up to the next comma, belongs to the field too.
            let after = &quoted[end..];
            let (tail, next) = match after.split_once(',') {
                Some((t, n)) => (t, Some(n)),
                None => (after, None),
            };
            text += tail;
            fields.push(Cow::Owned(text));
            match next {
                Some(n) => rest = n,
                None => return fields,
            }
        } else {
            match rest.split_once(',') {
                Some((f, n)) => {
                    fields.push(Cow::Borrowed(f));
                    rest = n;
                }
                None => {
                    fields.push(Cow::Borrowed(rest));
                    return fields;
                }
            }
        }
    }
}

/// Reads one line of `results.csv` of `sweep`; `file` and `at` (the line number) name it in
/// errors.
pub fn record(sweep: &SweepFile, line: &str, file: &str, at: usize) -> Result<Record, ConfigError> {
    let bad = |message: String| ConfigError::Parse {
        file: file.to_string(),
        line: format!(":{at}"),
        message,
    };
    let axes = sweep.axes.len();
    let width = 4 + axes + COLUMNS.len();
    let f = split(line);
    if f.len() != width {
        return Err(bad(format!("{} fields; expected {width}", f.len())));
    }
    let num = |s: &str| -> Result<Option<f64>, ConfigError> {
        if s.is_empty() {
            return Ok(None);
        }
        s.parse::<f64>()
            .map(Some)
            .map_err(|_| bad(format!("`{s}` is not a number")))
    };
    let cell = f[0]
        .parse()
        .map_err(|_| bad(format!("`{}` is not a cell number", f[0])))?;
    let law = LawName::from_name(&f[1]).ok_or_else(|| bad(format!("`{}` is not a law", f[1])))?;
    let mut values = Vec::with_capacity(axes);
    for s in &f[2..2 + axes] {
        values.push(num(s)?.ok_or_else(|| bad("an axis value is empty".into()))?);
    }
    let outcome = Kind::from_name(&f[2 + axes])
        .ok_or_else(|| bad(format!("`{}` is not an outcome", f[2 + axes])))?;
    let numbers = f[4 + axes..]
        .iter()
        .map(|s| num(s))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Record {
        cell,
        law,
        values,
        outcome,
        reason: f[3 + axes].to_string(),
        numbers,
    })
}

/// The header line of a `results.csv`, checked against the sweep's.
fn check_header(sweep: &SweepFile, first: Option<&str>, file: &str) -> Result<(), ConfigError> {
    let expected = header(sweep);
    match first {
        Some(h) if h == expected => Ok(()),
        other => Err(ConfigError::Parse {
            file: file.to_string(),
            line: ":1".into(),
            message: format!(
                "the header is `{}`; this sweep's is `{expected}`",
                other.unwrap_or("")
            ),
        }),
    }
}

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
    pub fn load(dir: &Path) -> Result<(Manifest, Sweep, Shard), ConfigError> {
        let path = dir.join(MANIFEST);
        let file = path.display().to_string();
        let text = scenario::toml_file::read(&path)?;
        let manifest: Manifest = scenario::toml_file::parse(&text, &file)?;
        let invalid = |key: &str, message: String| ConfigError::Invalid {
            file: file.clone(),
            key: key.to_string(),
            message,
        };
        let shard: Shard = manifest
            .shard
            .parse()
            .map_err(|e: crate::execute::BadShard| invalid("shard", e.to_string()))?;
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
    fn of(record: &Record, bound: [f64; 2]) -> Self {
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

/// Why shards do not merge.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("no folder to merge")]
    Nothing,
    #[error("writing the merged {RESULTS}: {0}")]
    Write(std::io::Error),
}

/// One shard's `results.csv`, read a line at a time.
struct ShardRows {
    file: String,
    lines: std::io::Lines<std::io::BufReader<std::fs::File>>,
    at: usize,
}

impl ShardRows {
    fn open(dir: &Path, sweep: &SweepFile) -> Result<Self, ConfigError> {
        let path = dir.join(RESULTS);
        let file = path.display().to_string();
        let read = |cause| ConfigError::Read {
            file: file.clone(),
            cause,
        };
        let f = scenario::files::open_input(&path).map_err(read)?;
        let mut lines = std::io::BufRead::lines(std::io::BufReader::with_capacity(1 << 16, f));
        let first = lines.next().transpose().map_err(read)?;
        check_header(sweep, first.as_deref(), &file)?;
        Ok(Self { file, lines, at: 1 })
    }

    fn next(&mut self) -> Result<Option<String>, ConfigError> {
        self.at += 1;
        self.lines
            .next()
            .transpose()
            .map_err(|cause| ConfigError::Read {
                file: self.file.clone(),
                cause,
            })
    }
}

/// Merges shard folders into the results of the whole sweep, writing its `results.csv` to
/// `csv` as it goes. Every shard of one sweep, computed by one build, must be there exactly
/// once, and every cell's rows must be present. Streams: the shards' rows are read in cell
/// order, one line at a time from each shard's file, and only a [`Run`] per row is kept.
pub fn merge(dirs: &[PathBuf], csv: &mut dyn std::io::Write) -> Result<Results, MergeError> {
    let mut parts: Vec<(PathBuf, Manifest, Sweep, Shard)> = Vec::new();
    for dir in dirs {
        let (manifest, sweep, shard) = Manifest::load(dir)?;
        parts.push((dir.clone(), manifest, sweep, shard));
    }
    let Some((first_dir, first, sweep, first_shard)) = parts.first().cloned() else {
        return Err(MergeError::Nothing);
    };
    let invalid = |dir: &Path, key: &str, message: String| ConfigError::Invalid {
        file: dir.join(MANIFEST).display().to_string(),
        key: key.to_string(),
        message,
    };
    let count = first_shard.count;
    let mut seen = vec![None::<PathBuf>; count];
    for (dir, manifest, _, shard) in &parts {
        if manifest.sweep != first.sweep || manifest.base_scenario != first.base_scenario {
            return Err(invalid(
                dir,
                "sweep",
                format!(
                    "is not the sweep of {} (a different sweep file or base scenario)",
                    first_dir.display()
                ),
            )
            .into());
        }
        if manifest.build != first.build {
            return Err(invalid(
                dir,
                "build",
                format!(
                    "is `{}`, but {} is `{}`: rerun the shards of other builds with one `rig`",
                    manifest.build,
                    first_dir.display(),
                    first.build
                ),
            )
            .into());
        }
        if shard.count != count {
            return Err(invalid(
                dir,
                "shard",
                format!(
                    "is {shard}, but {} is {first_shard}: all shards of one run share N",
                    first_dir.display()
                ),
            )
            .into());
        }
        if let Some(other) = &seen[shard.index] {
            return Err(invalid(
                dir,
                "shard",
                format!("is {shard}, which {} is too", other.display()),
            )
            .into());
        }
        seen[shard.index] = Some(dir.clone());
    }
    let mut readers = Vec::with_capacity(count);
    for (index, dir) in seen.iter().enumerate() {
        let Some(dir) = dir else {
            return Err(invalid(
                &first_dir,
                "shard",
                format!("shard {index}/{count} of this sweep is not among the folders to merge"),
            )
            .into());
        };
        readers.push(ShardRows::open(dir, &sweep.file)?);
    }
    let grid = Grid::of(&sweep);
    let laws = sweep.file.laws.clone();
    let bound = sweep.file.converged.rms_error;
    let write = |csv: &mut dyn std::io::Write, text: &str| {
        csv.write_all(text.as_bytes())
            .and_then(|()| csv.write_all(b"\n"))
            .map_err(MergeError::Write)
    };
    write(csv, &header(&sweep.file))?;
    let mut runs = Vec::with_capacity(grid.cells() * laws.len());
    for cell in 0..grid.cells() {
        let index = cell % count;
        let shard = Shard { index, count };
        let values = grid.values(cell);
        for law in &laws {
            let rows = &mut readers[index];
            let Some(text) = rows.next()? else {
                return Err(invalid(
                    seen[index].as_deref().unwrap_or(Path::new("?")),
                    "results",
                    format!(
                        "cell {cell} law `{}` is missing from {}: was shard {shard} interrupted?",
                        law.as_str(),
                        rows.file
                    ),
                )
                .into());
            };
            let r = record(&sweep.file, &text, &rows.file, rows.at)?;
            let bad = |message: String| ConfigError::Invalid {
                file: format!("{}:{}", rows.file, rows.at),
                key: format!("cell {}", r.cell),
                message,
            };
            if r.cell != cell || r.law != *law {
                let message = if r.cell >= grid.cells() || !shard.contains(r.cell) {
                    format!("does not belong to shard {shard}")
                } else {
                    format!(
                        "law `{}` comes where cell {cell} law `{}` should: the rows of a shard are in cell order, then the sweep's order of laws, each once",
                        r.law.as_str(),
                        law.as_str()
                    )
                };
                return Err(bad(message).into());
            }
            if r.values != values {
                return Err(bad("has other axis values than the sweep's cell".into()).into());
            }
            write(csv, &text)?;
            runs.push(Run::of(&r, bound));
        }
    }
    for (index, rows) in readers.iter_mut().enumerate() {
        if rows.next()?.is_some() {
            return Err(ConfigError::Invalid {
                file: format!("{}:{}", rows.file, rows.at),
                key: "results".into(),
                message: format!(
                    "has rows beyond the cells of shard {}",
                    Shard { index, count }
                ),
            }
            .into());
        }
    }
    csv.flush().map_err(MergeError::Write)?;
    Ok(Results {
        sweep,
        build: first.build,
        grid,
        runs,
    })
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

    #[test]
    fn fields_with_commas_and_quotes_split_back() {
        let text = "a, \"b\", c";
        let line = format!("1,{},x", field(text));
        assert_eq!(split(&line), ["1", text, "x"]);
    }
}
