//! `rig soak`: a long realtime run of `rig run` (the three processes, recording included),
//! watched while it runs. Each window (a minute by default) gives one row: the RSS of each
//! process, the deadline misses and late commands, the period error and the state-to-command
//! latency, how far the plant's deadlines drifted from `start + k × period` on
//! `CLOCK_MONOTONIC`, the recording's size and the load average. At the end, a verdict: memory
//! that does not grow, deadlines that do not drift, misses that do not grow with time.
//!
//! Nothing is measured twice: the timing is what the rig records anyway (`/rig/timing`, the
//! plant's miss and late counters in `/plant/state`), read from the recording while it is
//! written. [`Tail`] hands the checked reader of [`recording::stream`] only the records that are
//! complete on disk: the recorder closes a chunk every second of logical time, so a window's
//! row comes a second or two after its last tick.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, Read};
use std::ops::ControlFlow;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use recording::TimingRecord;
use recording::stream::{Item, ReadOptions, Reader};
use scenario::{Mode, Scenario};
use serde::{Deserialize, Serialize};

use crate::BenchError;
use crate::stats::Percentiles;

/// `rig soak`'s options.
#[derive(Debug, Clone, clap::Args)]
pub struct SoakArgs {
    /// Scenario file (TOML), run in realtime. Without it, `rig run`'s default
    /// (`configs/paper/rfpt-disturbed.toml`).
    pub config: Option<PathBuf>,
    /// Length of the run [s].
    #[arg(long, value_name = "SECONDS", value_parser = runtime::cli::seconds, default_value = "3600")]
    pub duration: f64,
    /// One row per this many seconds of the run [s].
    #[arg(long, value_name = "SECONDS", value_parser = runtime::cli::seconds, default_value = "60")]
    pub every: f64,
    /// Folder for the recording and `rig run`'s output, kept after the run. Without it, a
    /// temporary folder, removed at the end (a realtime hour records about 1.5 GB).
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
    /// Namespace of the rig's topics; default `soak-<pid>`.
    #[arg(long)]
    pub namespace: Option<String>,
    /// Also write the rows and the verdict as JSON to FILE (replaced if it exists).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// How much the second half's miss fraction may exceed twice the first half's [% of
    /// ticks]. One long wake-up (this machine has seen 160 ms) is 160 misses at once: in a
    /// short run that is a large fraction, so a short check wants a wider margin.
    #[arg(long, value_name = "PERCENT", value_parser = percent, default_value_t = 100.0 * MISS_FRACTION_SLACK)]
    pub miss_slack: f64,
}

/// A percentage from 0 to 100.
fn percent(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(p) if (0.0..=100.0).contains(&p) => Ok(p),
        _ => Err(format!("`{text}` is not a percentage from 0 to 100")),
    }
}

/// The processes of the rig, in the order of a row's RSS columns.
pub const PROCESSES: [&str; 3] = ["rig-plant", "rig-controller", "rig-recorder"];

/// What the recording says about one window of ticks.
#[derive(Debug, Clone, Serialize)]
pub struct Window {
    pub index: u64,
    pub first_tick: u64,
    pub last_tick: u64,
    /// Logical time at the window's end [s].
    pub t_end_s: f64,
    pub states: u64,
    /// Deadline misses and late commands in the window (the plant's counters).
    pub misses: u64,
    pub late: u64,
    /// State publication minus its deadline.
    pub period_error: Percentiles,
    /// State publication to command publication.
    pub state_to_command: Percentiles,
    /// The largest |deadline(k) - deadline(k0) - (k - k0) × period| of the window, k0 the
    /// first tick with a command [ns]: the plant's deadlines against `CLOCK_MONOTONIC`.
    pub deadline_drift_ns: i64,
}

/// What was sampled when a window's row was made (for the windows read after the run, the
/// last sample taken while the three processes ran).
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    /// Since the run started [s].
    pub wall_s: f64,
    /// VmRSS of each of [`PROCESSES`] [kB]; 0 for one that has gone.
    pub rss_kb: [u64; 3],
    pub recording_bytes: u64,
    pub load: [f64; 3],
}

#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub window: Window,
    pub sample: Sample,
}

/// Windows of a tick stream: fed the plant's states and the timing records in file order,
/// hands out each window once a state [`LAG_TICKS`] past its end was seen (the commands of its
/// last ticks are in the file by then), or at the end.
#[derive(Debug)]
pub struct Windows {
    ticks: u64,
    period_ns: i64,
    open: BTreeMap<u64, Acc>,
    /// The first timing record's deadline minus its tick's share of the schedule [ns].
    origin: Option<i64>,
    /// The plant's counters at the end of the last window handed out.
    counted: (u64, u64),
}

/// States past a window's end before it is handed out.
pub const LAG_TICKS: u64 = 1000;

#[derive(Debug, Default)]
struct Acc {
    first_tick: u64,
    last_tick: u64,
    states: u64,
    counters: (u64, u64),
    period: Vec<i64>,
    latency: Vec<i64>,
    drift: i64,
}

/// The plant's counters of a recorded state.
#[derive(Debug, Deserialize)]
struct Counters {
    tick: u64,
    missed_commands: u64,
    late_commands: u64,
}

impl Windows {
    /// Windows of `ticks` ticks of `period_ns`.
    pub fn new(ticks: u64, period_ns: u64) -> Self {
        Self {
            ticks: ticks.max(1),
            period_ns: period_ns as i64,
            open: BTreeMap::new(),
            origin: None,
            counted: (0, 0),
        }
    }

    /// Window m holds ticks m×n+1 to (m+1)×n (window 0 also tick 0), so that the final state
    /// of a run whose duration is a multiple of the window's closes the last window.
    fn index(&self, tick: u64) -> u64 {
        tick.saturating_sub(1) / self.ticks
    }

    fn acc(&mut self, tick: u64) -> &mut Acc {
        let index = self.index(tick);
        self.open.entry(index).or_insert_with(|| Acc {
            first_tick: tick,
            last_tick: tick,
            ..Acc::default()
        })
    }

    /// A state with the plant's miss and late counters so far; the windows it completes.
    pub fn state(&mut self, tick: u64, missed: u64, late: u64) -> Vec<Window> {
        let acc = self.acc(tick);
        acc.first_tick = acc.first_tick.min(tick);
        acc.last_tick = acc.last_tick.max(tick);
        acc.states += 1;
        acc.counters = (acc.counters.0.max(missed), acc.counters.1.max(late));
        let done = self.index(tick.saturating_sub(LAG_TICKS));
        let mut out = Vec::new();
        while let Some((&index, _)) = self.open.first_key_value() {
            if index >= done {
                break;
            }
            out.push(self.close(index));
        }
        out
    }

    /// A timing record (one per command). One of a window already handed out is dropped.
    pub fn timing(&mut self, t: &TimingRecord) {
        let scheduled = t.state_published_ns - t.period_error_ns;
        let share = self.period_ns.saturating_mul(t.tick as i64);
        let origin = *self.origin.get_or_insert(scheduled - share);
        let drift = (scheduled - share - origin).abs();
        if self
            .open
            .first_key_value()
            .is_some_and(|(&i, _)| self.index(t.tick) < i)
        {
            return;
        }
        let acc = self.acc(t.tick);
        acc.period.push(t.period_error_ns);
        acc.latency.push(t.state_to_command_ns);
        acc.drift = acc.drift.max(drift);
    }

    /// Every window still open, at the end of the recording.
    pub fn finish(&mut self) -> Vec<Window> {
        let open: Vec<u64> = self.open.keys().copied().collect();
        open.into_iter().map(|i| self.close(i)).collect()
    }

    fn close(&mut self, index: u64) -> Window {
        let mut acc = self.open.remove(&index).unwrap_or_default();
        let counters = (
            acc.counters.0.max(self.counted.0),
            acc.counters.1.max(self.counted.1),
        );
        let window = Window {
            index,
            first_tick: acc.first_tick,
            last_tick: acc.last_tick,
            t_end_s: (acc.last_tick as i64 * self.period_ns) as f64 * 1e-9,
            states: acc.states,
            misses: counters.0 - self.counted.0,
            late: counters.1 - self.counted.1,
            period_error: Percentiles::of_ns(&mut acc.period),
            state_to_command: Percentiles::of_ns(&mut acc.latency),
            deadline_drift_ns: acc.drift,
        };
        self.counted = counters;
        window
    }

    /// Feeds one record of the recording.
    fn item(&mut self, item: Item<'_>) -> Result<Vec<Window>, serde_json::Error> {
        match item {
            Item::Message { topic, data, .. } if topic == recording::channels::STATE => {
                let c: Counters = serde_json::from_slice(data)?;
                Ok(self.state(c.tick, c.missed_commands, c.late_commands))
            }
            Item::Message { topic, data, .. } if topic == recording::channels::TIMING => {
                self.timing(&serde_json::from_slice(data)?);
                Ok(Vec::new())
            }
            _ => Ok(Vec::new()),
        }
    }
}

/// A recording that is still being written, read only as far as its records are complete: the
/// chunk the writer has open (whose header says length `u64::MAX` until it is closed) and a
/// record cut by the end of the file wait until they are complete. Once `done` is set (the
/// writer has closed the file), everything is read to the end.
#[derive(Debug)]
pub struct Tail {
    file: File,
    done: Arc<AtomicBool>,
    /// Next byte handed out, the end of the complete records, where the scan goes on.
    at: u64,
    complete: u64,
    scan: u64,
    poll: Duration,
}

const MAGIC_LEN: u64 = 8;

impl Tail {
    pub fn new(file: File, done: Arc<AtomicBool>) -> Self {
        Self {
            file,
            done,
            at: 0,
            complete: 0,
            scan: 0,
            poll: Duration::from_millis(100),
        }
    }

    /// Bytes known to be final so far.
    pub fn complete(&self) -> u64 {
        self.complete
    }

    /// Moves [`Self::complete`] over the records now complete; whether it moved.
    pub fn scan(&mut self) -> io::Result<bool> {
        let len = self.file.metadata()?.len();
        let before = self.complete;
        if self.scan == 0 {
            if len < MAGIC_LEN {
                return Ok(false);
            }
            self.scan = MAGIC_LEN;
            self.complete = MAGIC_LEN;
        }
        let mut head = [0u8; 9];
        while self.scan + 9 <= len {
            self.file.read_exact_at(&mut head, self.scan)?;
            let length = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
            if head[0] == mcap::records::op::CHUNK && length == u64::MAX {
                break;
            }
            match (self.scan + 9).checked_add(length) {
                Some(end) if end <= len => {
                    self.scan = end;
                    self.complete = end;
                }
                _ => break,
            }
        }
        Ok(self.complete > before)
    }
}

impl Read for Tail {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            if self.at < self.complete {
                let n = buf.len().min((self.complete - self.at) as usize);
                let got = self.file.read_at(&mut buf[..n], self.at)?;
                self.at += got as u64;
                return Ok(got);
            }
            // Read before the length: a writer done by then has written everything.
            if self.done.load(Ordering::Acquire) {
                let len = self.file.metadata()?.len();
                if len > self.complete {
                    self.complete = len;
                    continue;
                }
                return Ok(0);
            }
            if !self.scan()? {
                std::thread::sleep(self.poll);
            }
        }
    }
}

/// Reads `path` through a [`Tail`] into [`Windows`], sending each window as it completes.
pub fn watch(
    path: &Path,
    done: Arc<AtomicBool>,
    windows: &mut Windows,
    send: &mut dyn FnMut(Window),
) -> Result<(), BenchError> {
    let file = File::open(path).map_err(|e| BenchError::io(&path.display().to_string(), e))?;
    let mut reader = Reader::new(Tail::new(file, done), path, &ReadOptions::default());
    let mut bad = None;
    let read = reader.read_to_end(|item| match windows.item(item) {
        Ok(ws) => {
            ws.into_iter().for_each(&mut *send);
            ControlFlow::Continue(())
        }
        Err(e) => {
            bad = Some(e);
            ControlFlow::Break(())
        }
    });
    if let Some(e) = bad {
        return Err(BenchError::Failed(format!(
            "{}: a message that is not the rig's: {e}",
            path.display()
        )));
    }
    read.map_err(|e| BenchError::Failed(e.to_string()))?;
    windows.finish().into_iter().for_each(send);
    Ok(())
}

/// The verdict over the rows.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// Per process: RSS growth from the first row to the last [kB], and what is allowed.
    pub memory: Vec<(&'static str, i64, i64)>,
    /// The largest deadline drift of the run [ns], and what is allowed.
    pub deadline_drift_ns: (i64, i64),
    /// Misses and ticks in the first and the second half of the rows.
    pub misses_halves: [(u64, u64); 2],
    /// The margin of the misses' criterion (a fraction of the ticks).
    pub miss_slack: f64,
    pub holds: bool,
}

/// RSS growth allowed in a run: a fixed [`GROWTH_SLACK_KB`] (allocator arenas, pages touched
/// once) and [`GROWTH_PER_HOUR_KB`] per hour. The recorder's summary keeps a chunk index per
/// second of recording, about 1 MB an hour (see `recording::writer`); a recorder that kept 1
/// byte per tick would grow 3.6 MB an hour.
pub const GROWTH_SLACK_KB: i64 = 1024;
pub const GROWTH_PER_HOUR_KB: i64 = 2048;
/// Deadlines are `start + k × period` in whole ns: no drift at all is allowed.
pub const DRIFT_ALLOWED_NS: i64 = 0;
/// The second half's miss fraction may be at most twice the first half's plus this, by
/// default (`--miss-slack`).
pub const MISS_FRACTION_SLACK: f64 = 1e-3;

impl Verdict {
    pub fn of(rows: &[Row], miss_slack: f64) -> Self {
        let (first, last) = match (rows.first(), rows.last()) {
            (Some(a), Some(b)) => (a, b),
            _ => {
                return Self {
                    memory: Vec::new(),
                    deadline_drift_ns: (0, DRIFT_ALLOWED_NS),
                    misses_halves: [(0, 0); 2],
                    miss_slack,
                    holds: false,
                };
            }
        };
        let hours = (last.sample.wall_s - first.sample.wall_s).max(0.0) / 3600.0;
        let allowed = GROWTH_SLACK_KB + (GROWTH_PER_HOUR_KB as f64 * hours).ceil() as i64;
        let memory: Vec<_> = PROCESSES
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let growth = last.sample.rss_kb[i] as i64 - first.sample.rss_kb[i] as i64;
                (*name, growth, allowed)
            })
            .collect();
        let drift = rows
            .iter()
            .map(|r| r.window.deadline_drift_ns)
            .max()
            .unwrap_or(0);
        let half = rows.len().div_ceil(2);
        let sum = |rs: &[Row]| {
            rs.iter().fold((0, 0), |(m, t), r| {
                (m + r.window.misses, t + r.window.states)
            })
        };
        let halves = [sum(&rows[..half]), sum(&rows[half..])];
        let fraction = |(m, t): (u64, u64)| m as f64 / t.max(1) as f64;
        let misses_hold =
            rows.len() < 2 || fraction(halves[1]) <= 2.0 * fraction(halves[0]) + miss_slack;
        let holds =
            memory.iter().all(|(_, g, a)| g <= a) && drift <= DRIFT_ALLOWED_NS && misses_hold;
        Self {
            memory,
            deadline_drift_ns: (drift, DRIFT_ALLOWED_NS),
            misses_halves: halves,
            miss_slack,
            holds,
        }
    }

    /// One line per criterion.
    pub fn lines(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .memory
            .iter()
            .map(|(name, growth, allowed)| {
                format!(
                    "{} memory: {name} grew {growth} kB from the first row to the last (allowed {allowed})",
                    ok(growth <= allowed)
                )
            })
            .collect();
        let (drift, allowed) = self.deadline_drift_ns;
        out.push(format!(
            "{} deadlines: at most {drift} ns from start + k x period on CLOCK_MONOTONIC (allowed {allowed})",
            ok(drift <= allowed)
        ));
        let [(m0, t0), (m1, t1)] = self.misses_halves;
        let f = |m: u64, t: u64| 100.0 * m as f64 / t.max(1) as f64;
        out.push(format!(
            "{} misses: {m0} in the first half ({:.3} % of {t0} ticks), {m1} in the second ({:.3} % of {t1}; allowed 2 x the first + {:.1} %)",
            ok(t1 == 0 || f(m1, t1) <= 2.0 * f(m0, t0) + 100.0 * self.miss_slack),
            f(m0, t0),
            f(m1, t1),
            100.0 * self.miss_slack,
        ));
        out.push(format!(
            "verdict: {}",
            if self.holds {
                "no growth in memory, no drift of the deadlines, misses that do not grow"
            } else {
                "FAILED"
            }
        ));
        out
    }
}

fn ok(holds: bool) -> &'static str {
    if holds { "ok  " } else { "FAIL" }
}

/// The table's header (Markdown).
pub fn header() -> String {
    "| t [s] | RSS plant / controller / recorder [MiB] | misses | late | period error p50 / p99 [µs] | latency p99 [µs] | drift [ns] | recording [MB] | load 1 min |\n\
     |---|---|---|---|---|---|---|---|---|"
        .to_string()
}

impl Row {
    /// The row (Markdown).
    pub fn line(&self) -> String {
        let w = &self.window;
        let s = &self.sample;
        let mb = |kb: u64| kb as f64 / 1024.0;
        format!(
            "| {:.0} | {:.1} / {:.1} / {:.1} | {} | {} | {:.1} / {:.0} | {:.0} | {} | {:.0} | {:.2} |",
            w.t_end_s,
            mb(s.rss_kb[0]),
            mb(s.rss_kb[1]),
            mb(s.rss_kb[2]),
            w.misses,
            w.late,
            w.period_error.p50_us,
            w.period_error.p99_us,
            w.state_to_command.p99_us,
            w.deadline_drift_ns,
            s.recording_bytes as f64 / 1e6,
            s.load[0],
        )
    }
}

/// The run's rows and verdict.
#[derive(Debug, Serialize)]
pub struct Soak {
    pub command: String,
    pub rows: Vec<Row>,
    pub verdict: Verdict,
    /// `rig run`'s last lines.
    pub run_said: Vec<String>,
}

/// Runs the soak: `rig` is the `rig` binary; `say` gets the header, each row as it comes, and
/// `rig run`'s own lines at the end.
pub fn run(args: &SoakArgs, rig: &Path, say: &mut dyn FnMut(&str)) -> Result<Soak, BenchError> {
    let mut scenario = match &args.config {
        Some(path) => Scenario::load(path)?,
        None => Scenario::from_toml(crate::SCENARIO, "<embedded rfpt-disturbed.toml>")?,
    };
    scenario.mode = Mode::Realtime;
    scenario.duration = args.duration;
    scenario.validate("rig soak")?;

    let temp;
    let dir = match &args.dir {
        Some(d) => {
            std::fs::create_dir_all(d)
                .map_err(|e| BenchError::io(&format!("creating {}", d.display()), e))?;
            d.clone()
        }
        None => {
            temp = crate::roundtrip::TempDir::new("soak")?;
            temp.0.clone()
        }
    };
    let namespace = match &args.namespace {
        Some(n) => bus::Namespace::new(n)?,
        None => bus::Namespace::new(&format!("soak-{}", std::process::id()))?,
    };
    let config = dir.join("soak.toml");
    let recording = dir.join("soak.mcap");
    let log = dir.join("rig-run.log");
    std::fs::write(&config, scenario.to_toml())
        .map_err(|e| BenchError::io("writing the scenario", e))?;
    let _ = std::fs::remove_file(&recording);
    let log_file = File::create(&log).map_err(|e| BenchError::io("creating the log", e))?;
    let mut cmd = Command::new(rig);
    cmd.arg("run")
        .arg(&config)
        .arg(format!("--namespace={namespace}"))
        .arg("--output")
        .arg(&recording)
        .stdin(Stdio::null())
        .stdout(
            log_file
                .try_clone()
                .map_err(|e| BenchError::io("the log", e))?,
        )
        .stderr(log_file);
    let command = format!(
        "rig run {} --namespace={namespace} --output {}",
        config.display(),
        recording.display()
    );
    let started = Instant::now();
    let mut child = cmd
        .spawn()
        .map_err(|e| BenchError::io("starting rig run", e))?;
    let done = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel();
    let watcher = {
        let done = done.clone();
        let recording = recording.clone();
        let ticks = (args.every / scenario.period).round() as u64;
        let period_ns = (scenario.period * 1e9).round() as u64;
        std::thread::spawn(move || {
            // The recorder creates the file once its peers are there.
            while !recording.exists() && !done.load(Ordering::Acquire) {
                std::thread::sleep(Duration::from_millis(50));
            }
            let mut windows = Windows::new(ticks, period_ns);
            watch(&recording, done, &mut windows, &mut |w| {
                let _ = tx.send(w);
            })
        })
    };
    say(&header());
    let mut rows = Vec::new();
    let mut pids: [Option<u32>; 3] = [None; 3];
    let mut status: Option<ExitStatus> = None;
    let mut alive: Option<Sample> = None;
    loop {
        let got = rx.recv_timeout(Duration::from_millis(200));
        if status.is_none() {
            if pids.iter().any(Option::is_none) {
                pids = children(child.id());
            }
            let sample = Sample {
                wall_s: started.elapsed().as_secs_f64(),
                rss_kb: pids.map(|p| p.map_or(0, rss_kb)),
                recording_bytes: std::fs::metadata(&recording).map_or(0, |m| m.len()),
                load: crate::machine::load(),
            };
            if sample.rss_kb.iter().all(|kb| *kb > 0) {
                alive = Some(sample);
            }
        }
        match got {
            Ok(window) => {
                let sample = alive.clone().unwrap_or(Sample {
                    wall_s: started.elapsed().as_secs_f64(),
                    rss_kb: [0; 3],
                    recording_bytes: 0,
                    load: crate::machine::load(),
                });
                let row = Row { window, sample };
                say(&row.line());
                rows.push(row);
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if status.is_none() {
                    status = child
                        .try_wait()
                        .map_err(|e| BenchError::io("waiting for rig run", e))?;
                    if status.is_some() {
                        done.store(true, Ordering::Release);
                    }
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    let status = match status {
        Some(s) => s,
        None => child
            .wait()
            .map_err(|e| BenchError::io("waiting for rig run", e))?,
    };
    let watched = watcher
        .join()
        .map_err(|_| BenchError::Failed("the recording's reader panicked".into()))?;
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    let run_said: Vec<String> = text.lines().map(str::to_string).collect();
    if !status.success() {
        return Err(BenchError::Failed(format!(
            "rig run failed ({status}): {}",
            run_said.last().map_or("", String::as_str)
        )));
    }
    watched?;
    let verdict = Verdict::of(&rows, args.miss_slack / 100.0);
    Ok(Soak {
        command,
        rows,
        verdict,
        run_said,
    })
}

/// The rig's processes among the children of `parent`, in [`PROCESSES`] order.
fn children(parent: u32) -> [Option<u32>; 3] {
    let mut found = [None; 3];
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return found;
    };
    for entry in entries.flatten() {
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u32>().ok())
        else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // `pid (comm) state ppid ...`; comm may hold spaces and parentheses.
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let comm = &stat[open + 1..close];
        let ppid = stat[close + 1..]
            .split_whitespace()
            .nth(1)
            .and_then(|s| s.parse::<u32>().ok());
        if ppid == Some(parent)
            && let Some(i) = PROCESSES.iter().position(|p| *p == comm)
        {
            found[i] = Some(pid);
        }
    }
    found
}

/// VmRSS of `pid` [kB]; 0 when it has gone.
fn rss_kb(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmRSS:"))
                .and_then(|v| v.split_whitespace().next()?.parse().ok())
        })
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::wire::{CommandV3, PlantStateV2};
    use recording::RecordingWriter;
    use recording::channels::Sample as Wire;

    const PERIOD_NS: u64 = 1_000_000;
    const START_NS: u64 = 5_000_000_000;

    /// Writes tick `k` of a realtime run: a miss every 7th tick from tick 1500 on (no command
    /// then), each deadline `START_NS + k × period`, shifted by `shift_ns` from `shift_from` on,
    /// published 3 µs late, answered 20 µs later.
    fn tick<W: std::io::Write + std::io::Seek>(
        w: &mut RecordingWriter<W>,
        k: u64,
        shift: Option<(u64, u64)>,
    ) {
        let missed = if k >= 1500 { (k - 1500) / 7 + 1 } else { 0 };
        let scheduled =
            START_NS + k * PERIOD_NS + shift.filter(|(from, _)| k >= *from).map_or(0, |(_, by)| by);
        let state = PlantStateV2 {
            tick: k,
            missed_commands: missed,
            late_commands: missed / 2,
            published_ns: scheduled + 3_000,
            scheduled_ns: scheduled,
            ..PlantStateV2::ZERO
        };
        w.write_sample(&Wire::State(state)).unwrap();
        if k < 1500 || !(k - 1500).is_multiple_of(7) {
            let mut c = CommandV3::at(k, [0.5, -0.5]);
            c.state_published_ns = state.published_ns;
            c.state_scheduled_ns = scheduled;
            c.published_ns = state.published_ns + 20_000;
            w.write_sample(&Wire::Command(c)).unwrap();
        }
    }

    fn scenario() -> Scenario {
        let mut s = Scenario::from_toml(crate::SCENARIO, "soak test").unwrap();
        s.mode = Mode::Realtime;
        s
    }

    fn windows_of(ticks: u64, shift: Option<(u64, u64)>) -> Vec<Window> {
        let dir = crate::roundtrip::TempDir::new("soak-windows").unwrap();
        let path = dir.0.join("w.mcap");
        let mut w = RecordingWriter::create(&path, &scenario(), &BTreeMap::new()).unwrap();
        for k in 0..=ticks {
            tick(&mut w, k, shift);
        }
        w.finish().unwrap();
        let mut windows = Windows::new(1000, PERIOD_NS);
        let mut out = Vec::new();
        watch(
            &path,
            Arc::new(AtomicBool::new(true)),
            &mut windows,
            &mut |w| out.push(w),
        )
        .unwrap();
        out
    }

    /// Each window holds its thousand ticks (the final state closes the last one), its own
    /// misses, the plant's period error and the latency; deadlines on schedule do not drift,
    /// and a deadline 1 µs off from tick 2400 on is found in that window and the next.
    #[test]
    fn windows_count_their_own_misses_and_find_a_drifting_deadline() {
        let ws = windows_of(3000, None);
        assert_eq!(ws.len(), 3, "{ws:?}");
        assert_eq!(
            ws.iter()
                .map(|w| (w.first_tick, w.last_tick, w.states))
                .collect::<Vec<_>>(),
            [(0, 1000, 1001), (1001, 2000, 1000), (2001, 3000, 1000)]
        );
        // The plant's counter reads 72 at tick 2000 (misses at 1500, 1507, ... 1997) and 215 at
        // 3000.
        assert_eq!(
            ws.iter().map(|w| w.misses).collect::<Vec<_>>(),
            [0, 72, 143]
        );
        assert_eq!(ws.iter().map(|w| w.late).sum::<u64>(), 215 / 2);
        assert_eq!(ws[1].period_error.samples, 1000 - 72);
        for w in &ws {
            assert_eq!(w.period_error.p99_us, 3.0);
            assert_eq!(w.state_to_command.p99_us, 20.0);
            assert_eq!(w.deadline_drift_ns, 0);
            assert_eq!(w.t_end_s, w.last_tick as f64 * 1e-3);
        }
        let shifted = windows_of(3000, Some((2400, 1_000)));
        assert_eq!(
            shifted
                .iter()
                .map(|w| w.deadline_drift_ns)
                .collect::<Vec<_>>(),
            [0, 0, 1_000]
        );
    }

    /// A recording read while it is written gives the same windows as the finished file: the
    /// reader takes only complete records (never the chunk the writer has open) and waits for
    /// the rest until the writer is done.
    #[test]
    fn a_recording_read_while_it_is_written_gives_every_window() {
        let dir = crate::roundtrip::TempDir::new("soak-tail").unwrap();
        let path = dir.0.join("t.mcap");
        let done = Arc::new(AtomicBool::new(false));
        let (created, wait_created) = mpsc::channel();
        let (half, wait_half) = mpsc::channel::<()>();
        let (start, go) = mpsc::channel::<()>();
        let writer = {
            let (path, done) = (path.clone(), done.clone());
            std::thread::spawn(move || {
                let mut w = RecordingWriter::create(&path, &scenario(), &BTreeMap::new()).unwrap();
                created.send(()).unwrap();
                for k in 0..=2500 {
                    tick(&mut w, k, None);
                }
                // Two chunks closed, the third open: the test looks at the file, then reads.
                half.send(()).unwrap();
                go.recv().unwrap();
                for k in 2501..=4000 {
                    tick(&mut w, k, None);
                }
                w.finish().unwrap();
                done.store(true, Ordering::Release);
            })
        };
        wait_created.recv().unwrap();
        wait_half.recv().unwrap();
        // The open chunk is partly on disk; only the records before it are complete.
        let mut tail = Tail::new(File::open(&path).unwrap(), done.clone());
        tail.scan().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let at = tail.complete() as usize;
        assert!(at > 8 && at + 9 <= bytes.len(), "{at} of {}", bytes.len());
        assert_eq!(bytes[at], mcap::records::op::CHUNK);
        assert_eq!(
            bytes[at + 1..at + 9],
            [0xff; 8],
            "the open chunk's placeholder length"
        );
        start.send(()).unwrap();
        let mut windows = Windows::new(1000, PERIOD_NS);
        let mut live = Vec::new();
        watch(&path, done, &mut windows, &mut |w| live.push(w)).unwrap();
        writer.join().unwrap();
        assert_eq!(live.len(), 4);
        assert_eq!(live.iter().map(|w| w.states).sum::<u64>(), 4001);
        assert_eq!(
            live.iter().map(|w| w.misses).sum::<u64>(),
            (4000 - 1500) / 7 + 1
        );
    }

    fn row(wall_s: f64, rss_kb: [u64; 3], misses: u64) -> Row {
        let p = Percentiles::of_ns(&mut []);
        Row {
            window: Window {
                index: 0,
                first_tick: 0,
                last_tick: 0,
                t_end_s: wall_s,
                states: 60_000,
                misses,
                late: misses,
                period_error: p,
                state_to_command: p,
                deadline_drift_ns: 0,
            },
            sample: Sample {
                wall_s,
                rss_kb,
                recording_bytes: 0,
                load: [0.0; 3],
            },
        }
    }

    /// An hour that grows 1.5 MB holds (the recorder's chunk indexes take about 1 MB); one
    /// that grows 8 MB (the recorder before its chunks were made once per second) fails, and
    /// so do misses that triple in the second half, and a deadline that drifted.
    #[test]
    fn the_verdict_fails_on_growth_drift_and_growing_misses() {
        let hour = |recorder_end: u64, misses: [u64; 2]| -> Vec<Row> {
            (0..60)
                .map(|m| {
                    let rss = 15_000 + (recorder_end - 15_000) * m / 59;
                    row(
                        60.0 * (m + 1) as f64,
                        [19_000, 24_000, rss],
                        misses[(m / 30) as usize],
                    )
                })
                .collect()
        };
        assert!(Verdict::of(&hour(16_500, [60, 60]), MISS_FRACTION_SLACK).holds);
        let v = Verdict::of(&hour(23_000, [60, 60]), MISS_FRACTION_SLACK);
        assert!(!v.holds);
        // 59 minutes between the first row and the last: 1024 + 2048 x 59 / 60 kB.
        assert_eq!(v.memory[2], ("rig-recorder", 8_000, 1024 + 2014));
        assert!(
            v.lines()
                .iter()
                .any(|l| l.starts_with("FAIL memory: rig-recorder"))
        );
        assert!(!Verdict::of(&hour(15_000, [60, 1000]), MISS_FRACTION_SLACK).holds);
        assert!(Verdict::of(&hour(15_000, [60, 100]), MISS_FRACTION_SLACK).holds);
        let mut drifted = hour(15_000, [0, 0]);
        drifted[40].window.deadline_drift_ns = 1;
        assert!(!Verdict::of(&drifted, MISS_FRACTION_SLACK).holds);
        assert!(
            !Verdict::of(&[], MISS_FRACTION_SLACK).holds,
            "no rows is no verdict"
        );
    }
}
