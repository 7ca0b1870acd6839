//! `rig bench`: runs [`bench::run`] and prints its tables; `--json` writes them as JSON.

use std::process::ExitCode;

use anyhow::Context;

use runtime::RuntimeError::BadInput;

pub fn run(args: bench::BenchArgs) -> anyhow::Result<ExitCode> {
    // A JSON file that cannot be written is bad input, found before minutes of measuring.
    if let Some(path) = &args.json {
        std::fs::write(path, b"{}\n")
            .map_err(|e| BadInput(format!("{}: cannot write the JSON: {e}", path.display())))?;
    }
    let report = ::bench::run(&args, &mut |what| eprintln!("rig bench: {what}"))?;
    say!("{}", report.table());
    if let Some(path) = &args.json {
        let json = serde_json::to_string_pretty(&report.json())?;
        std::fs::write(path, json + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
