//! The rig's own processes, started by the bench: each through `rig-bench-helper rusage`, which
//! reports the process's peak RSS, with or without the recorder (the bench drains the topics
//! itself then, without encoding anything).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use bus::wire::heartbeat;
use bus::{Namespace, RigNode, Role};
use recording::channels::{Format, Sample};
use runtime::peers::{Peers, Watch};
use runtime::supervise::{Children, sibling_binary};
use runtime::{Backoff, Clock, MonotonicClock};
use scenario::Scenario;

use crate::BenchError;
use crate::roundtrip::TempDir;

/// What one run of the processes gave.
#[derive(Debug)]
pub struct Ran {
    /// From starting the processes until the last one ended.
    pub wall: Duration,
    /// Peak RSS per process [kB].
    pub peak_rss_kb: BTreeMap<&'static str, u64>,
    /// The recording, when the recorder ran.
    pub recording: Option<PathBuf>,
    /// States from the first to the last, and the time between their publication [ns]
    /// (the loop's own rate, without process start and end).
    pub states: u64,
    pub first_to_last_ns: u64,
}

impl Ran {
    /// Ticks per second of the loop, first state to last.
    pub fn loop_rate(&self) -> f64 {
        rate(self.states, self.first_to_last_ns)
    }
}

/// Ticks per second of `states` published over `first_to_last_ns`, first to last.
pub(crate) fn rate(states: u64, first_to_last_ns: u64) -> f64 {
    if first_to_last_ns == 0 {
        return 0.0;
    }
    (states.saturating_sub(1)) as f64 / (first_to_last_ns as f64 * 1e-9)
}

/// The processes of a run, in the order they are started.
fn processes(with_recorder: bool) -> &'static [&'static str] {
    if with_recorder {
        &["rig-recorder", "rig-controller", "rig-plant"]
    } else {
        &["rig-controller", "rig-plant"]
    }
}

/// Runs `scenario` through the real processes in `dir`.
pub fn run(scenario: &Scenario, dir: &TempDir, with_recorder: bool) -> Result<Ran, BenchError> {
    run_in(scenario, dir, with_recorder, None, Format::Json)
}

/// [`run`] with `controller` (a program and its first arguments; it is given `--config FILE
/// --namespace NS`) in place of `rig-controller`: a user's controller through libhilrig.
pub fn run_with(
    scenario: &Scenario,
    dir: &TempDir,
    with_recorder: bool,
    controller: Option<&[std::ffi::OsString]>,
) -> Result<Ran, BenchError> {
    run_in(scenario, dir, with_recorder, controller, Format::Json)
}

/// [`run_with`], the recorder writing recording format `format`.
pub fn run_in(
    scenario: &Scenario,
    dir: &TempDir,
    with_recorder: bool,
    controller: Option<&[std::ffi::OsString]>,
    format: Format,
) -> Result<Ran, BenchError> {
    let namespace = crate::fresh_namespace("run")?;
    let config = dir.0.join(format!("{namespace}.toml"));
    std::fs::write(&config, scenario.to_toml())
        .map_err(|e| BenchError::io("writing the scenario", e))?;
    let output = dir.0.join(format!("{namespace}.mcap"));
    let exe = crate::helper_binary()?;
    let started = Instant::now();
    let mut children = Children::new();
    for name in processes(with_recorder) {
        let mut cmd = Command::new(&exe);
        if let (Some(program), true) = (controller, *name == "rig-controller") {
            cmd.arg("rusage")
                .arg(rss_file(dir, &namespace, name))
                .arg("--")
                .args(program)
                .arg("--config")
                .arg(&config)
                .arg("--namespace")
                .arg(namespace.as_str())
                .stdin(Stdio::null())
                .stdout(Stdio::null());
            children
                .spawn_quiet(name, &mut cmd)
                .map_err(|e| BenchError::io(&format!("starting {name}"), e))?;
            continue;
        }
        let binary = sibling_binary(name).map_err(|e| BenchError::io("locating the rig", e))?;
        cmd.arg("rusage")
            .arg(rss_file(dir, &namespace, name))
            .arg("--")
            .arg(binary)
            .arg("--config")
            .arg(&config)
            .arg(format!("--namespace={namespace}"))
            .args(["--peer-timeout", "30"])
            .stdin(Stdio::null())
            .stdout(Stdio::null());
        if *name == "rig-recorder" {
            cmd.arg("--output")
                .arg(&output)
                .arg(format!("--format={format}"));
        }
        children
            .spawn_quiet(name, &mut cmd)
            .map_err(|e| BenchError::io(&format!("starting {name}"), e))?;
    }
    let drained = if with_recorder {
        None
    } else {
        Some(drain(&namespace, scenario, &mut children)?)
    };
    // A realtime run takes its duration in wall time: the stop request comes only well after.
    children
        .finish(Duration::from_secs_f64(60.0 + scenario.duration))
        .map_err(|e| BenchError::io("waiting for the rig", e))?;
    let wall = started.elapsed();
    for name in processes(with_recorder) {
        match children.status(name) {
            Some(s) if s.success() => {}
            status => {
                let said = children.last_line(name).unwrap_or_default();
                return Err(BenchError::Failed(format!(
                    "{name} failed ({status:?}): {said}"
                )));
            }
        }
    }
    let mut peak_rss_kb = BTreeMap::new();
    for name in processes(with_recorder) {
        let path = rss_file(dir, &namespace, name);
        let kb = std::fs::read_to_string(&path)
            .ok()
            .and_then(|s| s.trim().parse().ok())
            .ok_or_else(|| BenchError::Failed(format!("no peak RSS for {name}")))?;
        peak_rss_kb.insert(*name, kb);
    }
    let _ = std::fs::remove_file(&config);
    let (states, first_to_last_ns) = match drained {
        Some(d) => d,
        None => timing(&output)?,
    };
    Ok(Ran {
        wall,
        peak_rss_kb,
        recording: with_recorder.then_some(output),
        states,
        first_to_last_ns,
    })
}

fn rss_file(dir: &TempDir, namespace: &Namespace, name: &str) -> PathBuf {
    dir.0.join(format!("{namespace}-{name}.rss"))
}

/// States recorded and the time from the first to the last one's publication.
pub(crate) fn timing(recording: &Path) -> Result<(u64, u64), BenchError> {
    let r = recording::Recording::open_only(recording, &[recording::channels::TIMING])?;
    let timing = r.timing()?;
    match (timing.first(), timing.last()) {
        (Some(a), Some(b)) => Ok((
            timing.len() as u64,
            // Offsets from the run's start [ns] (format 2); never negative between these two.
            b.state_published_ns
                .saturating_sub(a.state_published_ns)
                .max(0) as u64,
        )),
        _ => Err(BenchError::Failed("the recording has no timing".into())),
    }
}

/// Stands in for the recorder: takes every sample of every topic, encodes nothing. Returns the
/// states taken and the time between the first and the last one's publication.
fn drain(
    namespace: &Namespace,
    scenario: &Scenario,
    children: &mut Children,
) -> Result<(u64, u64), BenchError> {
    let node = RigNode::new(
        namespace,
        "bench-recorder",
        runtime::process::qos(scenario.mode),
    )?;
    // The plant starts once the recorder's heartbeat says it is ready.
    let mut peers = Peers::join(
        &node,
        Role::Recorder,
        scenario,
        (runtime::peers::DEFAULT_PEER_TIMEOUT * 1e9) as u64,
    )?;
    let mut clock = MonotonicClock;
    let topics = recorder::process::open(&node)?;
    let started = Instant::now();
    while !recorder::process::publishers_ready(&topics) {
        while peers.poll(clock.now_ns(), bus::wire::NO_COMMAND)?.is_some() {}
        let _ = children.poll();
        if children.all_ended() || started.elapsed() > Duration::from_secs(30) {
            return Err(BenchError::Failed(
                "the plant and controller never published".into(),
            ));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut sources = recorder::process::subscribe(topics, node.qos().recorder_buffer())?;
    peers.raise(heartbeat::READY);
    let mut backoff = Backoff::with_max_sleep(Duration::from_micros(500));
    let (mut first, mut last, mut states) = (None, 0u64, 0u64);
    let mut final_tick = None;
    // The newest tick of every topic; the state's slot stays unused.
    let mut answered = [0u64; bus::topics::ALL.len()];
    loop {
        let mut got = false;
        while peers.poll(clock.now_ns(), bus::wire::NO_COMMAND)?.is_some() {}
        for source in sources.iter_mut() {
            while let Some(sample) = source.take()? {
                got = true;
                match sample {
                    Sample::State(s) => {
                        first.get_or_insert(s.published_ns);
                        last = s.published_ns;
                        states += 1;
                        if s.is_final() {
                            final_tick = Some(s.tick);
                        }
                    }
                    answer => {
                        if let Some(slot) =
                            bus::topics::ALL.iter().position(|t| *t == answer.topic())
                        {
                            answered[slot] = answer.tick();
                        }
                    }
                }
            }
        }
        if final_tick.is_some_and(|f| {
            bus::topics::ALL
                .iter()
                .zip(answered)
                .all(|(t, a)| *t == bus::PLANT_STATE.name() || a >= f)
        }) {
            break;
        }
        if got {
            backoff.reset();
        } else {
            if started.elapsed() > Duration::from_secs(120) {
                return Err(BenchError::Failed("the run did not end".into()));
            }
            backoff.snooze(&mut clock);
        }
    }
    peers.raise(heartbeat::FINISHED);
    let _ = peers.poll(clock.now_ns(), bus::wire::NO_COMMAND);
    Ok((states, last - first.unwrap_or(last)))
}

/// `rig-bench-helper rusage FILE -- PROGRAM ARGS...`: runs the program, writes its peak RSS
/// [kB] to FILE, and exits as it did.
pub fn rusage(out: &Path, command: &[std::ffi::OsString]) -> Result<i32, BenchError> {
    let (program, args) = command
        .split_first()
        .ok_or_else(|| BenchError::Failed("no program to run".into()))?;
    let status = Command::new(program)
        .args(args)
        .status()
        .map_err(|e| BenchError::io(&format!("starting {}", program.to_string_lossy()), e))?;
    let usage = nix::sys::resource::getrusage(nix::sys::resource::UsageWho::RUSAGE_CHILDREN)
        .map_err(|e| BenchError::Failed(format!("getrusage: {e}")))?;
    // Linux reports ru_maxrss in kB.
    std::fs::write(out, format!("{}\n", usage.max_rss()))
        .map_err(|e| BenchError::io("writing the peak RSS", e))?;
    use std::os::unix::process::ExitStatusExt;
    Ok(status
        .code()
        .unwrap_or_else(|| 128 + status.signal().unwrap_or(0)))
}
