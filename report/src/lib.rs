//! hilrig-report: `rig report`. One table row per recording (tracking error, forces, deadline misses), and with
//! `--out` a `report.md` with the same table plus one figure per recording in the spirit of the
//! paper's Figs. 2-10.
//!
//! Everything is computed from what the recording holds: the states, the controller's
//! diagnostics (paired with the states by tick) and the embedded scenario. A file that is not a
//! readable recording is one error line naming the file, never a panic.

mod error;
pub mod figures;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use controller::laws::{self, Field};
use recording::{Recording, channels};
use scenario::{LawName, Scenario};

pub use error::ReportError;

/// The result of the report's functions.
pub type Result<T> = std::result::Result<T, ReportError>;

/// The start-up transient the "settled" columns leave out [s]. RFPT's whole-run RMS is
/// dominated by its first few hundred milliseconds, so both windows are reported.
pub const SETTLE_TIME: f64 = 2.0;

/// `rig report`: the table of `recordings`, and with `out` the report and its figures there;
/// what `rig report` prints.
pub fn run(recordings: &[PathBuf], out: Option<&Path>) -> Result<String> {
    let runs = recordings
        .iter()
        .map(|p| Run::load(p))
        .collect::<Result<Vec<_>>>()?;
    let metrics: Vec<Metrics> = runs.iter().map(Metrics::of).collect();
    let mut said = table(&metrics);
    if let Some(out) = out {
        let written = write(&runs, &metrics, out)?;
        let _ = writeln!(
            said,
            "rig: wrote {} and {} figures",
            written.report.display(),
            written.figures.len()
        );
    }
    Ok(said)
}

/// What [`write`] produced.
#[derive(Debug)]
pub struct Written {
    pub report: PathBuf,
    pub figures: Vec<PathBuf>,
}

/// Writes `out/report.md` and `out/figures/<recording>.png` for every run.
pub fn write(runs: &[Run], metrics: &[Metrics], out: &Path) -> Result<Written> {
    let figures_dir = out.join("figures");
    std::fs::create_dir_all(&figures_dir)
        .map_err(|cause| ReportError::io(format!("creating {}", figures_dir.display()), cause))?;
    let mut figures = Vec::new();
    for run in runs {
        let path = free_path(&figures_dir, &run.stem(), "png", &figures);
        figures::draw(run, &path)?;
        figures.push(path);
    }
    let report = out.join("report.md");
    std::fs::write(&report, markdown(runs, metrics, &figures, out))
        .map_err(|cause| ReportError::io(format!("writing {}", report.display()), cause))?;
    Ok(Written { report, figures })
}

/// `dir/stem.ext`, or `dir/stem-N.ext` if an earlier figure of this report took that name.
fn free_path(dir: &Path, stem: &str, ext: &str, taken: &[PathBuf]) -> PathBuf {
    let first = dir.join(format!("{stem}.{ext}"));
    if !taken.contains(&first) {
        return first;
    }
    (2..)
        .map(|n| dir.join(format!("{stem}-{n}.{ext}")))
        .find(|p| !taken.contains(p))
        .expect("some name is free")
}

/// One diagnostic the law declares, per paired tick.
#[derive(Debug, Clone)]
pub struct LawSeries {
    pub field: &'static Field,
    pub values: Vec<Vec<f64>>,
}

/// One recording, as aligned per-tick series: state k paired with diagnostics k.
#[derive(Debug, Clone)]
pub struct Run {
    pub path: PathBuf,
    pub scenario: Scenario,
    /// Logical time of each paired tick [s].
    pub t: Vec<f64>,
    pub tick: Vec<u64>,
    /// [rad, m]
    pub q: Vec<[f64; 2]>,
    /// [rad/s, m/s]
    pub qd: Vec<[f64; 2]>,
    pub q_nominal: Vec<[f64; 2]>,
    pub qd_nominal: Vec<[f64; 2]>,
    /// The law's declared diagnostics that the report draws, per paired tick.
    pub law_series: Vec<LawSeries>,
    /// Start of the interval each applied force acted over [s] (states 1.. of `/plant/state`).
    pub force_t: Vec<f64>,
    /// Applied force after saturation [N m, N].
    pub force: Vec<[f64; 2]>,
    /// Disturbance applied with each force [N m, N].
    pub disturbance: Vec<[f64; 2]>,
    /// Deadline misses of the whole run (the last state's counter).
    pub missed_commands: u64,
}

impl Run {
    /// Reads a recording; every error names the file.
    pub fn load(path: &Path) -> Result<Self> {
        let rec = Recording::open_only(path, &[channels::STATE, channels::DIAGNOSTICS])?;
        Self::of(&rec)
    }

    pub fn of(rec: &Recording) -> Result<Self> {
        let path = rec.path.clone();
        let scenario = rec.scenario()?;
        let states = rec.states()?;
        let diagnostics = rec.diagnostics()?;
        let Some(last) = states.last() else {
            return Err(ReportError::NoState { path });
        };
        let mut run = Run {
            path: path.clone(),
            missed_commands: last.missed_commands,
            t: Vec::with_capacity(states.len()),
            tick: Vec::with_capacity(states.len()),
            q: Vec::with_capacity(states.len()),
            qd: Vec::with_capacity(states.len()),
            q_nominal: Vec::with_capacity(states.len()),
            qd_nominal: Vec::with_capacity(states.len()),
            law_series: Vec::new(),
            force_t: Vec::with_capacity(states.len()),
            force: Vec::with_capacity(states.len()),
            disturbance: Vec::with_capacity(states.len()),
            scenario,
        };
        run.law_series = laws::spec(run.scenario.controller.law)
            .diagnostics
            .iter()
            .filter(|f| {
                let p = f.plot;
                !f.kind.is_empty() && (p.series || p.axes_phase || p.relaxation.is_some())
            })
            .map(|field| LawSeries {
                field,
                values: Vec::with_capacity(states.len()),
            })
            .collect();
        for s in states.iter().filter(|s| s.tick > 0) {
            run.force_t.push(run.scenario.time_of(s.tick - 1));
            run.force.push(s.force);
            run.disturbance.push(s.disturbance);
        }
        // Both channels are in tick order; a realtime run may lack some of either.
        let mut d = diagnostics.iter().peekable();
        for s in &states {
            while d.next_if(|d| d.tick < s.tick).is_some() {}
            let Some(diag) = d.next_if(|d| d.tick == s.tick) else {
                continue;
            };
            run.t.push(run.scenario.time_of(s.tick));
            run.tick.push(s.tick);
            run.q.push(s.q);
            run.qd.push(s.qd);
            run.q_nominal.push(diag.q_nominal);
            run.qd_nominal.push(diag.qd_nominal);
            for series in &mut run.law_series {
                let Some(values) = diag.values(series.field.name) else {
                    return Err(ReportError::MissingDiagnostic {
                        path,
                        tick: diag.tick,
                        field: series.field.name,
                        law: run.scenario.controller.law.as_str(),
                    });
                };
                series.values.push(values);
            }
        }
        if run.t.is_empty() {
            return Err(ReportError::Unpaired { path });
        }
        Ok(run)
    }

    /// The scenario's name, or the file's stem for a recording of an unnamed scenario.
    pub fn name(&self) -> String {
        if self.scenario.name.is_empty() {
            self.stem()
        } else {
            self.scenario.name.clone()
        }
    }

    pub fn stem(&self) -> String {
        self.path
            .file_stem()
            .map_or("recording".into(), |s| s.to_string_lossy().into_owned())
    }

    pub fn law(&self) -> LawName {
        self.scenario.controller.law
    }

    pub fn disturbed(&self) -> bool {
        !self.scenario.disturbance.is_none()
    }

    /// Tracking error `e = q - q_nominal` of paired tick `i` [rad, m].
    pub fn error(&self, i: usize) -> [f64; 2] {
        let (q, n) = (self.q[i], self.q_nominal[i]);
        [q[0] - n[0], q[1] - n[1]]
    }
}

/// RMS and largest magnitude per axis over a window of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorStats {
    pub rms: [f64; 2],
    pub max_abs: [f64; 2],
    pub samples: usize,
}

impl ErrorStats {
    /// RMS and largest magnitude per axis of a series of errors; `None` for none.
    pub fn of(errors: impl Iterator<Item = [f64; 2]>) -> Option<Self> {
        let (mut sum, mut max, mut n) = ([0.0; 2], [0.0f64; 2], 0usize);
        for e in errors {
            for i in 0..2 {
                sum[i] += e[i] * e[i];
                max[i] = max[i].max(e[i].abs());
            }
            n += 1;
        }
        (n > 0).then(|| Self {
            rms: sum.map(|s| (s / n as f64).sqrt()),
            max_abs: max,
            samples: n,
        })
    }
}

/// The numbers of one table row.
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    pub name: String,
    pub law: LawName,
    pub disturbed: bool,
    /// Tracking error over every paired tick [rad, m].
    pub whole: ErrorStats,
    /// Tracking error over the ticks at or after [`SETTLE_TIME`]; `None` for shorter runs.
    pub settled: Option<ErrorStats>,
    /// Largest applied |force| per axis [N m, N].
    pub max_force: [f64; 2],
    /// Σ |F_k - F_(k-1)| of the applied force per axis [N m, N].
    pub force_variation: [f64; 2],
    pub missed_commands: u64,
}

impl Metrics {
    pub fn of(run: &Run) -> Self {
        let settle_tick = (SETTLE_TIME / run.scenario.period).round() as u64;
        let whole = ErrorStats::of((0..run.t.len()).map(|i| run.error(i)))
            .expect("a run has at least one paired tick");
        let settled = ErrorStats::of(
            (0..run.t.len())
                .filter(|&i| run.tick[i] >= settle_tick)
                .map(|i| run.error(i)),
        );
        let mut max_force = [0.0f64; 2];
        let mut force_variation = [0.0; 2];
        for (k, f) in run.force.iter().enumerate() {
            for i in 0..2 {
                max_force[i] = max_force[i].max(f[i].abs());
                if k > 0 {
                    force_variation[i] += (f[i] - run.force[k - 1][i]).abs();
                }
            }
        }
        Self {
            name: run.name(),
            law: run.law(),
            disturbed: run.disturbed(),
            whole,
            settled,
            max_force,
            force_variation,
            missed_commands: run.missed_commands,
        }
    }
}

/// Column headers of the table; [`row`] fills them in the same order.
pub const COLUMNS: [&str; 10] = [
    "scenario",
    "law",
    "disturbed",
    "RMS e (whole run)",
    "max abs e (whole run)",
    "RMS e (t >= 2 s)",
    "max abs e (t >= 2 s)",
    "max abs F (/plant/state)",
    "total variation of F (/plant/state)",
    "deadline misses",
];

fn pair(x: [f64; 2]) -> String {
    format!("{:.3e}, {:.3e}", x[0], x[1])
}

fn row(m: &Metrics) -> [String; 10] {
    let settled =
        |f: fn(&ErrorStats) -> [f64; 2]| m.settled.as_ref().map_or("-".into(), |s| pair(f(s)));
    [
        m.name.clone(),
        m.law.as_str().to_string(),
        if m.disturbed { "yes" } else { "no" }.to_string(),
        pair(m.whole.rms),
        pair(m.whole.max_abs),
        settled(|s| s.rms),
        settled(|s| s.max_abs),
        pair(m.max_force),
        pair(m.force_variation),
        m.missed_commands.to_string(),
    ]
}

/// The table as aligned markdown: a header, the separator, one row per recording.
pub fn table(metrics: &[Metrics]) -> String {
    let rows: Vec<[String; 10]> = metrics.iter().map(row).collect();
    aligned(COLUMNS, &rows)
}

/// A table as aligned markdown: the header `columns`, the separator, then `rows`.
pub fn aligned<const N: usize>(columns: [&str; N], rows: &[[String; N]]) -> String {
    let mut width = columns.map(|c| c.chars().count());
    for r in rows {
        for (w, cell) in width.iter_mut().zip(r) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let line = |cells: &[String]| {
        let mut s = String::from("|");
        for (cell, w) in cells.iter().zip(width) {
            let _ = write!(s, " {cell:<w$} |");
        }
        s.push('\n');
        s
    };
    let mut out = line(&columns.map(String::from));
    out += &line(&width.map(|w| "-".repeat(w)));
    for r in rows {
        out += &line(r);
    }
    out
}

fn markdown(runs: &[Run], metrics: &[Metrics], figures: &[PathBuf], out: &Path) -> String {
    let mut s = String::from("# hilrig report\n\n");
    s += &table(metrics);
    s += "\n";
    s += "Every pair of numbers is `axis 1, axis 2`: the wheel angle `q1` and the radial position \
of the mass `q2`.\n\n";
    s += "* `e = q - q_nominal`, the tracking error, in rad (axis 1) and m (axis 2), from \
`/plant/state` paired by tick with `/controller/diagnostics`. RMS and max abs over every tick \
(`whole run`) and over the ticks at or after 2 s (`t >= 2 s`), which leaves out the start-up \
transient.\n";
    s += "* `F`, the generalised force the plant applied (after any saturation), as recorded on \
`/plant/state`, in N m (axis 1) and N (axis 2). Total variation is the sum of \
`|F_k - F_(k-1)|` over the run, in the same units: a measure of chattering.\n";
    s += "* Deadline misses: commands that missed their deadline (the plant held the previous \
one), from the last state's counter; always 0 in lockstep.\n\n";
    s += "## Figures\n\n";
    for (run, fig) in runs.iter().zip(figures) {
        let rel = fig.strip_prefix(out).unwrap_or(fig);
        let _ = writeln!(
            s,
            "### {}\n\n{}\n\n![{}]({})\n",
            run.name(),
            if run.scenario.description.is_empty() {
                format!("Recording `{}`.", run.path.display())
            } else {
                run.scenario.description.clone()
            },
            run.name(),
            rel.display()
        );
    }
    s
}
