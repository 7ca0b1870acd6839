//! The rig end to end: three real processes on iceoryx2, recorded to MCAP, read back.

use recording::{Recording, channels};
use rig_tests::{namespace, rig, run_lockstep, workspace};

#[test]
fn lockstep_run_records_every_tick_on_every_channel() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a.mcap");
    run_lockstep(None, Some(2.0), &out);
    let rec = Recording::open(&out).unwrap();
    let states = rec.states().unwrap();
    let commands = rec.commands().unwrap();
    let diags = rec.diagnostics().unwrap();
    assert_eq!(
        (states.len(), commands.len(), diags.len()),
        (2001, 2001, 2001)
    );
    rec.check_contiguous(channels::STATE, states.iter().map(|s| s.tick))
        .unwrap();
    rec.check_contiguous(channels::COMMAND, commands.iter().map(|c| c.tick))
        .unwrap();
    rec.check_contiguous(channels::DIAGNOSTICS, diags.iter().map(|d| d.tick))
        .unwrap();
    assert_eq!(rec.timing().unwrap().len(), 2001);
    // The contract of the tick protocol: state k+1 reports the force of command k.
    for (s, c) in states.iter().skip(1).zip(&commands) {
        assert_eq!(s.applied(), Some(c.tick));
        assert_eq!(s.force, c.force, "tick {}", s.tick);
    }
    assert_eq!(states[0].force, [0.0, 0.0]);
    assert_eq!(
        states[0].applied_command, -1,
        "the sentinel before the first command"
    );
    // The 3D channels at the default 50 Hz on logical time: ticks 0, 20, ..., 2000.
    for ch in [
        channels::TRANSFORMS,
        channels::SCENE,
        channels::SCENE_NOMINAL,
    ] {
        let logs: Vec<u64> = rec.messages(ch).iter().map(|m| m.log_time).collect();
        assert_eq!(logs.len(), 101, "{ch}");
        assert!(
            logs.iter()
                .enumerate()
                .all(|(i, t)| *t == i as u64 * 20_000_000),
            "{ch}"
        );
    }
    assert_eq!(
        rec.messages(channels::LOG).len(),
        rec.messages(channels::EVENTS).len()
    );
    // log_time is logical: tick x period.
    let logs: Vec<u64> = rec
        .messages(channels::STATE)
        .iter()
        .map(|m| m.log_time)
        .collect();
    assert_eq!(logs[1500], 1_500_000_000);
    assert_eq!(rec.metadata["law"], "rfpt");
    assert_eq!(rec.metadata["mode"], "lockstep");
    let embedded = rec.scenario().unwrap();
    assert_eq!(embedded.duration, 2.0);
    let kinds: Vec<String> = rec.events().unwrap().into_iter().map(|e| e.kind).collect();
    assert_eq!(kinds, ["start", "stop"]);
}

#[test]
fn two_lockstep_runs_are_identical_but_for_timing() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    let cfg = workspace().join("configs/paper/rfpt-disturbed.toml");
    run_lockstep(Some(&cfg), Some(1.0), &a);
    run_lockstep(Some(&cfg), Some(1.0), &b);
    let (ra, rb) = (Recording::open(&a).unwrap(), Recording::open(&b).unwrap());
    for ch in recording::channels::CHANNELS.iter().map(|c| c.name) {
        if channels::wall_clock().any(|w| w == ch) {
            assert_eq!(ra.messages(ch).len(), rb.messages(ch).len());
            continue;
        }
        assert!(!ra.messages(ch).is_empty(), "{ch}");
        assert_eq!(ra.messages(ch), rb.messages(ch), "{ch} differs");
    }
    assert_eq!(ra.config, rb.config);
}

#[test]
fn bad_config_is_one_line_exit_2_and_leaves_no_service() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("unknown.toml", "[plant]\nmas = 5\n", "mas"),
        (
            "negative.toml",
            "[plant.parameters]\ninertia = 50\nmass = -5\nspring-stiffness = 50\nspring-rest-length = 1\ngravity = 9.81\n",
            "plant.parameters.mass",
        ),
        ("nan.toml", "period = nan\n", "period"),
        ("period.toml", "period = -1e-3\n", "period"),
    ];
    for (name, text, key) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let ns = namespace("bad");
        let out = rig(&[
            "run",
            path.to_str().unwrap(),
            "--namespace",
            &ns,
            "--output",
            dir.path().join("x.mcap").to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{name}: {err}");
        assert!(err.contains(name) && err.contains(key), "{name}: {err}");
        assert!(!dir.path().join("x.mcap").exists());
    }
    let out = rig(&["run", dir.path().join("missing.toml").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.toml"));
}

/// The three processes started by hand, plant first and recorder last, find each other.
#[test]
fn processes_started_by_hand_in_any_order_find_each_other() {
    use std::process::Command;
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("short.toml");
    std::fs::write(
        &cfg,
        "name = \"short\"\nduration = 0.5\n[controller]\nlaw = \"sliding-mode\"\n",
    )
    .unwrap();
    let out = dir.path().join("hand.mcap");
    let ns = namespace("hand");
    let common = ["--config", cfg.to_str().unwrap(), "--namespace", &ns];
    let mut plant = Command::new(rig_tests::bin("rig-plant"))
        .args(common)
        .spawn()
        .unwrap();
    let mut controller = Command::new(rig_tests::bin("rig-controller"))
        .args(common)
        .spawn()
        .unwrap();
    let recorder = Command::new(rig_tests::bin("rig-recorder"))
        .args(common)
        .args(["--output", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        recorder.status.success(),
        "{}",
        String::from_utf8_lossy(&recorder.stderr)
    );
    assert!(plant.wait().unwrap().success());
    assert!(controller.wait().unwrap().success());
    let rec = Recording::open(&out).unwrap();
    assert_eq!(rec.states().unwrap().len(), 501);
    assert_eq!(rec.diagnostics().unwrap()[10].law, "sliding-mode");
}

/// A second rig on a namespace in use fails with a clear error; Ctrl-C (SIGINT) on the first
/// ends it early with a complete, readable recording.
#[test]
fn second_rig_on_a_namespace_is_refused_and_sigint_finishes_the_recording() {
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("long.mcap");
    let ns = namespace("busy");
    let mut first = Command::new(rig_tests::bin("rig"))
        .args([
            "run",
            "--mode",
            "realtime",
            "--duration",
            "120",
            "--namespace",
            &ns,
            "--output",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // In use once the topics exist (the recorder may create its file before it opens them).
    let in_use = || {
        bus::RigNode::new(
            &bus::Namespace::new(&ns).unwrap(),
            "t-look",
            bus::Qos::Lockstep,
        )
        .and_then(|n| n.namespace_in_use())
        .unwrap_or(false)
    };
    while !(out.exists() && in_use()) {
        assert!(
            first.try_wait().unwrap().is_none(),
            "the first rig ended early"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let second = rig(&[
        "run",
        "--duration",
        "1",
        "--namespace",
        &ns,
        "--output",
        dir.path().join("second.mcap").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success());
    assert!(err.contains(&ns) && err.contains("in use"), "{err}");

    // Interrupt it wherever it is (waiting for peers or ticking): either way it must end
    // cleanly with a finished recording.
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(first.id() as i32),
        nix::sys::signal::Signal::SIGINT,
    )
    .unwrap();
    let status = first.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let rec = Recording::open(&out).unwrap();
    let states = rec.states().unwrap();
    if let Some(last) = states.last() {
        assert_ne!(
            last.status & bus::wire::status::FINAL,
            0,
            "the last state is final"
        );
        assert!(states.len() < 120_001);
    }
    let stop = rec.events().unwrap().into_iter().last().unwrap();
    assert_eq!(stop.kind, "stop");
}
