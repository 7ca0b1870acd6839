//! `rig --help` explains the subcommands a user needs.

use std::process::Command;

#[test]
fn help_lists_the_subcommands() {
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .arg("--help")
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    for sub in ["run", "report", "paper", "replay", "compare", "sweep"] {
        assert!(
            help.lines().any(|l| l.trim_start().starts_with(sub)),
            "`{sub}` missing from:\n{help}"
        );
    }
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["run", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    for flag in ["--mode", "--duration", "--output", "--namespace"] {
        assert!(help.contains(flag), "`{flag}` missing from rig run --help");
    }
}
