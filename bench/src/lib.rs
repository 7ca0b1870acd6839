//! `rig bench`: the rig near its limits, measured in one run on the user's machine.
//!
//! 1. [`roundtrip`]: state -> command -> back between two processes, with the rig's wire types,
//!    over iceoryx2 with each way the rig waits, and over UDP loopback and a Unix datagram
//!    socket pair;
//! 2. [`throughput`]: lockstep ticks per second of the full rig with recording, of plant and
//!    controller without a recorder, of `rig replay` (through the controller process and
//!    `--in-process`), and of the same plant and controller code in one loop without a bus;
//! 3. [`realtime`]: the 1 kHz loop for a set time, with `cyclictest` beside it when installed;
//! 4. [`loops`]: heap allocations per tick in each process loop, counted by [`alloc::Counting`]
//!    in `rig-bench-helper loops`;
//! 5. peak RSS of each process ([`rigrun`]) and MCAP bytes per simulated second;
//! 6. [`external`]: controllers of the user's own (Python, C) through libhilrig beside the
//!    built-in one, in lockstep and in realtime;
//! 7. [`across`] (with `--across`): lockstep and realtime with the controller on another
//!    "host" (network and mount namespaces joined by a veth pair, over `rig-bridge`).
//!
//! [`soak`] is `rig soak`: one long realtime run of `rig run`, watched minute by minute.
//!
//! Speed is measured and reported, never asserted: the machines are shared and their timing
//! varies. What runs in processes of the bench's own (the round-trip peer, the RSS wrapper and
//! the loops whose allocations are counted) is [`helper`], run by this crate's binary
//! `rig-bench-helper`: the one binary with [`alloc::Counting`] as its allocator, so that the
//! allocations are counted where they are measured and no other command pays for counting.
//!
//! This crate never changes what the rig does: it drives the rig's own binaries and loops.

pub mod across;
pub mod alloc;
pub mod external;
pub mod loops;
pub mod machine;
mod raw;
pub mod realtime;
pub mod report;
pub mod rigrun;
pub mod roundtrip;
pub mod soak;
pub mod stats;
pub mod throughput;
pub mod zenoh_link;

use std::path::PathBuf;
use std::time::Instant;

use bus::{BusError, Namespace};
use recording::channels::Format;
use scenario::{Mode, Scenario};

pub use report::Report;

/// The wire types of a round trip.
pub type State = bus::wire::PlantStateV2;
pub type Command = bus::wire::CommandV3;

/// The binary that runs [`helper`], next to `rig`.
pub const HELPER: &str = "rig-bench-helper";

/// Where [`HELPER`] is.
pub(crate) fn helper_binary() -> Result<PathBuf, BenchError> {
    runtime::supervise::sibling_binary(HELPER)
        .map_err(|e| BenchError::io("locating the bench's helper", e))
}

/// The scenario every part runs: the paper's RFPT under disturbance, `rig run`'s default.
pub const SCENARIO: &str = include_str!("../../configs/paper/rfpt-disturbed.toml");

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Config(#[from] scenario::ScenarioError),
    #[error(transparent)]
    Read(#[from] recording::RecordingError),
    #[error("{what}: {detail}")]
    Iceoryx { what: String, detail: String },
    #[error("{what}: {cause}")]
    Io { what: String, cause: std::io::Error },
    /// A part of the bench could not be measured.
    #[error("{0}")]
    Failed(String),
}

impl BenchError {
    pub(crate) fn io(what: &str, cause: std::io::Error) -> Self {
        BenchError::Io {
            what: what.to_string(),
            cause,
        }
    }
}

pub(crate) fn iceoryx(what: &str, e: impl core::fmt::Debug) -> BenchError {
    BenchError::Iceoryx {
        what: what.to_string(),
        detail: format!("{e:?}"),
    }
}

/// A namespace no other rig uses: the bench's process id and a counter.
pub(crate) fn fresh_namespace(tag: &str) -> Result<Namespace, BenchError> {
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    Ok(Namespace::new(&format!(
        "bench-{tag}-{}-{n}",
        std::process::id()
    ))?)
}

/// `rig bench`'s options.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// Short runs (under 30 s in all): for a smoke test, not for figures.
    #[arg(long)]
    pub quick: bool,
    /// Also write the results as JSON to FILE (replaced if it exists).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Do not run cyclictest, even where it is installed.
    #[arg(long)]
    pub no_cyclictest: bool,
    /// Length of each realtime run (one per wait strategy) [s]; default 10, 2 with --quick.
    /// The README's realtime figures use 60.
    #[arg(long, value_name = "SECONDS")]
    pub realtime_duration: Option<f64>,
    /// Wait strategies of the realtime runs, in order.
    #[arg(long, value_enum, num_args = 1.., value_delimiter = ',', default_values_t = [WaitArg::Spin, WaitArg::Event, WaitArg::Hybrid])]
    pub wait: Vec<WaitArg>,
    /// Measure only the rows of your own controllers (examples/python/pd.py and
    /// examples/c/pd.c through libhilrig) beside the built-in one.
    #[arg(long)]
    pub controllers_only: bool,
    /// Also measure lockstep and realtime with the controller on another host: two network
    /// namespaces with private /dev/shm joined by a veth pair, over rig-bridge, beside the
    /// local rows. Needs root, ip, unshare, nsenter and rig-bridge next to rig; skipped with
    /// the reason otherwise.
    #[arg(long)]
    pub across: bool,
}

/// A wait strategy of the realtime loops (`realtime.wait` of a scenario).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum WaitArg {
    Spin,
    Event,
    Hybrid,
}

impl From<WaitArg> for scenario::WaitStrategy {
    fn from(w: WaitArg) -> Self {
        match w {
            WaitArg::Spin => scenario::WaitStrategy::Spin,
            WaitArg::Event => scenario::WaitStrategy::Event,
            WaitArg::Hybrid => scenario::WaitStrategy::Hybrid,
        }
    }
}

/// `rig-bench-helper`: what the bench starts in processes of its own.
#[derive(Debug, Clone, clap::Parser)]
#[command(name = HELPER, about = "What `rig bench` runs in processes of its own.")]
pub struct HelperArgs {
    #[command(subcommand)]
    pub helper: Helper,
}

#[derive(Debug, Clone, clap::Subcommand)]
pub enum Helper {
    /// The controller's side of a round trip.
    Peer {
        transport: String,
        rendezvous: String,
    },
    /// Runs a program and writes its peak RSS [kB] to FILE.
    Rusage {
        file: PathBuf,
        #[arg(last = true, required = true)]
        command: Vec<std::ffi::OsString>,
    },
    /// Counts the heap allocations per tick of the three process loops on the bench's
    /// scenario run for SECONDS (lockstep) and prints them as JSON.
    Loops {
        seconds: f64,
        /// The recorder's recording format (2 or 3).
        #[arg(long, default_value = "2", value_parser = Format::from_arg)]
        format: Format,
    },
}

/// Runs a helper; its exit code.
pub fn helper(args: HelperArgs) -> Result<i32, BenchError> {
    match args.helper {
        Helper::Peer {
            transport,
            rendezvous,
        } => roundtrip::peer(&transport, &rendezvous).map(|()| 0),
        Helper::Rusage { file, command } => rigrun::rusage(&file, &command),
        Helper::Loops { seconds, format } => {
            let scenario = loops::scenario(seconds)?;
            let counted = loops::measure(&scenario, loops::window(&scenario), format)?;
            let json = serde_json::to_string(&counted)
                .map_err(|e| BenchError::Failed(format!("the counts as JSON: {e}")))?;
            println!("{json}");
            Ok(0)
        }
    }
}

/// How long each part runs.
#[derive(Debug, Clone, Copy)]
pub struct Plan {
    pub round_trips: roundtrip::Counts,
    /// Lockstep runs [s of logical time].
    pub lockstep_s: f64,
    /// Each realtime run [s].
    pub realtime_s: f64,
    pub alloc_s: f64,
    /// Repetitions of the no-bus limit.
    pub limit_repeat: usize,
}

impl Plan {
    pub fn new(args: &BenchArgs) -> Self {
        let mut plan = Self::default_for(args.quick);
        if let Some(s) = args.realtime_duration {
            plan.realtime_s = s;
        }
        plan
    }

    fn default_for(quick: bool) -> Self {
        if quick {
            Self {
                round_trips: roundtrip::Counts {
                    round_trips: 5_000,
                    warmup: 1_000,
                },
                lockstep_s: 5.0,
                realtime_s: 2.0,
                alloc_s: 3.0,
                limit_repeat: 3,
            }
        } else {
            Self {
                round_trips: roundtrip::Counts {
                    round_trips: 50_000,
                    warmup: 5_000,
                },
                lockstep_s: 30.0,
                realtime_s: 10.0,
                alloc_s: 10.0,
                limit_repeat: 10,
            }
        }
    }
}

/// Runs every part; `progress` hears what is being measured.
pub fn run(args: &BenchArgs, progress: &mut dyn FnMut(&str)) -> Result<Report, BenchError> {
    let started = Instant::now();
    let plan = Plan::new(args);
    if !(plan.realtime_s >= 0.0 && plan.realtime_s.is_finite()) {
        return Err(BenchError::Failed(format!(
            "--realtime-duration {}: give a number of seconds",
            plan.realtime_s
        )));
    }
    let machine = machine::Machine::describe();
    let mut base = Scenario::from_toml(SCENARIO, "<embedded rfpt-disturbed.toml>")?;
    base.mode = Mode::Lockstep;
    let dir = roundtrip::TempDir::new("run")?;
    let candidates = external::candidates(&dir, progress);
    let external = external::measure(
        &candidates,
        plan.lockstep_s,
        plan.realtime_s,
        &dir,
        progress,
    )?;
    let mut report = Report {
        machine,
        quick: args.quick,
        scenario: base.name.clone(),
        round_trips: Vec::new(),
        throughput: Vec::new(),
        realtime: Vec::new(),
        allocations: Vec::new(),
        external,
        across: None,
        peak_rss_kb: Default::default(),
        recording_bytes: 0,
        recording_bytes_raw: 0,
        recording_bytes_raw_per_simulated_s: 0.0,
        recording_simulated_s: 0.0,
        recording_bytes_per_simulated_s: 0.0,
        seconds: 0.0,
        load_at_end: [0.0; 3],
    };
    if !args.controllers_only {
        report.round_trips = round_trips(plan.round_trips, progress)?;
        let mut lockstep = base.clone();
        lockstep.duration = plan.lockstep_s;
        let full = throughput(&lockstep, plan.limit_repeat, &dir, &mut report, progress)?;
        report.realtime = realtime_runs(args, &base, plan.realtime_s, &dir, progress)?;
        if args.across {
            report.across = Some(across_rows(
                args, &base, &lockstep, &full, plan, &dir, progress,
            )?);
        }
        progress("allocations: the process loops in threads over iceoryx2, in rig-bench-helper");
        report.allocations = loops::counted_by_helper(plan.alloc_s, Format::Json)?;
        progress("allocations: the same, the recorder writing format 3");
        let raw = loops::counted_by_helper(plan.alloc_s, Format::Raw)?;
        report.allocations.extend(
            raw.into_iter()
                .filter(|a| a.process.starts_with("rig-recorder")),
        );
        report.peak_rss_kb = full.peak_rss_kb;
    }
    report.seconds = started.elapsed().as_secs_f64();
    report.load_at_end = machine::load();
    Ok(report)
}

/// A round trip over every transport.
fn round_trips(
    counts: roundtrip::Counts,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<roundtrip::RoundTrip>, BenchError> {
    let mut out = Vec::new();
    for t in roundtrip::Transport::ALL {
        progress(&format!("round trips: {}", t.describe()));
        out.push(roundtrip::measure(t, counts)?);
    }
    progress("round trips: zenoh over TCP on loopback");
    out.push(zenoh_link::measure(counts)?);
    Ok(out)
}

/// The lockstep throughputs and the recording's size, into `report`; the full rig's run.
fn throughput(
    lockstep: &Scenario,
    limit_repeat: usize,
    dir: &roundtrip::TempDir,
    report: &mut Report,
    progress: &mut dyn FnMut(&str),
) -> Result<rigrun::Ran, BenchError> {
    progress("throughput: the no-bus limit");
    let (limit_ticks, limit_rate, limit_wall) = throughput::no_bus(lockstep, limit_repeat);
    progress("throughput: full rig with recording, format 2");
    let full = rigrun::run(lockstep, dir, true)?;
    progress("throughput: full rig with recording, format 3");
    let full_raw = rigrun::run_in(lockstep, dir, true, None, Format::Raw)?;
    progress("throughput: plant and controller without a recorder");
    let bare = rigrun::run(lockstep, dir, false)?;
    let recordings = [&full, &full_raw].map(|r| r.recording.clone());
    let [Some(recording), Some(recording_raw)] = recordings else {
        return Err(BenchError::Failed("no recording".into()));
    };
    progress("throughput: rig replay through rig-controller");
    let through = throughput::replay(&recording, false)?;
    progress("throughput: rig replay --in-process, format 2 and 3");
    let in_process = throughput::replay(&recording, true)?;
    let in_process_raw = throughput::replay(&recording_raw, true)?;
    let size = |path: &std::path::Path| {
        std::fs::metadata(path)
            .map(|m| m.len())
            .map_err(|e| BenchError::io("reading the recording's size", e))
    };
    let (bytes, bytes_raw) = (size(&recording)?, size(&recording_raw)?);

    let row = |what, ticks, rate: f64, wall_s, measured| throughput::Throughput {
        what,
        ticks,
        ticks_per_s: rate,
        wall_s,
        ratio_to_limit: rate / limit_rate,
        measured,
    };
    report.throughput = vec![
        row(
            "full rig with recording, format 2",
            full.states,
            full.loop_rate(),
            full.wall.as_secs_f64(),
            "first to last state published (/rig/timing); wall: process start to end",
        ),
        row(
            "full rig with recording, format 3",
            full_raw.states,
            full_raw.loop_rate(),
            full_raw.wall.as_secs_f64(),
            "the same, the recorder writing the samples as on the bus",
        ),
        row(
            "plant + controller, no recorder",
            bare.states,
            bare.loop_rate(),
            bare.wall.as_secs_f64(),
            "first to last state published; the bench drains the topics",
        ),
        row(
            "rig replay through rig-controller",
            through.ticks,
            through.ticks as f64 / through.seconds,
            through.wall_s,
            "rig replay's own line: round trips, controller start and stop included",
        ),
        row(
            "rig replay --in-process, end to end, format 2",
            in_process.ticks,
            in_process.ticks as f64 / in_process.seconds,
            in_process.wall_s,
            "rig replay's own line: read, decode, law, encode, compare",
        ),
        row(
            "rig replay --in-process, end to end, format 3",
            in_process_raw.ticks,
            in_process_raw.ticks as f64 / in_process_raw.seconds,
            in_process_raw.wall_s,
            "the same on the format-3 recording: decoding a copy, answers compared as bytes",
        ),
        row(
            "plant + controller in one loop, no bus (limit)",
            limit_ticks,
            limit_rate,
            limit_wall,
            "sweep::closed_loop, fastest of the repetitions",
        ),
    ];
    report.recording_bytes = bytes;
    report.recording_simulated_s = lockstep.duration;
    report.recording_bytes_per_simulated_s = bytes as f64 / lockstep.duration;
    report.recording_bytes_raw = bytes_raw;
    report.recording_bytes_raw_per_simulated_s = bytes_raw as f64 / lockstep.duration;
    Ok(full)
}

/// The rows across two hosts, beside the local full rig's lockstep run `full` of `lockstep`;
/// skipped with the reason where they cannot be measured.
fn across_rows(
    args: &BenchArgs,
    base: &Scenario,
    lockstep: &Scenario,
    full: &rigrun::Ran,
    plan: Plan,
    dir: &roundtrip::TempDir,
    progress: &mut dyn FnMut(&str),
) -> Result<across::Across, BenchError> {
    if let Some(why) = across::skip_here() {
        progress(&format!("across two hosts: skipped: {why}"));
        return Ok(across::Across {
            skipped: Some(why),
            ..Default::default()
        });
    }
    let hosts = across::Hosts::up(0)?;
    progress(&format!(
        "across two hosts ({} and {}): lockstep, {} s of logical time",
        hosts.names.addr_a, hosts.names.addr_b, lockstep.duration
    ));
    let local = full
        .recording
        .as_ref()
        .ok_or_else(|| BenchError::Failed("no local recording".into()))?;
    let mut out = across::Across {
        lockstep: Some(across::lockstep(
            &hosts,
            lockstep,
            local,
            full.loop_rate(),
            dir,
        )?),
        ..Default::default()
    };
    let local_waits: Vec<_> = args.wait.iter().map(|w| (*w).into()).collect();
    if let (Some(wait), true) = (
        across::wait_of(base.realtime.wait, &local_waits),
        plan.realtime_s > 0.0,
    ) {
        progress(&format!(
            "across two hosts: realtime, {} s at 1 kHz, wait = {}",
            plan.realtime_s,
            wait.as_str()
        ));
        out.realtime = Some(across::realtime(&hosts, base, wait, plan.realtime_s, dir)?);
    }
    Ok(out)
}

/// A realtime run of `seconds` per wait strategy asked for, with cyclictest beside it where
/// it is installed and not turned off.
fn realtime_runs(
    args: &BenchArgs,
    base: &Scenario,
    seconds: f64,
    dir: &roundtrip::TempDir,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<realtime::Realtime>, BenchError> {
    let mut out = Vec::new();
    if seconds <= 0.0 {
        return Ok(out);
    }
    let with_ct = !args.no_cyclictest && realtime::cyclictest_path().is_some();
    for wait in &args.wait {
        let wait = scenario::WaitStrategy::from(*wait);
        progress(&format!(
            "realtime: {seconds} s at 1 kHz, wait = {}{}",
            wait.as_str(),
            if with_ct {
                ", cyclictest beside it"
            } else {
                ""
            }
        ));
        out.push(realtime::measure(base, wait, seconds, dir, with_ct)?);
    }
    Ok(out)
}
