//! `rig-recorder`: writes every sample of a rig to MCAP ([`recorder::process`]).

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use bus::Role;
use bus::wire::heartbeat;
use clap::Parser;
use recorder::RecordingWriter;
use recorder::assemble::Assembler;
use recorder::process::{self, Options};
use runtime::{MonotonicClock, ProcessArgs, Watch};

/// The recorder of the rig: writes every state, command and diagnostics sample to MCAP,
/// with the scenario embedded. One recorder per namespace.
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
    let mut p = args.process.start(Role::Recorder)?;
    let topics = process::open(&p.node)?;
    let extra = BTreeMap::from([
        ("namespace".to_string(), p.namespace.to_string()),
        (
            "wall-clock-start".to_string(),
            runtime::clock::wall_clock_utc(),
        ),
    ]);
    let mut writer = RecordingWriter::create(&args.output, &p.scenario, &extra)?;
    // Interrupted while waiting, the loop below ends the recording cleanly.
    p.wait_for_peers("rig-plant and rig-controller", |_| {
        process::publishers_ready(&topics)
    })?;
    let mut sources = process::subscribe(topics)?;
    p.peers.raise(heartbeat::READY);
    let options = Options {
        peer_timeout_ns: p.start_timeout.map(|t| t.as_nanos() as u64),
        // Status on a terminal only: logs and tests get just the final line.
        progress_every_ns: std::io::stderr().is_terminal().then_some(2_000_000_000),
    };
    let ticks = p.scenario.ticks();
    let mut assembler = Assembler::new();
    let stop = p.stop.clone();
    let outcome = process::run(
        &mut sources,
        &mut assembler,
        &mut writer,
        &mut p.peers,
        &mut MonotonicClock,
        options,
        &|| stop.load(std::sync::atomic::Ordering::Relaxed),
        &mut |a| {
            if let Some(s) = a.last_state() {
                let (misses, gaps) = (s.missed_commands, a.gaps());
                eprintln!(
                    "rig-recorder: tick {}/{ticks}, misses {misses}, gaps {gaps}",
                    s.tick
                );
            }
        },
    )?;
    let summary = process::finish(outcome, &assembler, writer)?;
    let lost = p.peers.losses();
    p.leave(if lost.is_empty() {
        heartbeat::FINISHED
    } else {
        heartbeat::ABORTED
    });
    eprintln!("rig-recorder: {}", summary.line(&args.output));
    Ok(summary.result(p.namespace.as_str(), &lost)?)
}
