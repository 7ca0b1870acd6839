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

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use scenario::{Mode, Scenario};
use serde::Serialize;

use crate::BenchError;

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

mod tail;
mod verdict;
mod windows;

pub use tail::{Tail, watch};
pub use verdict::*;
pub use windows::*;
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
    let scenario = soak_scenario(args)?;
    let files = Files::new(args.dir.as_deref(), &scenario)?;
    let namespace = match &args.namespace {
        Some(n) => bus::Namespace::new(n)?,
        None => bus::Namespace::new(&format!("soak-{}", std::process::id()))?,
    };
    let (mut child, command) = start(rig, &files, &namespace)?;
    let started = Instant::now();
    let done = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel();
    let watcher = {
        let done = done.clone();
        let recording = files.recording.clone();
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
    let (rows, status) = rows(&mut child, &rx, &done, started, &files.recording, say)?;
    let watched = watcher
        .join()
        .map_err(|_| BenchError::Failed("the recording's reader panicked".into()))?;
    let text = std::fs::read_to_string(&files.log).unwrap_or_default();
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

/// The soak's scenario: the given one or the bench's, in realtime for the soak's duration.
fn soak_scenario(args: &SoakArgs) -> Result<Scenario, BenchError> {
    let mut scenario = match &args.config {
        Some(path) => Scenario::load(path)?,
        None => Scenario::from_toml(crate::SCENARIO, "<embedded rfpt-disturbed.toml>")?,
    };
    scenario.mode = Mode::Realtime;
    scenario.duration = args.duration;
    scenario.validate("rig soak")?;
    Ok(scenario)
}

/// The files of a soak, in its folder: the scenario, the recording and `rig run`'s log.
struct Files {
    config: PathBuf,
    recording: PathBuf,
    log: PathBuf,
    /// The folder when none was given, removed afterwards.
    _temp: Option<crate::roundtrip::TempDir>,
}

impl Files {
    /// Writes the scenario into `dir` (a temporary folder without it) and removes an earlier
    /// soak's recording there.
    fn new(dir: Option<&Path>, scenario: &Scenario) -> Result<Self, BenchError> {
        let (dir, temp) = match dir {
            Some(d) => {
                std::fs::create_dir_all(d)
                    .map_err(|e| BenchError::io(&format!("creating {}", d.display()), e))?;
                (d.to_path_buf(), None)
            }
            None => {
                let temp = crate::roundtrip::TempDir::new("soak")?;
                (temp.0.clone(), Some(temp))
            }
        };
        let files = Self {
            config: dir.join("soak.toml"),
            recording: dir.join("soak.mcap"),
            log: dir.join("rig-run.log"),
            _temp: temp,
        };
        std::fs::write(&files.config, scenario.to_toml())
            .map_err(|e| BenchError::io("writing the scenario", e))?;
        let _ = std::fs::remove_file(&files.recording);
        Ok(files)
    }
}

/// Starts `rig run` on the soak's files, its output into the log; the child and its command
/// line.
fn start(
    rig: &Path,
    files: &Files,
    namespace: &bus::Namespace,
) -> Result<(std::process::Child, String), BenchError> {
    let log_file = File::create(&files.log).map_err(|e| BenchError::io("creating the log", e))?;
    let mut cmd = Command::new(rig);
    cmd.arg("run")
        .arg(&files.config)
        .arg(format!("--namespace={namespace}"))
        .arg("--output")
        .arg(&files.recording)
        .stdin(Stdio::null())
        .stdout(
            log_file
                .try_clone()
                .map_err(|e| BenchError::io("the log", e))?,
        )
        .stderr(log_file);
    let command = format!(
        "rig run {} --namespace={namespace} --output {}",
        files.config.display(),
        files.recording.display()
    );
    let child = cmd
        .spawn()
        .map_err(|e| BenchError::io("starting rig run", e))?;
    Ok((child, command))
}

/// The rows as the windows come from the recording's reader, each with the last sample of the
/// processes taken while all three were alive; `say` gets each row. Ends when the reader has
/// read the whole recording, after `rig run` ended (then `done` is set); `rig run`'s status.
fn rows(
    child: &mut std::process::Child,
    windows: &mpsc::Receiver<Window>,
    done: &AtomicBool,
    started: Instant,
    recording: &Path,
    say: &mut dyn FnMut(&str),
) -> Result<(Vec<Row>, ExitStatus), BenchError> {
    let mut rows = Vec::new();
    let mut pids: [Option<u32>; 3] = [None; 3];
    let mut status: Option<ExitStatus> = None;
    let mut alive: Option<Sample> = None;
    let now = || Sample {
        wall_s: started.elapsed().as_secs_f64(),
        rss_kb: [0; 3],
        recording_bytes: 0,
        load: crate::machine::load(),
    };
    loop {
        let got = windows.recv_timeout(Duration::from_millis(200));
        if status.is_none() {
            if pids.iter().any(Option::is_none) {
                pids = children(child.id());
            }
            let sample = Sample {
                rss_kb: pids.map(|p| p.map_or(0, rss_kb)),
                recording_bytes: std::fs::metadata(recording).map_or(0, |m| m.len()),
                ..now()
            };
            if sample.rss_kb.iter().all(|kb| *kb > 0) {
                alive = Some(sample);
            }
        }
        match got {
            Ok(window) => {
                let sample = alive.clone().unwrap_or_else(now);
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
    Ok((rows, status))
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
    use std::collections::BTreeMap;

    use super::*;
    use crate::stats::Percentiles;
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
