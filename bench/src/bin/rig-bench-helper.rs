//! `rig-bench-helper`: what `rig bench` runs in processes of its own ([`bench::helper`]). The
//! one binary of the rig whose global allocator counts ([`bench::alloc::Counting`]): the
//! allocations of the process loops are counted here, where they are measured.

use std::process::ExitCode;

/// Counts allocations per thread (a thread-local add per allocation).
#[global_allocator]
static ALLOCATOR: bench::alloc::Counting = bench::alloc::Counting;

fn main() -> ExitCode {
    let args: bench::HelperArgs = runtime::cli::parse(bench::HELPER);
    match bench::helper(args) {
        Ok(code) => ExitCode::from(u8::try_from(code).unwrap_or(1)),
        Err(e) => {
            eprintln!("{}: {e}", bench::HELPER);
            ExitCode::FAILURE
        }
    }
}
