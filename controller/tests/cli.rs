//! The `rig-controller` binary refuses parameters that cannot work, saying why.

use std::process::Command;

#[test]
fn unknown_law_lists_the_known_ones_and_bad_gains_are_explained() {
    let controller = env!("CARGO_BIN_EXE_rig-controller");
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "[controller]\nlaw = \"lqr\"\n",
            vec!["lqr", "pd", "sliding-mode", "slotine-li", "rfpt"],
        ),
        (
            "[controller]\nlambda = -30\n",
            vec!["controller.lambda", "greater than 0"],
        ),
        (
            "[controller.sliding-mode]\nwidth = 0\ngain = 800\n",
            vec!["controller.sliding-mode.width"],
        ),
        (
            "[controller.slotine-li]\nkd = 200\ngamma = -1\n",
            vec!["controller.slotine-li.gamma"],
        ),
        (
            "[controller.rfpt]\na = 1e-3\nb = 0.8\nk = 2000\n",
            vec!["controller.rfpt.k", "contracts"],
        ),
    ];
    for (i, (text, needles)) in cases.iter().enumerate() {
        let cfg = dir.path().join(format!("c{i}.toml"));
        std::fs::write(&cfg, text).unwrap();
        let out = Command::new(controller)
            .args(["--config", cfg.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{text}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        for n in needles {
            assert!(err.contains(n), "{text}: `{n}` not in {err}");
        }
    }
}
