//! Command-line interface of `rig`.

use std::net::SocketAddr;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use scenario::Mode;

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
    #[arg(long)]
    pub duration: Option<f64>,
    /// Recording to write. Default: `<scenario name>.mcap` in the current directory, never
    /// overwriting an existing file (a number is appended instead).
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// Namespace of the rig's topics (`rig/<namespace>/...`); two rigs need two namespaces.
    #[arg(long, default_value = "default")]
    pub namespace: String,
    /// Print only the summary.
    #[arg(long, short)]
    pub quiet: bool,
    /// Serve the run live to Foxglove or Lichtblick over the Foxglove WebSocket protocol
    /// (subprotocol `foxglove.sdk.v1`) from the recorder, on IP:PORT (default 127.0.0.1:8765;
    /// port 0: any free port). The 1 kHz channels go out at the scenario's `viewer.rate`.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = recorder::live::DEFAULT_ADDR)]
    pub live: Option<SocketAddr>,
    /// With --live: keep serving the last messages this long after the run, or until Ctrl-C [s].
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0, value_parser = seconds, requires = "live")]
    pub live_linger: f64,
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
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// Namespace for the cross-process replay.
    #[arg(long)]
    pub namespace: Option<String>,
}

#[derive(Debug, Args)]
pub struct CompareArgs {
    pub a: PathBuf,
    pub b: PathBuf,
    /// Accept relative deviations up to this size (default: bit-identical).
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// Channels to compare (default: all but the wall-clock channel `/rig/timing`).
    #[arg(long, num_args = 1.., value_delimiter = ',')]
    pub channels: Option<Vec<String>>,
}
