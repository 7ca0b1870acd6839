//! The `rig-plant` binary on bad input: one line, exit 2, before touching shared memory.

use std::process::Command;

#[test]
fn bad_namespace_and_missing_config_exit_2() {
    let plant = env!("CARGO_BIN_EXE_rig-plant");
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("ok.toml");
    std::fs::write(&cfg, "duration = 0.01\n").unwrap();
    let out = Command::new(plant)
        .args([
            "--config",
            cfg.to_str().unwrap(),
            "--namespace",
            "no/slashes",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no/slashes") && err.trim().lines().count() == 1,
        "{err}"
    );
    let out = Command::new(plant)
        .args(["--config", "/nonexistent/plant.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/plant.toml"));
}
