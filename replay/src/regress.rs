//! `rig regress`: replays a folder of recordings (goldens, or any the rig wrote) on every core,
//! prints a table, and writes a JUnit report and diff recordings for CI.
//!
//! A complete lockstep recording is a pure function of its scenario, so it is run again, closed
//! loop, from its embedded scenario: in this process ([`sweep::closed_loop`], `--in-process`)
//! or through the rig's three processes over the bus, as `rig run` would. `/plant/state`,
//! `/controller/command` and `/controller/diagnostics` are then compared with the recorded
//! ones, so a law change shows in the commands from the first tick it moves and in the states
//! from the next. Any other recording (realtime, or interrupted) is replayed through the
//! controller on its recorded states, as `rig replay` does, and its commands and diagnostics
//! are compared. Every comparison is [`recording::compare`]'s, as for `rig replay` and
//! `rig compare`.

mod diff;
mod suite;
mod summary;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use bus::Namespace;
use bus::wire::{PlantStateV2, status};
use controller::Controller;
use recording::compare::{self, ChannelComparison};
use recording::diff::FirstDifference;
use recording::{Recording, StateRecord, channels};
use scenario::{Mode, Scenario};
use sweep::closed_loop::{self, Trace};

use launch::{self as run, RunOptions, say};
use runtime::RuntimeError::BadInput;

use crate as replay;
use crate::rerecord;
use crate::{ReplayError, Result};
pub use diff::{diff_of_recordings, first_difference, write_diff};
use suite::Suite;
use summary::{Counts, junit, result, table};

/// What `rig regress` was asked for.
#[derive(Debug, Clone, Default)]
pub struct Request {
    /// Recordings, and folders whose `*.mcap` files are recordings.
    pub paths: Vec<PathBuf>,
    /// Rerun and replay in this process instead of through the rig's processes.
    pub in_process: bool,
    /// Suite file: tolerances per channel or field, and files to skip.
    pub suite: Option<PathBuf>,
    /// Where the suite gives none; none: bit-identical.
    pub tolerance: Option<f64>,
    pub junit: Option<PathBuf>,
    pub diff_out: Option<PathBuf>,
    /// Recordings replayed at once; none: every core.
    pub jobs: Option<usize>,
    /// Prefix of the namespaces of the runs through the bus.
    pub namespace: String,
}

/// `rig regress`: 0 every recording passes, 1 one differs, 2 one could not be replayed.
pub fn run(args: Request) -> Result<ExitCode> {
    let started = Instant::now();
    let suite = match &args.suite {
        Some(path) => Suite::load(path, args.tolerance)?,
        None => Suite::plain(args.tolerance)?,
    };
    let files = recordings(&args.paths)?;
    if let Some(dir) = &args.diff_out {
        std::fs::create_dir_all(dir)
            .map_err(|cause| ReplayError::file(format!("creating {}", dir.display()), cause))?;
    }
    let threads = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .min(files.len().max(1));
    let options = Options {
        in_process: args.in_process,
        namespace: args.namespace.clone(),
        diff_out: args.diff_out.clone(),
    };
    let outcomes = run_all(&files, &suite, &options, threads);
    if let Some(signal) = runtime::signals::received() {
        return Ok(runtime::signals::exit_code(signal));
    }
    let wall = started.elapsed();
    print!("{}", table(&outcomes));
    let Counts {
        passed,
        differs,
        errors,
        skipped,
    } = Counts::of(&outcomes);
    say!(
        "rig regress: {} recordings: {passed} passed, {differs} differ, {errors} could not be replayed, {skipped} skipped in {:.2} s ({} on {threads} threads)",
        outcomes.len(),
        wall.as_secs_f64(),
        if args.in_process {
            "in-process"
        } else {
            "through the bus"
        }
    );
    for o in &outcomes {
        if let Some(d) = &o.diff {
            say!("rig regress: diff recording {}", d.display());
        }
    }
    if let Some(path) = &args.junit {
        std::fs::write(path, junit(&outcomes, wall)?)
            .map_err(|cause| ReplayError::file(format!("writing {}", path.display()), cause))?;
        say!("rig regress: JUnit report {}", path.display());
    }
    Ok(if errors > 0 {
        ExitCode::from(2)
    } else if differs > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// The recordings named: files as given, folders by their `*.mcap` files in name order.
fn recordings(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|cause| {
                    ReplayError::file(format!("reading the folder {}", p.display()), cause)
                })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x == "mcap") && f.is_file())
                .collect();
            if found.is_empty() {
                return Err(BadInput(format!(
                    "{}: no *.mcap recordings in this folder",
                    p.display()
                ))
                .into());
            }
            found.sort();
            out.extend(found);
        } else {
            // A missing or unreadable file is reported in its row, with the others.
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// Records per channel, in tick order.
type Channels = Vec<(&'static str, Vec<Vec<u8>>)>;

struct Options {
    in_process: bool,
    namespace: String,
    diff_out: Option<PathBuf>,
}

#[derive(Debug)]
enum Verdict {
    Pass { identical: bool },
    Differs,
    Skipped(String),
    Error(String),
}

#[derive(Debug)]
struct Outcome {
    file: PathBuf,
    law: String,
    ticks: usize,
    /// How it was replayed, for the report.
    how: &'static str,
    verdict: Verdict,
    comparisons: Vec<ChannelComparison>,
    first: Option<FirstDifference>,
    time: Duration,
    diff: Option<PathBuf>,
}

impl Outcome {
    fn new(file: &Path, verdict: Verdict) -> Self {
        Self {
            file: file.to_path_buf(),
            law: "-".into(),
            ticks: 0,
            how: "-",
            verdict,
            comparisons: Vec::new(),
            first: None,
            time: Duration::ZERO,
            diff: None,
        }
    }
}

/// Replays every file on `threads` threads; progress on stderr, outcomes in the files' order.
fn run_all(files: &[PathBuf], suite: &Suite, options: &Options, threads: usize) -> Vec<Outcome> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<Outcome>>> = files.iter().map(|_| Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(file) = files.get(i) else { return };
                    if runtime::signals::received().is_some() {
                        return;
                    }
                    let outcome = one(file, i, suite, options);
                    let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                    eprintln!(
                        "rig regress: [{n}/{}] {}: {} ({:.0} ms)",
                        files.len(),
                        file.display(),
                        result(&outcome.verdict),
                        outcome.time.as_secs_f64() * 1e3
                    );
                    if let Ok(mut slot) = slots[i].lock() {
                        *slot = Some(outcome);
                    }
                }
            });
        }
    });
    slots
        .into_iter()
        .zip(files)
        .map(|(slot, file)| {
            slot.into_inner().ok().flatten().unwrap_or_else(|| {
                Outcome::new(file, Verdict::Error("not replayed (interrupted)".into()))
            })
        })
        .collect()
}

/// What the rerun or the replay made, per compared channel, as records.
struct Replayed {
    how: &'static str,
    channels: Channels,
}

fn one(file: &Path, index: usize, suite: &Suite, options: &Options) -> Outcome {
    if let Some(reason) = suite.skipped(file) {
        return Outcome::new(file, Verdict::Skipped(reason.to_string()));
    }
    let started = Instant::now();
    let mut outcome = match replay_one(file, index, suite, options) {
        Ok(o) => o,
        Err(e) => {
            let mut o = Outcome::new(file, Verdict::Error(format!("{e:#}")));
            o.time = started.elapsed();
            return o;
        }
    };
    outcome.time = started.elapsed();
    outcome
}

fn replay_one(file: &Path, index: usize, suite: &Suite, options: &Options) -> Result<Outcome> {
    let input = replay::load(file, &[channels::COMMAND, channels::DIAGNOSTICS])?;
    let scenario = &input.scenario;
    let namespace = || {
        Namespace::new(&format!(
            "{}-{}-{index}",
            options.namespace,
            std::process::id()
        ))
    };
    let replayed = if reruns_closed_loop(scenario, &input.states) {
        if options.in_process {
            closed_loop_in_process(scenario, &input.recording)?
        } else {
            closed_loop_through_rig(scenario, &input.recording, &namespace()?, index)?
        }
    } else {
        let bus = if options.in_process {
            None
        } else {
            Some(namespace()?)
        };
        controller_replay(scenario, &input.recording, &input.states, bus)?
    };
    let mut comparisons = Vec::with_capacity(replayed.channels.len());
    let cx = channels::Context::new(scenario);
    for (channel, ours) in &replayed.channels {
        let (tolerance, fields) = suite.tolerance(channel);
        let recorded: Vec<&[u8]> = input
            .recording
            .messages(channel)
            .iter()
            .map(|m| m.data.as_slice())
            .collect();
        let ours: Vec<&[u8]> = ours.iter().map(Vec::as_slice).collect();
        comparisons.push(compare::compare_as_recorded(
            &input.recording,
            channel,
            ("recorded", "replayed"),
            &recorded,
            &ours,
            tolerance,
            fields,
            &cx,
        )?);
    }
    let passes = comparisons.iter().all(ChannelComparison::passes);
    let first = first_difference(&comparisons);
    let diff = match (&options.diff_out, passes) {
        (Some(dir), false) => {
            let stem = file
                .file_stem()
                .map_or("recording".into(), |s| s.to_string_lossy());
            let path = dir.join(format!("{stem}.diff.mcap"));
            let sides = (
                file.display().to_string(),
                format!("rig {} ({})", bus::RIG_VERSION, replayed.how),
            );
            write_diff(
                &path,
                true,
                scenario,
                (&sides.0, &sides.1),
                &input.recording,
                &replayed.channels,
                first.as_ref(),
            )?;
            Some(path)
        }
        _ => None,
    };
    Ok(Outcome {
        file: file.to_path_buf(),
        law: scenario.controller.law.as_str().to_string(),
        ticks: input.states.len(),
        how: replayed.how,
        verdict: if passes {
            Verdict::Pass {
                identical: comparisons.iter().all(ChannelComparison::is_identical),
            }
        } else {
            Verdict::Differs
        },
        comparisons,
        first,
        time: Duration::ZERO,
        diff,
    })
}

/// A lockstep recording of a whole run (the duration, or a plant fault) is rerun closed loop;
/// one that a signal or a lost peer cut short, or a realtime one, is not its scenario's pure
/// function.
fn reruns_closed_loop(scenario: &Scenario, states: &[StateRecord]) -> bool {
    scenario.mode == Mode::Lockstep
        && states.last().is_some_and(|s| {
            s.status & status::FINAL != 0 && s.status & (status::STOPPED | status::ABORTED) == 0
        })
}

fn closed_loop_in_process(scenario: &Scenario, recorded: &Recording) -> Result<Replayed> {
    let mut trace = Trace::default();
    closed_loop::run(scenario, &mut trace);
    let answers: Vec<_> = trace
        .commands
        .iter()
        .copied()
        .zip(trace.diagnostics.iter().copied())
        .collect();
    let all = [answers.len(); 2];
    let ours = rerecord::run(scenario, &trace.states, &answers, all, recorded)?;
    Ok(Replayed {
        how: "closed loop in-process",
        channels: rerecord::channels_of(&ours, &bus::topics::ALL),
    })
}

/// The scenario through the rig's three processes, recorded to a temporary file in the format
/// of the `recorded` messages.
fn closed_loop_through_rig(
    scenario: &Scenario,
    recorded: &Recording,
    namespace: &Namespace,
    index: usize,
) -> Result<Replayed> {
    let output =
        std::env::temp_dir().join(format!("rig-regress-{}-{index}.mcap", std::process::id()));
    struct Remove<'p>(&'p Path);
    impl Drop for Remove<'_> {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(self.0);
        }
    }
    let _remove = Remove(&output);
    let mut options = RunOptions::quiet(namespace.clone(), output.clone());
    options.format = recorded.kept_format();
    let outcome = run::run_scenario(scenario, &options)?;
    if outcome.interrupted.is_some() {
        return Err(ReplayError::RerunInterrupted);
    }
    // rig-plant ends a run whose state became non-finite with an error, after the recording
    // is complete: the comparison tells whether the recorded run did the same.
    if let Some(e) = outcome.failed
        && !output.exists()
    {
        return Err(ReplayError::RerunFailed(e));
    }
    let rerun = Recording::open_raw(&output)?;
    Ok(Replayed {
        how: "closed loop through the bus",
        channels: rerecord::compared(&bus::topics::ALL)
            .map(|c| {
                (
                    c,
                    rerun.messages(c).iter().map(|m| m.data.clone()).collect(),
                )
            })
            .collect(),
    })
}

/// The controller on the recorded states: in this process, or through `rig-controller` on
/// `namespace`.
fn controller_replay(
    scenario: &Scenario,
    recorded: &Recording,
    states: &[StateRecord],
    namespace: Option<Namespace>,
) -> Result<Replayed> {
    let wire: Vec<PlantStateV2> = states.iter().map(StateRecord::to_wire).collect();
    let (answers, how) = match namespace {
        None => {
            let mut controller = Controller::new(scenario);
            (
                wire.iter().map(|s| controller.step(s)).collect::<Vec<_>>(),
                "controller in-process",
            )
        }
        Some(ns) => (
            replay::through_process(scenario, &ns, &wire)?,
            "rig-controller through the bus",
        ),
    };
    let all = [answers.len(); 2];
    let ours = rerecord::run(scenario, &wire, &answers, all, recorded)?;
    Ok(Replayed {
        how,
        channels: rerecord::channels_of(&ours, &[bus::COMMAND.name(), bus::DIAGNOSTICS.name()]),
    })
}
