//! `rig-recorder`: writes every sample of a rig to MCAP, and serves the live view
//! ([`recorder::session`]).

use std::io::IsTerminal;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use bus::Role;
use recorder::live::DEFAULT_ADDR;
use recorder::session::{self, Request};
use recording::channels::Format;
use runtime::ProcessArgs;

/// The recorder of the rig: writes every state, command and diagnostics sample to MCAP,
/// with the scenario embedded.
#[derive(Debug, clap::Parser)]
#[command(version, about, long_about = None)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
    /// Recording to write. It must not exist, unless `--force` is given.
    #[arg(long, short)]
    output: PathBuf,
    /// Replace an existing output, once the run has started (until then it is kept).
    #[arg(long)]
    force: bool,
    /// Write the run's summary (JSON) here when the recording ends; `rig run` reads it.
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
    /// Serve the channels live over the Foxglove WebSocket protocol on IP:PORT (port 0: any
    /// free port), the 1 kHz ones at the scenario's `viewer.rate`.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = DEFAULT_ADDR)]
    live: Option<SocketAddr>,
    /// With --live: keep serving the last messages this long after the recording is finished,
    /// or until Ctrl-C [s].
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0, value_parser = seconds)]
    live_linger: f64,
    /// Recording format: 2 writes every channel as JSON; 3 writes the state, command and
    /// diagnostics samples as they were on the bus (ROS 1 messages, `rig cat` prints them).
    #[arg(long, value_name = "2|3", default_value = "2", value_parser = Format::from_arg)]
    format: Format,
}

fn seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && (0.0..=1e6).contains(&x) => Ok(x),
        _ => Err(format!("`{s}` is not a number of seconds from 0 to 1e6")),
    }
}

fn main() -> ExitCode {
    runtime::exit("rig-recorder", run())
}

fn run() -> anyhow::Result<()> {
    let args: Args = runtime::cli::parse("rig-recorder");
    let mut p = args.process.start(Role::Recorder)?;
    let request = Request {
        output: args.output,
        force: args.force,
        summary: args.summary,
        // Status on a terminal only: logs and tests get just the final line.
        progress: std::io::stderr().is_terminal(),
        live: args.live,
        live_linger_ns: (args.live_linger * 1e9) as u64,
        format: args.format,
    };
    let recorded =
        session::record(&mut p, &request).map_err(recorder::RecorderError::into_error)?;
    eprintln!("rig-recorder: {}", recorded.line());
    recorded.verdict()?;
    Ok(())
}
