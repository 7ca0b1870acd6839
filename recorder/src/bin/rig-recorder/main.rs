//! `rig-recorder`: writes every sample of a rig to MCAP ([`recorder::session`]).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use bus::Role;
use recorder::session::{self, Request};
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
    };
    let recorded = session::record(&mut p, &request).map_err(session::SessionError::into_error)?;
    eprintln!("rig-recorder: {}", recorded.line());
    recorded.verdict()?;
    Ok(())
}
