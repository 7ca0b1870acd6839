//! `rig`: the launcher users run, and the tools around recordings.
//!
//! Thin: parses the command line and hands each subcommand to its module.

/// Like `println!`, but a closed stdout (`rig run | head -1`) ends the output instead of
/// panicking; the exit code still tells the result.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout().lock(), $($arg)*);
    }};
}

mod bench;
mod cli;
mod compare;
mod exit;
mod paper;
mod recover;
mod regress;
mod replay;
mod report;
mod run;
mod soak;
mod sweep;

use std::process::ExitCode;

/// Counts allocations per thread for `rig bench` (a thread-local add per allocation).
#[global_allocator]
static ALLOCATOR: ::bench::alloc::Counting = ::bench::alloc::Counting;

fn main() -> ExitCode {
    let cli: cli::Cli = runtime::cli::parse("rig");
    if cli.accept_missing_crc {
        recording::stream::accept_missing_crcs();
    }
    if cli.command.stops_cleanly() {
        // Before any thread starts: the signals are read by one thread, blocked in all others.
        runtime::signals::install();
    }
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("rig: {e:#}");
            exit::code(&e)
        }
    }
}

fn dispatch(cli: cli::Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        cli::Command::Run(args) => run::run(args),
        cli::Command::Report(args) => report::run(args),
        cli::Command::Paper(args) => paper::run(args),
        cli::Command::Replay(args) => replay::run(args),
        cli::Command::Compare(args) => compare::run(args),
        cli::Command::Regress(args) => regress::run(args),
        cli::Command::Sweep(args) => sweep::run(args),
        cli::Command::Recover(args) => recover::run(args),
        cli::Command::Bench(args) => bench::run(args),
        cli::Command::BenchHelper(args) => bench::helper(args),
        cli::Command::Soak(args) => soak::run(args),
    }
}
