//! `rig paper` (not built yet).

use std::process::ExitCode;

pub fn run(_args: crate::cli::PaperArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("`rig paper` is not built yet")
}
