//! `rig soak`: runs [`bench::soak::run`], prints its rows as they come and the verdict; exit 1
//! when the verdict fails; `--json` writes rows and verdict as JSON.

use std::process::ExitCode;

use anyhow::Context;

use runtime::RuntimeError::BadInput;

pub fn run(args: bench::soak::SoakArgs) -> anyhow::Result<ExitCode> {
    // A JSON file that cannot be written is bad input, found before the hour of running.
    if let Some(path) = &args.json {
        std::fs::write(path, b"{}\n")
            .map_err(|e| BadInput(format!("{}: cannot write the JSON: {e}", path.display())))?;
    }
    let rig = std::env::current_exe().context("locating rig")?;
    let soak = ::bench::soak::run(&args, &rig, &mut |line| say!("{line}"))?;
    for line in soak.run_said.iter().filter(|l| l.starts_with("rig: ")) {
        say!("{line}");
    }
    for line in soak.verdict.lines() {
        say!("{line}");
    }
    if let Some(path) = &args.json {
        let json = serde_json::to_string_pretty(&soak)?;
        std::fs::write(path, json + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(if soak.verdict.holds {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
