//! Helpers for the end-to-end tests: locate the workspace's binaries, give every test its own
//! namespace, run `rig` and read what it recorded.
//!
//! Cargo builds every binary of the workspace before it runs any test (each binary's package
//! has integration tests), so the binaries sit next to the test executable's `deps/` folder.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicU32, Ordering};

/// Path of a workspace binary (`rig`, `rig-plant`, ...) built by the same `cargo test`.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target profile folder");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is missing: run the tests with `cargo test --workspace` so every binary is built",
        path.display()
    );
    path
}

/// A namespace no other test (or test process) uses.
pub fn namespace(tag: &str) -> String {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    format!(
        "t-{tag}-{}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    )
}

/// The workspace root, for configs and golden files.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// Runs `rig` with `args` and returns its output (not asserting success).
pub fn rig(args: &[&str]) -> Output {
    Command::new(bin("rig"))
        .args(args)
        .output()
        .expect("rig runs")
}

/// Runs `rig` and panics with its stderr unless it succeeds.
pub fn rig_ok(args: &[&str]) -> Output {
    let out = rig(args);
    assert!(
        out.status.success(),
        "rig {args:?} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `rig run` of `config` (or the default) in lockstep into `output` on a fresh namespace;
/// `duration` overrides the scenario's.
pub fn run_lockstep(config: Option<&Path>, duration: Option<f64>, output: &Path) -> Output {
    let ns = namespace("run");
    let mut args: Vec<String> = vec!["run".into()];
    if let Some(c) = config {
        args.push(c.to_str().expect("utf-8 path").into());
    }
    args.extend(
        [
            "--mode",
            "lockstep",
            "--namespace",
            &ns,
            "--quiet",
            "--output",
        ]
        .map(String::from),
    );
    args.push(output.to_str().expect("utf-8 path").into());
    if let Some(d) = duration {
        args.extend(["--duration".to_string(), d.to_string()]);
    }
    rig_ok(&args.iter().map(String::as_str).collect::<Vec<_>>())
}
