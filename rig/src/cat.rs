//! `rig cat FILE [--topic T]...`: a recording's messages as JSON lines on stdout
//! ([`recording::cat`]). A reader that closes the pipe early (`rig cat f | head`) has seen
//! what it wanted: that ends the command with exit code 0.

use std::io::{self, BufWriter};
use std::process::ExitCode;

use recording::{Recording, RecordingError, cat};

use crate::cli::CatArgs;

pub fn run(args: CatArgs) -> anyhow::Result<ExitCode> {
    let all = Recording::open_only(&args.file, &[])?;
    let topics = cat::topics(&all, &args.topic).map_err(runtime::RuntimeError::BadInput)?;
    let mut out = BufWriter::new(io::stdout().lock());
    match cat::write_lines(&args.file, &topics, &mut out) {
        Ok(_) => Ok(ExitCode::SUCCESS),
        Err(RecordingError::WriteIo { cause, .. }) if cause.kind() == io::ErrorKind::BrokenPipe => {
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => Err(e.into()),
    }
}
