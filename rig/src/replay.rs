//! `rig replay` (not built yet).

use std::process::ExitCode;

pub fn run(_args: crate::cli::ReplayArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`rig replay` is not built yet")
}
