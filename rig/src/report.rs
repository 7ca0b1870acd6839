//! `rig report` (not built yet).

use std::process::ExitCode;

pub fn run(_args: crate::cli::ReportArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`rig report` is not built yet")
}
