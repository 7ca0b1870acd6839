//! Command-line interface of `rig`.

use std::net::SocketAddr;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use recording::channels::Format;
use scenario::{LawName, Mode};

#[derive(Debug, Parser)]
#[command(
    name = "rig",
    version,
    about = "hilrig: a zero-copy shared-memory hardware-in-the-loop rig",
    long_about = "hilrig runs a plant emulator, a controller and a recorder as three processes that \
exchange state and force samples through iceoryx2 shared memory every tick (1 ms by default), \
and records everything to MCAP for Foxglove. Recordings replay bit for bit, so a recording is a \
regression test."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// Read recordings whose writer stored a CRC as 0, MCAP's "not available" (Python's `mcap`
    /// writer does so for the data section), instead of refusing them; the CRCs that are
    /// there are still checked.
    #[arg(long, global = true)]
    pub accept_missing_crc: bool,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run plant, controller and recorder on one scenario and record it to MCAP.
    Run(RunArgs),
    /// Summarise recordings in a table and draw their figures.
    Report(ReportArgs),
    /// Run the paper's nine scenarios through the rig and report them.
    Paper(PaperArgs),
    /// Replay a recording through the controller (or the plant) and compare bit for bit.
    Replay(ReplayArgs),
    /// Compare two recordings message by message.
    Compare(CompareArgs),
    /// Replay every recording of folders or files on every core: a table, a JUnit report and
    /// diff recordings for CI.
    Regress(RegressArgs),
    /// Map each law's basin of attraction over a grid of scenarios (configs/sweeps/README.md).
    Sweep(SweepArgs),
    /// Rewrite a damaged recording (recorder killed, disk full) from its intact chunks.
    Recover(RecoverArgs),
    /// Rewrite a format-2 recording in format 3, and prove by comparing and replaying both
    /// that nothing changed.
    #[command(
        long_about = "Rewrite a format-2 recording (every channel JSON) in format 3 (state, command \
and diagnostics as the samples' bus bytes, ROS 1 messages). The scenario attachment and the `rig` \
metadata are kept (the format becomes hilrig-recording/3); the samples are rebuilt from their \
records, their clock fields from /rig/timing (as offsets from the first state's publication: the \
absolute clock readings are not in a format-2 file); every other channel is copied message for \
message. Then OLD and NEW are compared on every channel, as `rig compare` does, and both are \
replayed through the controller in this process, as `rig replay --in-process` does: both replays \
must make the same messages. Any difference is an error naming the channel, and NEW is removed. \
Exit codes: 0 migrated and proved, 1 a difference (NEW not kept), 2 bad input (not a recording, \
already format 3, an existing NEW without --force)."
    )]
    Migrate(MigrateArgs),
    /// Print a recording's messages as JSON lines, in log-time order: `{"topic": ...,
    /// "log_time": ns, "message": <the record>}`.
    #[command(
        long_about = "Print a recording's messages as JSON lines, one per message, in log-time \
order across the topics chosen (all by default): {\"topic\": \"/plant/state\", \"log_time\": ns, \
\"message\": <the channel's JSON record>}. The raw samples of a format-3 file are printed as the \
records the reader makes of them, the same fields and names as format 2 holds, so that jq sees \
names: `rig cat run.mcap --topic /plant/state | jq -c '.message.q'`. A pipe closed early \
(`| head`) ends it quietly with exit code 0."
    )]
    Cat(CatArgs),
    /// Measure the rig near its limits on this machine: round trips against UDP and Unix
    /// sockets, throughput, the realtime loop per wait strategy with cyclictest beside it,
    /// allocations, memory and recording size.
    Bench(bench::BenchArgs),
    /// A long realtime run through the three processes, one row a minute (RSS of each
    /// process, misses, period error, latency, deadline drift, recording size) and a verdict:
    /// no growth in memory, no drift of the deadlines, misses that do not grow.
    Soak(bench::soak::SoakArgs),
}

impl Command {
    /// Whether the command stops cleanly on Ctrl-C or SIGTERM (the others just end).
    pub fn stops_cleanly(&self) -> bool {
        matches!(
            self,
            Command::Run(_) | Command::Paper(_) | Command::Replay(_) | Command::Regress(_)
        )
    }
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// Scenario file (TOML). Without it, the embedded default `configs/paper/rfpt-disturbed.toml`.
    pub config: Option<PathBuf>,
    /// Override the scenario's mode: `lockstep` (deterministic, as fast as possible) or
    /// `realtime` (the plant ticks on wall-clock deadlines).
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Override the scenario's duration [s].
    #[arg(long, value_name = "SECONDS", value_parser = runtime::cli::seconds, allow_hyphen_values = true)]
    pub duration: Option<f64>,
    /// Recording to write; it must not exist, unless `--force` is given. Default:
    /// `<scenario name>.mcap` in the current directory, or `<name>-N.mcap` for the first N
    /// not taken.
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// Replace an existing output, once the new run has started (until then it is kept).
    #[arg(long)]
    pub force: bool,
    /// Namespace of the rig's topics (`rig/<namespace>/...`); two rigs need two namespaces.
    #[arg(long, default_value = "default")]
    pub namespace: String,
    /// Print only the summary.
    #[arg(long, short)]
    pub quiet: bool,
    /// A process whose peer died or stopped responding ends the run after this many seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = runtime::peers::DEFAULT_PEER_TIMEOUT, value_parser = runtime::cli::seconds, allow_hyphen_values = true)]
    pub peer_timeout: f64,
    /// Serve the run live to Foxglove or Lichtblick over the Foxglove WebSocket protocol
    /// (subprotocol `foxglove.sdk.v1`) from the recorder, on IP:PORT (default 127.0.0.1:8765;
    /// port 0: any free port). The 1 kHz channels go out at the scenario's `viewer.rate`.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = recorder::live::DEFAULT_ADDR)]
    pub live: Option<SocketAddr>,
    /// With --live: keep serving the last messages this long after the run, or until Ctrl-C [s].
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0, value_parser = seconds, requires = "live")]
    pub live_linger: f64,
    /// Which controller answers the plant: `builtin` starts `rig-controller` with the scenario's
    /// law; `external` starts only the plant and the recorder and waits (until Ctrl-C) for a
    /// controller of your own on the namespace (C, C++ or Python through libhilrig), printing
    /// how to attach one.
    #[arg(long, value_enum, default_value_t = ControllerArg::Builtin)]
    pub controller: ControllerArg,
    /// Recording format: 2 writes every channel as JSON; 3 writes the state, command and
    /// diagnostics samples as they were on the bus (ROS 1 messages; `rig cat` prints them).
    #[arg(long, value_name = "2|3", default_value = "2", value_parser = Format::from_arg)]
    pub format: Format,
}

impl From<RunArgs> for launch::Request {
    fn from(a: RunArgs) -> Self {
        Self {
            config: a.config,
            mode: a.mode.map(Mode::from),
            duration: a.duration,
            output: a.output,
            force: a.force,
            namespace: a.namespace,
            quiet: a.quiet,
            peer_timeout: a.peer_timeout,
            live: a.live.map(|addr| launch::Live {
                addr,
                linger: a.live_linger,
            }),
            external_controller: a.controller == ControllerArg::External,
            format: a.format,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerArg {
    Builtin,
    External,
}

/// A number of seconds from 0 to 1e6.
fn seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && (0.0..=1e6).contains(&x) => Ok(x),
        _ => Err(format!("`{s}` is not a number of seconds from 0 to 1e6")),
    }
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ModeArg {
    Lockstep,
    Realtime,
}

impl From<ModeArg> for Mode {
    fn from(m: ModeArg) -> Self {
        match m {
            ModeArg::Lockstep => Mode::Lockstep,
            ModeArg::Realtime => Mode::Realtime,
        }
    }
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Recordings to summarise.
    #[arg(required = true)]
    pub recordings: Vec<PathBuf>,
    /// Where to write `report.md` and the figures (PNG). Without it, only the table is printed.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Output folder for the recordings, `report.md` and the figures.
    #[arg(long, default_value = "paper-out")]
    pub out: PathBuf,
    /// Folder with the paper's scenarios.
    #[arg(long, default_value = "configs/paper")]
    pub configs: PathBuf,
    /// Namespace prefix for the runs (each run gets its own namespace).
    #[arg(long, default_value = "paper")]
    pub namespace: String,
    /// Replace recordings of an earlier `rig paper` in the output folder.
    #[arg(long)]
    pub force: bool,
}

impl From<PaperArgs> for launch::paper::Request {
    fn from(a: PaperArgs) -> Self {
        Self {
            out: a.out,
            configs: a.configs,
            namespace: a.namespace,
            force: a.force,
        }
    }
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording to replay.
    pub recording: PathBuf,
    /// Call the controller library directly instead of the real `rig-controller` process.
    #[arg(long)]
    pub in_process: bool,
    /// Replay the plant instead: feed the recorded forces and disturbances, compare the states.
    #[arg(long)]
    pub plant: bool,
    /// Accept relative deviations up to this size (default: bit-identical).
    #[arg(long, value_name = "REL", value_parser = runtime::cli::tolerance, allow_hyphen_values = true)]
    pub tolerance: Option<f64>,
    /// Namespace for the cross-process replay.
    #[arg(long)]
    pub namespace: Option<String>,
}

impl From<ReplayArgs> for replay::Request {
    fn from(a: ReplayArgs) -> Self {
        Self {
            recording: a.recording,
            in_process: a.in_process,
            plant: a.plant,
            tolerance: a.tolerance,
            namespace: a.namespace,
        }
    }
}

#[derive(Debug, Args)]
pub struct CompareArgs {
    pub a: PathBuf,
    pub b: PathBuf,
    /// Accept relative deviations up to this size (default: bit-identical).
    #[arg(long, value_name = "REL", value_parser = runtime::cli::tolerance, allow_hyphen_values = true)]
    pub tolerance: Option<f64>,
    /// Channels to compare (default: all but the wall-clock channel `/rig/timing`).
    #[arg(long, num_args = 1.., value_delimiter = ',')]
    pub channels: Option<Vec<String>>,
    /// Write a diff recording of the compared state, command and diagnostics channels: A under
    /// `/recorded/...`, B under `/replayed/...`, their field-wise difference under `/diff/...`
    /// and an event at the first differing tick. It must not exist.
    #[arg(long, short, value_name = "FILE")]
    pub output: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct RegressArgs {
    /// Recordings, and folders whose `*.mcap` files are recordings.
    #[arg(required = true, value_name = "DIR|FILE")]
    pub paths: Vec<PathBuf>,
    /// Rerun and replay in this process instead of through the rig's processes over the bus.
    #[arg(long)]
    pub in_process: bool,
    /// Suite file (TOML): tolerances per channel or field, and files to skip with a reason.
    #[arg(long, value_name = "FILE")]
    pub suite: Option<PathBuf>,
    /// Accept relative deviations up to this size where the suite file gives none (default:
    /// bit-identical).
    #[arg(long, value_name = "REL", value_parser = runtime::cli::tolerance, allow_negative_numbers = true)]
    pub tolerance: Option<f64>,
    /// Write a JUnit XML report here: one testcase per recording.
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
    /// Write a diff recording `<name>.diff.mcap` into this folder for each recording that
    /// differs (replacing one of an earlier run).
    #[arg(long, value_name = "DIR")]
    pub diff_out: Option<PathBuf>,
    /// Recordings replayed at once, 1 to 1024 (default: every core).
    #[arg(long, value_parser = jobs)]
    pub jobs: Option<usize>,
    /// Prefix of the namespaces of the runs through the bus (each gets its own).
    #[arg(long, default_value = "regress")]
    pub namespace: String,
}

impl From<RegressArgs> for replay::regress::Request {
    fn from(a: RegressArgs) -> Self {
        Self {
            paths: a.paths,
            in_process: a.in_process,
            suite: a.suite,
            tolerance: a.tolerance,
            junit: a.junit,
            diff_out: a.diff_out,
            jobs: a.jobs,
            namespace: a.namespace,
        }
    }
}

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    /// Sweep file (TOML); its keys are documented in `configs/sweeps/README.md`.
    #[arg(required = true)]
    pub sweep: Option<PathBuf>,
    /// Output folder. Default: `sweep-out/<sweep name>`, for a shard
    /// `sweep-out/<sweep name>/shard-I-of-N`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Threads to run the cells on, 1 to 1024 (default: every core). The results do not
    /// depend on it.
    #[arg(long, value_parser = jobs)]
    pub jobs: Option<usize>,
    /// Run only the cells `c` with `c mod N = I` (0-based `I/N`, as Kubernetes'
    /// JOB_COMPLETION_INDEX); combine the folders with `rig sweep merge`.
    #[arg(long, conflicts_with = "cell")]
    pub shard: Option<sweep::Shard>,
    /// Print the rows of cell K (the `cell` column of results.csv) instead of sweeping.
    #[arg(long, value_name = "K")]
    pub cell: Option<usize>,
    /// With `--cell`: only this law (default: every law of the sweep).
    #[arg(long, requires = "cell", value_parser = law)]
    pub law: Option<LawName>,
    /// With `--cell`: rerun the cell through the real three-process rig in lockstep and record
    /// it to this MCAP file (`FILE-<law>.mcap` for each law when there are several), then check
    /// that the recording is the cell bit for bit.
    #[arg(long, requires = "cell", value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// With `--record`: namespace of the rig's topics (default: one of its own).
    #[arg(long, requires = "record")]
    pub namespace: Option<String>,
}

#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Combine the folders of `rig sweep --shard I/N` runs into the whole sweep's results.
    Merge(MergeArgs),
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shard folders, every shard of one sweep exactly once.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder (default: `sweep-out/<sweep name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn jobs(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if (1..=1024).contains(&n) => Ok(n),
        _ => Err(format!("`{s}` is not a number of threads from 1 to 1024")),
    }
}

fn law(s: &str) -> Result<LawName, String> {
    LawName::from_name(s).ok_or_else(|| {
        let known: Vec<&str> = LawName::ALL.iter().map(|l| l.as_str()).collect();
        format!("`{s}` is not a law; the laws are: {}", known.join(", "))
    })
}

#[derive(Debug, Args)]
pub struct RecoverArgs {
    /// The damaged recording.
    pub damaged: PathBuf,
    /// Where to write the recovered recording; it must not exist.
    #[arg(long, short)]
    pub output: PathBuf,
}

#[derive(Debug, Args)]
pub struct MigrateArgs {
    /// The format-2 recording.
    pub old: PathBuf,
    /// Where to write the format-3 recording; it must not exist, unless `--force` is given.
    #[arg(long, short, value_name = "NEW")]
    pub output: PathBuf,
    /// Replace an existing NEW, once the migration is proved (until then it is kept).
    #[arg(long)]
    pub force: bool,
}

impl From<MigrateArgs> for replay::migrate::Request {
    fn from(a: MigrateArgs) -> Self {
        Self {
            old: a.old,
            output: a.output,
            force: a.force,
        }
    }
}

#[derive(Debug, Args)]
pub struct CatArgs {
    /// The recording (format 2 or 3).
    pub file: PathBuf,
    /// Print only this topic (a channel of the recording, e.g. `/plant/state`); repeat for
    /// several. Default: every channel.
    #[arg(long, value_name = "T")]
    pub topic: Vec<String>,
}
