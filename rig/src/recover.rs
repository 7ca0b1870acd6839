//! `rig recover DAMAGED -o FIXED`: a recording whose recorder was killed or ran out of disk
//! ends in an unfinished chunk, without index or summary, and no reader accepts it. This
//! rewrites every intact chunk before the damage into a complete, indexed recording
//! ([`recording::recover`]) and says how many ticks were saved.

use std::process::ExitCode;

use recording::channels;
use recording::recover;

use crate::cli::RecoverArgs;

pub fn run(args: RecoverArgs) -> anyhow::Result<ExitCode> {
    let report = recover::recover(&args.damaged, &args.output)?;
    let cyclic: Vec<&str> = channels::cyclic().collect();
    let ticks = report.complete_ticks(&cyclic);
    let seconds = report.last_log_time.map_or(0.0, |t| t as f64 * 1e-9);
    say!(
        "rig recover: {} complete ticks saved (every channel up to tick {}, {} chunks; messages up to {seconds:.3} s logical)",
        ticks,
        ticks.saturating_sub(1),
        report.chunks
    );
    let per_channel: Vec<String> = report
        .messages
        .iter()
        .map(|(topic, n)| format!("{topic} {n}"))
        .collect();
    say!("rig recover: messages saved: {}", per_channel.join(", "));
    match &report.stopped_by {
        Some(e) => say!("rig recover: the damage: {e}"),
        None => say!(
            "rig recover: {} was complete; the copy holds all of it",
            args.damaged.display()
        ),
    }
    if !report.channels_left_out.is_empty() {
        say!(
            "rig recover: channels without a saved message, left out: {}",
            report.channels_left_out.join(", ")
        );
    }
    say!("rig recover: wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}
