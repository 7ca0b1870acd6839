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
    let rec = recording::Recording::open(from).expect("a readable recording");
    let file = std::io::BufWriter::new(std::fs::File::create(to).expect("a writable copy"));
    let mut w = options.create(file).expect("an MCAP writer");
    let scenario = rec.scenario().expect("its scenario");
    for c in recording::channels::CHANNELS.iter().filter(|_| channels) {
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
        name: recording::CONFIG_ATTACHMENT.to_string(),
        media_type: "application/toml".to_string(),
        data: rec.config.as_bytes().into(),
    })
    .unwrap();
    w.write_metadata(&mcap::records::Metadata {
        name: recording::METADATA_NAME.to_string(),
        metadata: rec.metadata.clone(),
    })
    .unwrap();
    w.finish().unwrap();
}

/// A view of one process's heartbeats on a namespace, from outside the rig: which tick it has
/// handled, whether it still beats. It only subscribes to the heartbeat (which never blocks
/// its publisher), so it changes nothing in the run it watches.
#[derive(Debug)]
pub struct Heartbeats {
    // Declared first: dropped before the node it belongs to.
    subscriber: bus::ports::RigSubscriber<bus::HeartbeatV1>,
    _node: bus::RigNode,
    pub last: Option<bus::HeartbeatV1>,
}

impl Heartbeats {
    /// Watches `role` on `namespace`; a process that starts later is seen once it beats.
    pub fn of(namespace: &str, role: bus::Role) -> Self {
        let ns = bus::Namespace::new(namespace).expect("a valid namespace");
        let node =
            bus::RigNode::new(&ns, "test-observer", bus::Qos::Realtime).expect("an iceoryx2 node");
        let subscriber = node
            .heartbeat(role)
            .and_then(|t| t.subscriber(bus::ports::ROLE_BUFFER))
            .expect("the heartbeat topic");
        Self {
            subscriber,
            _node: node,
            last: None,
        }
    }

    /// Takes what arrived; true when a new heartbeat came.
    pub fn update(&mut self) -> bool {
        let mut new = false;
        while let Some(h) = bus::ports::take(&self.subscriber).expect("a heartbeat") {
            new = true;
            self.last = Some(h);
        }
        new
    }

    /// The newest tick reported, if any.
    pub fn tick(&self) -> Option<u64> {
        self.last
            .map(|h| h.tick)
            .filter(|t| *t != bus::wire::NO_COMMAND)
    }

    /// Waits until the process reports a tick of at least `tick`: the run is under way. Fails
    /// the test after `secs` (a generous bound, not a measurement).
    pub fn wait_for_tick(&mut self, tick: u64, secs: u64) -> u64 {
        let until = std::time::Instant::now() + std::time::Duration::from_secs(secs);
        loop {
            self.update();
            if let Some(t) = self.tick().filter(|t| *t >= tick) {
                return t;
            }
            assert!(
                std::time::Instant::now() < until,
                "no heartbeat reported tick {tick} within {secs} s (last: {:?})",
                self.last
            );
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }

    /// Waits for the next heartbeat after the newest seen (the process beats); fails the test
    /// after `secs`.
    pub fn wait_for_beat(&mut self, secs: u64) -> bus::HeartbeatV1 {
        let until = std::time::Instant::now() + std::time::Duration::from_secs(secs);
        let seen = self.last.map(|h| h.sequence);
        loop {
            self.update();
            if let Some(h) = self.last.filter(|h| Some(h.sequence) != seen) {
                return h;
            }
            assert!(
                std::time::Instant::now() < until,
                "no new heartbeat within {secs} s (last: {:?})",
                self.last
            );
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }
}

/// A rig process started by hand, its stderr kept in a file; killed when dropped.
#[derive(Debug)]
pub struct Proc {
    pub child: std::process::Child,
    pub stderr: PathBuf,
}

impl Proc {
    /// `name --config cfg --namespace ns args...`, its stderr in a file in `dir`.
    pub fn start(name: &str, cfg: &Path, ns: &str, dir: &Path, args: &[&str]) -> Proc {
        let stderr = dir.join(format!("{name}-{}.err", namespace("e")));
        let child = Command::new(bin(name))
            .args([
                "--config",
                cfg.to_str().expect("utf-8 path"),
                "--namespace",
                ns,
            ])
            .args(args)
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::null())
            .stderr(std::fs::File::create(&stderr).expect("a stderr file"))
            .spawn()
            .expect("the process starts");
        Proc { child, stderr }
    }

    pub fn pid(&self) -> nix::unistd::Pid {
        nix::unistd::Pid::from_raw(self.child.id() as i32)
    }

    pub fn signal(&self, s: nix::sys::signal::Signal) {
        nix::sys::signal::kill(self.pid(), s).expect("the process exists");
    }

    /// Waits for the process to end, failing the test after `secs`.
    pub fn wait(&mut self, secs: u64) -> std::process::ExitStatus {
        let until = std::time::Instant::now() + std::time::Duration::from_secs(secs);
        loop {
            if let Some(status) = self.child.try_wait().expect("wait") {
                return status;
            }
            if std::time::Instant::now() > until {
                let _ = self.child.kill();
                panic!("still running after {secs} s; stderr:\n{}", self.err());
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    }

    pub fn err(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
