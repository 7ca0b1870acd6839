//! `rig`: the launcher users run, and the tools around recordings.
//!
//! Thin: parses the command line and hands each subcommand to its library (`launch`, `replay`,
//! `report`, `sweep`, `bench`) or to its module here.

#[macro_use]
extern crate launch;

mod bench;
mod cat;
mod cli;
mod compare;
mod exit;
mod recover;
mod soak;
mod sweep;

use std::process::ExitCode;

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
        cli::Command::Run(args) => Ok(launch::run(args.into())?),
        cli::Command::Report(args) => {
            say!(
                "{}",
                report::run(&args.recordings, args.out.as_deref())?.trim_end()
            );
            Ok(ExitCode::SUCCESS)
        }
        cli::Command::Paper(args) => Ok(launch::paper::run(args.into())?),
        cli::Command::Replay(args) => Ok(compare::exit(
            replay::replay(&args.into()).map_err(anyhow::Error::from),
        )),
        cli::Command::Compare(args) => compare::run(args),
        cli::Command::Regress(args) => Ok(replay::regress::run(args.into())?),
        cli::Command::Sweep(args) => sweep::run(args),
        cli::Command::Recover(args) => recover::run(args),
        cli::Command::Migrate(args) => {
            let request = args.into();
            let migration = replay::migrate::migrate(&request)?;
            say!("{}", migration.summary(&request));
            Ok(ExitCode::SUCCESS)
        }
        cli::Command::Cat(args) => cat::run(args),
        cli::Command::Bench(args) => bench::run(args),
        cli::Command::Soak(args) => soak::run(args),
    }
}
