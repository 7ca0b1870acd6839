//! `rig-bridge`: carries a rig's topics between two hosts over zenoh ([`bridge`]). Run one on
//! the plant's host (`--side plant`) and one on the controller's (`--side controller`), with the
//! scenario and namespace the processes use.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use bridge::routes::Side;

/// Carries the rig's topics (state, command, diagnostics, heartbeats, scenarios) between the
/// plant's host and the controller's host over zenoh.
#[derive(Debug, clap::Parser)]
#[command(version, about, long_about = None)]
struct Args {
    /// Which processes run on this host: `plant` (rig-plant and rig-recorder) or `controller`.
    #[arg(long, value_enum)]
    side: Side,
    /// Scenario file (TOML), the one the processes run.
    #[arg(long)]
    config: PathBuf,
    /// Namespace of the rig's topics (`rig/<namespace>/...`).
    #[arg(long, default_value = "default")]
    namespace: String,
    /// Zenoh endpoint to listen on, e.g. `tcp/0.0.0.0:7447` (repeatable).
    #[arg(long)]
    listen: Vec<String>,
    /// Zenoh endpoint of the other host's bridge, e.g. `tcp/10.0.0.1:7447` (repeatable);
    /// retried until it answers.
    #[arg(long)]
    connect: Vec<String>,
    /// A zenoh configuration file (JSON5), applied before --listen and --connect.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// `SCHED_FIFO` priority of the bridge's threads and zenoh's in a realtime run (1-99);
    /// 0 keeps normal scheduling. Default: one above the scenario's `realtime.priority` (0
    /// when that is 0), so that a loop spinning for its input does not hold the link back.
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=99))]
    priority: Option<u8>,
}

fn main() -> ExitCode {
    runtime::signals::install();
    runtime::exit::exit_with("rig-bridge", run(), |e| {
        e.chain().any(|err| {
            err.downcast_ref::<bridge::BridgeError>()
                .is_some_and(bridge::BridgeError::is_bad_input)
        })
    })
}

fn run() -> anyhow::Result<()> {
    let args = runtime::cli::parse::<Args>("rig-bridge");
    let scenario = scenario::Scenario::load(&args.config)?;
    let mut endpoints = args.listen.clone();
    endpoints.extend(args.connect.iter().cloned());
    let b = bridge::prepare(args.side, &args.namespace, scenario, &endpoints)?;
    let config = bridge::link::config(args.zenoh_config.as_deref(), &args.listen, &args.connect)?;
    // Before the session opens: zenoh's threads inherit the policy.
    b.use_realtime_scheduling(args.priority);
    let session = bridge::link::open(config)?;
    eprintln!(
        "rig-bridge: {} side of namespace `{}` on {}",
        args.side.name(),
        b.namespace,
        b.link
    );
    let stop = runtime::signals::stop_flag();
    let summary = b
        .run(&session, stop)
        .with_context(|| format!("{} side", args.side.name()));
    if let Ok(Some(s)) = &summary {
        eprintln!("rig-bridge: link {}: {s}", b.link);
    }
    if b.scenario.mode == scenario::Mode::Realtime {
        eprintln!("rig-bridge: {} side: {}", args.side.name(), b.stages);
    }
    summary.map(drop)
}
