//! A controller of the user's own through libhilrig: `examples/c/pd.c`, built with `cc`
//! against `ffi/include/hilrig.h` and the library, answers a `rig run --controller external`
//! in lockstep, and its recording is bit-identical to the built-in `pd`'s on the plant's states
//! and the commands.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use rig_tests::{bin, namespace, rig_ok, run_lockstep, workspace};

/// The folder of libhilrig.so of this build: `target/<profile>`, or its `deps` when a test
/// build made it (cargo copies a library up only in a plain build).
fn library_dir() -> PathBuf {
    let profile = bin("rig").parent().expect("a folder").to_path_buf();
    [profile.clone(), profile.join("deps")]
        .into_iter()
        .find(|d| d.join("libhilrig.so").exists())
        .unwrap_or_else(|| {
            panic!(
                "{}/libhilrig.so is missing: build hilrig-ffi (`cargo test --workspace --release` does, or `cargo build --release`)",
                profile.display()
            )
        })
}

/// `examples/c/pd.c` compiled with `cc` into `dir`, linked against the library of this build.
fn build_c_pd(dir: &Path) -> PathBuf {
    let lib = library_dir();
    let exe = dir.join("pd");
    let out = Command::new("cc")
        .args([
            "-std=c99",
            "-O2",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-ffp-contract=off",
        ])
        .arg(workspace().join("examples/c/pd.c"))
        .arg("-I")
        .arg(workspace().join("ffi/include"))
        .arg("-L")
        .arg(&lib)
        .arg("-lhilrig")
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .arg("-o")
        .arg(&exe)
        .output()
        .expect("cc runs");
    assert!(
        out.status.success(),
        "cc failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    exe
}

/// `rig run --controller external` and the `--config` it says to attach with.
fn external_rig(config: &Path, ns: &str, output: &Path, extra: &[&str]) -> (Child, PathBuf) {
    let mut rig = Command::new(bin("rig"))
        .arg("run")
        .arg(config)
        .args(["--controller", "external", "--namespace", ns, "--quiet"])
        .arg("--output")
        .arg(output)
        .args(extra)
        .stdout(Stdio::piped())
        .spawn()
        .expect("rig runs");
    let stdout = rig.stdout.take().expect("piped");
    let mut lines = BufReader::new(stdout).lines();
    let attach = loop {
        let line = lines
            .next()
            .expect("rig says how to attach before it ends")
            .expect("utf-8 output");
        if line.contains("waiting for an outside controller") {
            break line;
        }
    };
    // Keep reading (and dropping) the rest, so that rig never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    let config = attach
        .split("--config ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .unwrap_or_else(|| panic!("no --config in {attach:?}"));
    assert!(attach.contains(&format!("--namespace {ns}")), "{attach}");
    (rig, PathBuf::from(config))
}

#[test]
fn the_c_pd_in_lockstep_is_bit_identical_to_the_built_in_pd() {
    let dir = tempfile::tempdir().unwrap();
    let pd = build_c_pd(dir.path());
    let scenario = workspace().join("configs/paper/pd.toml");
    let builtin = dir.path().join("builtin.mcap");
    run_lockstep(Some(&scenario), Some(1.0), &builtin);

    let external = dir.path().join("external.mcap");
    let ns = namespace("c-pd");
    let (mut rig, config) = external_rig(
        &scenario,
        &ns,
        &external,
        &["--mode", "lockstep", "--duration", "1"],
    );
    let controller = Command::new(&pd)
        .arg("--config")
        .arg(&config)
        .args(["--namespace", &ns])
        .output()
        .expect("pd runs");
    let status = rig.wait().unwrap();
    assert!(
        controller.status.success(),
        "pd failed ({}): {}",
        controller.status,
        String::from_utf8_lossy(&controller.stderr)
    );
    assert!(status.success(), "rig run --controller external: {status}");
    assert!(
        String::from_utf8_lossy(&controller.stderr).contains("answered 1001 states"),
        "{}",
        String::from_utf8_lossy(&controller.stderr)
    );
    let compared = rig_ok(&[
        "compare",
        builtin.to_str().unwrap(),
        external.to_str().unwrap(),
        "--channels",
        "/plant/state,/controller/command",
    ]);
    let said = String::from_utf8_lossy(&compared.stdout);
    assert!(said.contains("/plant/state"), "{said}");
}
