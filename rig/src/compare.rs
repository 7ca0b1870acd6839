//! `rig compare`: two recordings, message by message, with the comparison `rig replay` uses
//! ([`recording::compare`]). `/rig/timing` (the wall clock) is left out unless asked for.

use std::process::ExitCode;

use launch::say;
use recording::compare;
use recording::{ChannelComparison, Recording};
use replay::tolerance;

use crate::cli::CompareArgs;
use runtime::RuntimeError::BadInput;

/// Exit codes: 0 identical (or within the tolerance), 1 different, 2 could not compare.
pub fn run(args: CompareArgs) -> anyhow::Result<ExitCode> {
    Ok(exit(compare(&args)))
}

/// Exit code of a comparison, like `cmp` and `diff`: trouble (2) must not look like "differs".
pub fn exit(result: anyhow::Result<bool>) -> ExitCode {
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("rig: {e:#}");
            crate::exit::cannot_compare(&e)
        }
    }
}

fn compare(args: &CompareArgs) -> anyhow::Result<bool> {
    let tolerance = tolerance(args.tolerance)?;
    // A first checked pass over each file: its scenario, metadata and channels. The messages are
    // then streamed a channel at a time from both files.
    let a = Recording::open_only(&args.a, &[])?;
    let b = Recording::open_only(&args.b, &[])?;
    let names = match &args.channels {
        Some(names) => names.clone(),
        None => compare::default_channels(&a, &b),
    };
    let results = compare::compare_recordings(&a, &b, &names, tolerance)?;
    if let Some(d) = compare::scenario_difference(&a, &b)? {
        say(&format!(
            "note: the embedded scenarios differ, first at {d}"
        ));
    }
    if args.channels.is_none() {
        for (channel, side, n) in compare::undeclared_channels(&a, &b) {
            say(&format!(
                "note: {channel} is only in {side} ({n} messages; a channel of another build), not compared"
            ));
        }
    }
    for r in &results {
        say(&r.summary("A", "B"));
    }
    if let Some(output) = &args.output {
        replay::regress::diff_of_recordings(&a, &b, &names, &results, output)?;
        say(&format!("diff recording: {}", output.display()));
    }
    say(&what_was_compared(&a, &b, &results)?);
    Ok(results.iter().all(ChannelComparison::passes))
}

/// The last line of a comparison: what was compared. Two recordings without a channel (both
/// empty) are the same; two with channels but none in common cannot be compared.
fn what_was_compared(
    a: &Recording,
    b: &Recording,
    results: &[ChannelComparison],
) -> anyhow::Result<String> {
    let side = |r: &Recording| format!("{} ({} channels)", r.path.display(), r.declared.len());
    let (sa, sb) = (side(a), side(b));
    if results.is_empty() {
        if a.declared.is_empty() && b.declared.is_empty() {
            return Ok(format!(
                "compared A = {sa} with B = {sb}: neither declares a channel, so there was nothing to compare"
            ));
        }
        return Err(BadInput(format!(
            "nothing to compare: A = {sa} and B = {sb} have no channel in common"
        ))
        .into());
    }
    let messages = |len: fn(&ChannelComparison) -> usize| results.iter().map(len).sum::<usize>();
    Ok(format!(
        "compared A = {sa} with B = {sb}: {} channels, {} messages in A and {} in B, each message's data and log time",
        results.len(),
        messages(|r| r.len_a),
        messages(|r| r.len_b)
    ))
}
