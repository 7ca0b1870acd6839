//! Helpers for the end-to-end tests: locate the workspace's binaries, give every test its own
//! namespace, run `rig` and read what it recorded.
//!
//! Cargo builds every binary of the workspace before it runs any test (each binary's package
//! has integration tests), so the binaries sit next to the test executable's `deps/` folder.

use std::collections::BTreeMap;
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

/// Skips the test `test`, which needs something this machine lacks (`why`), saying so; with
/// `CI` set (`.ci/run` installs everything the tests need) it fails instead, so that a test
/// cannot pass on CI by not running.
pub fn skip(test: &str, why: &str) {
    assert!(
        std::env::var_os("CI").is_none(),
        "{test} cannot run: {why}; CI must provide it"
    );
    eprintln!("SKIPPED {test}: {why}");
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

/// Copies the recording `from` to `to` with the mcap crate's own writer and `options`, as
/// another tool would: every channel with its messages, each message's log time passed through
/// `retime(channel, index, log_time)`, then the scenario and the `rig` metadata. Without
/// `channels`, no channel and no message: an empty recording of the same scenario.
pub fn copy_recording(
    from: &Path,
    to: &Path,
    options: mcap::WriteOptions,
    channels: bool,
    retime: impl Fn(&str, usize, u64) -> u64,
) {
    let rec = recorder::Recording::open(from).expect("a readable recording");
    let file = std::io::BufWriter::new(std::fs::File::create(to).expect("a writable copy"));
    let mut w = options.create(file).expect("an MCAP writer");
    let scenario = rec.scenario().expect("its scenario");
    for c in recorder::channels::CHANNELS.iter().filter(|_| channels) {
        let schema = w
            .add_schema(c.schema_name, "jsonschema", &(c.schema)(&scenario))
            .unwrap();
        let id = w
            .add_channel(schema, c.name, "json", &BTreeMap::new())
            .unwrap();
        for (i, m) in rec.messages(c.name).iter().enumerate() {
            let time = retime(c.name, i, m.log_time);
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: i as u32,
                log_time: time,
                publish_time: time,
            };
            w.write_to_known_channel(&header, &m.data).unwrap();
        }
    }
    w.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: recorder::CONFIG_ATTACHMENT.to_string(),
        media_type: "application/toml".to_string(),
        data: rec.config.as_bytes().into(),
    })
    .unwrap();
    w.write_metadata(&mcap::records::Metadata {
        name: recorder::METADATA_NAME.to_string(),
        metadata: rec.metadata.clone(),
    })
    .unwrap();
    w.finish().unwrap();
}
