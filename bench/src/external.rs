//! Controllers of the user's own through libhilrig, beside the built-in one in the same run:
//! `examples/python/pd.py` (when the `hilrig` Python package is installed) and
//! `examples/c/pd.c` (built with `cc` against `ffi/include/hilrig.h` and the `libhilrig.so`
//! beside `rig`), on the paper's PD scenario, in lockstep (ticks per second of the full rig
//! with recording) and in realtime at 1 kHz (state-to-command latency and misses).
//!
//! The issue-18 targets: the Python PD at least 20 000 ticks/s in lockstep, the C PD within
//! 1.5x of the built-in controller; in realtime the Python controller's state-to-command
//! latency at most 30 µs at p50 and 200 µs at p99, its misses at most 2x the built-in's.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use scenario::{Mode, Scenario};
use serde::Serialize;

use crate::BenchError;
use crate::realtime::Realtime;
use crate::roundtrip::TempDir;

/// The scenario of these rows: the paper's PD, which the examples implement.
pub const SCENARIO: &str = include_str!("../../configs/paper/pd.toml");

/// One controller: what it is called in the tables, and the program that runs it (`None`:
/// the built-in `rig-controller`).
#[derive(Debug, Clone)]
pub struct Candidate {
    pub name: &'static str,
    pub program: Option<Vec<OsString>>,
}

/// What one controller measured.
#[derive(Debug, Clone, Serialize)]
pub struct ExternalRow {
    pub controller: &'static str,
    pub lockstep_ticks: u64,
    pub lockstep_ticks_per_s: f64,
    pub realtime: Option<Realtime>,
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(PathBuf::new, Path::to_path_buf)
}

/// The built-in controller and those of the examples that can run here; the reasons for any
/// left out go to `progress`.
pub fn candidates(dir: &TempDir, progress: &mut dyn FnMut(&str)) -> Vec<Candidate> {
    let mut out = vec![Candidate {
        name: "built-in rig-controller (pd)",
        program: None,
    }];
    let pd_py = workspace().join("examples/python/pd.py");
    let python = Command::new("python3")
        .args(["-c", "import hilrig"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if python && pd_py.exists() {
        out.push(Candidate {
            name: "examples/python/pd.py",
            program: Some(vec!["python3".into(), pd_py.into()]),
        });
    } else {
        progress("your controller: no Python row (pip install ./bindings/python first)");
    }
    match build_c_pd(dir) {
        Ok(exe) => out.push(Candidate {
            name: "examples/c/pd.c",
            program: Some(vec![exe.into()]),
        }),
        Err(why) => progress(&format!("your controller: no C row ({why})")),
    }
    out
}

/// `examples/c/pd.c` built with `cc` against the header and the libhilrig beside `rig`.
fn build_c_pd(dir: &TempDir) -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let lib = exe.parent().ok_or("no folder of rig")?.to_path_buf();
    if !lib.join("libhilrig.so").exists() {
        return Err(format!("{}/libhilrig.so is missing", lib.display()));
    }
    let source = workspace().join("examples/c/pd.c");
    let out = dir.0.join("pd");
    let built = Command::new("cc")
        .args(["-std=c99", "-O2", "-ffp-contract=off"])
        .arg(&source)
        .arg("-I")
        .arg(workspace().join("ffi/include"))
        .arg("-L")
        .arg(&lib)
        .arg("-lhilrig")
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .arg("-o")
        .arg(&out)
        .output()
        .map_err(|e| format!("cc: {e}"))?;
    if !built.status.success() {
        return Err(format!(
            "cc failed: {}",
            String::from_utf8_lossy(&built.stderr).trim()
        ));
    }
    Ok(out)
}

/// Measures each candidate: lockstep for `lockstep_s`, realtime for `realtime_s` (0: none).
pub fn measure(
    candidates: &[Candidate],
    lockstep_s: f64,
    realtime_s: f64,
    dir: &TempDir,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<ExternalRow>, BenchError> {
    let base = Scenario::from_toml(SCENARIO, "<embedded pd.toml>")?;
    let mut rows = Vec::new();
    for c in candidates {
        let program = c.program.as_deref();
        progress(&format!("your controller: {} in lockstep", c.name));
        let mut lockstep = base.clone();
        lockstep.mode = Mode::Lockstep;
        lockstep.duration = lockstep_s;
        let ran = crate::rigrun::run_with(&lockstep, dir, true, program)?;
        if let Some(r) = &ran.recording {
            let _ = std::fs::remove_file(r);
        }
        let realtime = if realtime_s > 0.0 {
            progress(&format!(
                "your controller: {} in realtime, {realtime_s} s",
                c.name
            ));
            Some(crate::realtime::measure_with(
                &base,
                base.realtime.wait,
                realtime_s,
                dir,
                false,
                program,
            )?)
        } else {
            None
        };
        rows.push(ExternalRow {
            controller: c.name,
            lockstep_ticks: ran.states,
            lockstep_ticks_per_s: ran.loop_rate(),
            realtime,
        });
    }
    Ok(rows)
}
