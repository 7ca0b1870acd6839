//! `rig-recorder`: writes every sample of a rig to MCAP ([`recorder::process`]).

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Parser;
use recorder::RecordingWriter;
use recorder::assemble::Assembler;
use recorder::channels::{COMMAND, DIAGNOSTICS, STATE};
use recorder::process::{self, Options, Outcome};
use runtime::{MonotonicClock, ProcessArgs};

/// The recorder of the rig: writes every state, command and diagnostics sample to MCAP,
/// with the scenario embedded.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
    /// Recording to write (replaced if it exists).
    #[arg(long, short)]
    output: PathBuf,
}

fn main() -> ExitCode {
    runtime::exit("rig-recorder", run())
}

fn run() -> anyhow::Result<()> {
    let args = Args::parse();
    let p = args.process.start("rig-recorder")?;
    let topics = process::open(&p.node)?;
    let extra = BTreeMap::from([("namespace".to_string(), p.namespace.to_string())]);
    let mut writer = RecordingWriter::create(&args.output, &p.scenario, &extra)?;
    // Interrupted while waiting, the loop below ends the recording cleanly.
    p.wait_for_peers("rig-plant and rig-controller", || {
        process::publishers_ready(&topics)
    })?;
    let mut sources = process::subscribe(topics)?;
    let options = Options {
        peer_timeout_ns: p.peer_timeout.map(|t| t.as_nanos() as u64),
        // Status on a terminal only: logs and tests get just the final line.
        progress_every_ns: std::io::stderr().is_terminal().then_some(2_000_000_000),
    };
    let ticks = p.scenario.ticks();
    let mut assembler = Assembler::new();
    let outcome = process::run(
        &mut sources,
        &mut assembler,
        &mut writer,
        &mut MonotonicClock,
        options,
        &|| p.stopping(),
        &mut |a| {
            if let Some(s) = a.last_state() {
                eprintln!(
                    "rig-recorder: tick {}/{ticks}, deadline misses {}, gaps {}",
                    s.tick,
                    s.missed_commands,
                    a.gaps()
                );
            }
        },
    )?;
    assembler.finish(outcome.reason(), &mut writer)?;
    let counts = [STATE, COMMAND, DIAGNOSTICS].map(|c| writer.count(c));
    writer
        .finish()
        .with_context(|| format!("finishing {}", args.output.display()))?;
    eprintln!(
        "rig-recorder: {}: {} states, {} commands, {} diagnostics, {} gaps, {} faults -> {}",
        outcome.reason(),
        counts[0],
        counts[1],
        counts[2],
        assembler.gaps(),
        assembler.faults(),
        args.output.display()
    );
    let last_tick = assembler.last_state().map_or(0, |s| s.tick);
    match outcome {
        Outcome::NoPeers => bail!("{} on namespace `{}`", outcome.reason(), p.namespace),
        Outcome::PeersGone => bail!(
            "the recording is incomplete: it ends at tick {last_tick}, {}",
            outcome.reason()
        ),
        Outcome::Completed | Outcome::Interrupted => Ok(()),
    }
}
