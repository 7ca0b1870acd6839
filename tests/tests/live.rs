//! The live view end to end: `rig run --live` serves the recorder's channels over the Foxglove
//! WebSocket protocol, and a real Foxglove client (`tests/viewer/live-client.mjs`, the
//! `@foxglove/ws-protocol` client offering `foxglove.sdk.v1`) subscribes to every advertised
//! channel and validates its messages against their schemas.
//!
//! Needs `node` and `tests/viewer/node_modules` (`npm ci --prefix tests/viewer`, which `.ci/run`
//! does); without them the test says so and skips, except under CI (`CI` set), where it fails.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc;

use recording::Recording;
use recording::channels::{self, CHANNELS};
use rig_tests::{namespace, workspace};

/// Why the live test cannot run here, if it cannot.
fn missing_node() -> Option<String> {
    let viewer = workspace().join("tests/viewer");
    match Command::new("node").arg("--version").output() {
        Ok(out) if out.status.success() => {}
        _ => return Some("`node` is not on the PATH".into()),
    }
    if !viewer.join("node_modules/@foxglove/ws-protocol").exists() {
        return Some(format!(
            "{} has no node_modules: run `npm ci --prefix tests/viewer`",
            viewer.display()
        ));
    }
    None
}

/// A realtime run of 3 s with the live view on a free port, lingering until told to stop; the
/// client connects as soon as the recorder serves, so it sees the run live, and whatever it
/// subscribes to late it gets latched. Every advertised channel (all of the recording's) must
/// deliver a valid message, and the 1 kHz channels must come thinned to the viewer rate.
#[test]
fn a_foxglove_client_gets_valid_messages_on_every_channel() {
    if let Some(why) = missing_node() {
        rig_tests::skip(
            "a_foxglove_client_gets_valid_messages_on_every_channel",
            &why,
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("live.mcap");
    let ns = namespace("live");
    let mut rig = Command::new(rig_tests::bin("rig"))
        .args([
            "run",
            "--mode",
            "realtime",
            "--duration",
            "3",
            "--namespace",
            &ns,
            "--live",
            "127.0.0.1:0",
            "--live-linger",
            "600",
            "--output",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The recorder says where it serves before it waits for its peers.
    let (lines_tx, lines) = mpsc::channel();
    let stderr = BufReader::new(rig.stderr.take().unwrap());
    let reader = std::thread::spawn(move || {
        for line in stderr.lines().map_while(Result::ok) {
            let _ = lines_tx.send(line);
        }
    });
    let mut seen = Vec::new();
    let url = loop {
        let Ok(line) = lines.recv() else {
            panic!(
                "rig ended without serving the live view:\n{}",
                seen.join("\n")
            );
        };
        if let Some(at) = line.find("live view on ws://") {
            let rest = &line[at + "live view on ".len()..];
            break rest.split_whitespace().next().unwrap().to_string();
        }
        seen.push(line);
    };
    let client = Command::new("node")
        .arg(workspace().join("tests/viewer/live-client.mjs"))
        .arg(&url)
        .args(["--timeout", "300", "--min-channels"])
        .arg(CHANNELS.len().to_string())
        .output()
        .unwrap();
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(rig.id() as i32),
        nix::sys::signal::Signal::SIGINT,
    )
    .unwrap();
    let status = rig.wait().unwrap();
    reader.join().unwrap();
    let report = String::from_utf8_lossy(&client.stdout);
    eprintln!("{report}rig: {status}");
    assert!(
        client.status.success(),
        "live client ({}):\n{report}{}",
        client.status,
        String::from_utf8_lossy(&client.stderr)
    );
    assert!(report.contains("subprotocol foxglove.sdk.v1"), "{report}");
    let rec = Recording::open(&out).unwrap();
    for c in &CHANNELS {
        let line = report
            .lines()
            .find(|l| l.starts_with(&format!("{}: ", c.name)))
            .unwrap_or_else(|| panic!("{} was not advertised:\n{report}", c.name));
        assert!(line.ends_with(", ok"), "{line}");
        assert!(
            line.contains(&format!("schema {}, json", c.schema_name)),
            "{line}"
        );
        // Samples thinned: at most one message per viewer tick of the recording, plus the
        // latched one (events all go out).
        if c.source == channels::Source::Recorder {
            continue;
        }
        let n: usize = line[c.name.len() + 2..]
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        let viewer_ticks = rec.messages(channels::TRANSFORMS).len();
        assert!(
            n <= viewer_ticks + 1,
            "{line}: more than {viewer_ticks} viewer ticks"
        );
    }
    // Interrupted while lingering after a completed run, or during the run: either way the
    // recording is finished.
    let stop = rec.events().unwrap().pop().unwrap();
    assert_eq!(stop.kind, "stop");
    match status.code() {
        Some(0) => assert_eq!(stop.detail, "completed"),
        Some(130) => assert_ne!(stop.detail, "completed"),
        other => panic!("rig ended with {other:?}"),
    }
}
