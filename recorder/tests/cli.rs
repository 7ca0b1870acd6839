//! The `rig-recorder` binary reports an unwritable output before recording anything (exit
//! code 2).

use std::process::Command;

#[test]
fn unwritable_output_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("ok.toml");
    std::fs::write(&cfg, "duration = 0.01\n").unwrap();
    let target = dir.path().join("no-such-dir/out.mcap");
    let ns = format!("t-recorder-cli-{}", std::process::id());
    let out = Command::new(env!("CARGO_BIN_EXE_rig-recorder"))
        .args([
            "--config",
            cfg.to_str().unwrap(),
            "--namespace",
            &ns,
            "--output",
            target.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    // An output that cannot be created is bad input, like one that exists.
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no-such-dir/out.mcap") && err.contains("cannot create"),
        "{err}"
    );
}
