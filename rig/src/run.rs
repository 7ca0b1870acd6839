//! `rig run`: spawns plant, controller and recorder on one namespace, waits for them, reaps
//! them, forwards Ctrl-C so the recording is finished cleanly, and summarises the recording.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use bus::ports::{self, RigNode};
use bus::{Namespace, Scenario};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use recorder::Recording;

use crate::cli::RunArgs;

/// The scenario `rig run` uses without a config file.
pub const DEFAULT_SCENARIO: &str = include_str!("../../configs/paper/rfpt-disturbed.toml");

pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    let mut scenario = match &args.config {
        Some(path) => Scenario::load(path)?,
        None => Scenario::from_toml(DEFAULT_SCENARIO, "<embedded rfpt-disturbed.toml>")?,
    };
    let source = args
        .config
        .as_ref()
        .map_or("embedded default".to_string(), |p| p.display().to_string());
    if let Some(mode) = args.mode {
        scenario.mode = mode.into();
    }
    if let Some(d) = args.duration {
        scenario.duration = d;
    }
    scenario.validate("command line")?;
    let namespace = Namespace::new(&args.namespace)?;
    let output = match args.output {
        Some(o) => o,
        None => free_name(&scenario),
    };
    let options = RunOptions {
        namespace,
        output,
        quiet: args.quiet,
    };
    if !options.quiet {
        say!(
            "rig: {} ({}, {}, {} s, {} law) on namespace `{}` -> {}",
            display_name(&scenario),
            source,
            scenario.mode.as_str(),
            scenario.duration,
            scenario.controller.law.as_str(),
            options.namespace,
            options.output.display()
        );
    }
    let outcome = run_scenario(&scenario, &options)?;
    let summary = Summary::of(&Recording::open(&options.output)?)?;
    summary.print(&options.output, outcome.wall);
    Ok(if outcome.interrupted {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

/// How one rig run is set up, beyond its scenario.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub namespace: Namespace,
    pub output: PathBuf,
    pub quiet: bool,
}

/// How the three processes ended.
#[derive(Debug, Clone, Copy)]
pub struct Outcome {
    pub wall: Duration,
    pub interrupted: bool,
}

fn display_name(s: &Scenario) -> &str {
    if s.name.is_empty() {
        s.controller.law.as_str()
    } else {
        &s.name
    }
}

/// `<name>.mcap`, or `<name>-N.mcap` for the first N not taken: never overwrite by default.
fn free_name(s: &Scenario) -> PathBuf {
    let base = display_name(s);
    let first = PathBuf::from(format!("{base}.mcap"));
    if !first.exists() {
        return first;
    }
    (1..)
        .map(|n| PathBuf::from(format!("{base}-{n}.mcap")))
        .find(|p| !p.exists())
        .expect("some name is free")
}

/// The three processes, in the order they are started and stopped.
const PROCESSES: [&str; 3] = ["rig-recorder", "rig-controller", "rig-plant"];

/// Where the process binaries are: next to this executable (cargo puts all of a workspace's
/// binaries in one folder).
pub fn binary(name: &str) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the rig executable")?;
    let path = exe.with_file_name(name);
    if !path.exists() {
        bail!(
            "{} not found next to {}: build the whole workspace (`cargo build --release`)",
            name,
            exe.display()
        );
    }
    Ok(path)
}

/// Runs one scenario through the three real processes and waits until all have ended.
pub fn run_scenario(scenario: &Scenario, options: &RunOptions) -> anyhow::Result<Outcome> {
    let stop = ports::stop_flag_on_signals();
    // Creating a node cleans up after dead rigs; a service that still exists then is live.
    let node = RigNode::new(&options.namespace, "rig", scenario.mode)?;
    if node.namespace_in_use()? {
        bail!(
            "namespace `{}` is already in use by another rig; stop it or pick another --namespace",
            options.namespace
        );
    }
    drop(node);
    let config = ConfigFile::write(scenario, &options.namespace)?;
    let started = Instant::now();
    let mut children: Vec<(&str, Child)> = Vec::new();
    for name in PROCESSES {
        let mut cmd = Command::new(binary(name)?);
        cmd.arg("--config")
            .arg(&config.path)
            .arg("--namespace")
            .arg(options.namespace.as_str())
            .stdin(Stdio::null());
        // A peer that never appears must not hang the run.
        cmd.arg("--peer-timeout").arg("30");
        if name == "rig-recorder" {
            cmd.arg("--output").arg(&options.output);
        }
        if options.quiet {
            cmd.stderr(Stdio::null());
        }
        match cmd.spawn() {
            Ok(child) => children.push((name, child)),
            Err(e) => {
                stop_all(&mut children);
                return Err(e).with_context(|| format!("starting {name}"));
            }
        }
    }
    let mut failed: Option<String> = None;
    let mut interrupted = false;
    let mut forwarded = false;
    let mut done = [false; 3];
    while done.iter().any(|d| !d) {
        if stop.load(Ordering::Relaxed) && !forwarded {
            // The terminal sent SIGINT to the whole group already; forwarding covers `kill`.
            interrupted = true;
            forwarded = true;
            signal_all(&children, Signal::SIGINT, &done);
        }
        for (i, (name, child)) in children.iter_mut().enumerate() {
            if done[i] {
                continue;
            }
            if let Some(status) = child.try_wait()? {
                done[i] = true;
                if !status.success() && failed.is_none() {
                    failed = Some(format!("{name} failed ({status})"));
                }
            }
        }
        if failed.is_some() {
            // Stop the plant first so the recorder still gets a final state if it can.
            signal_all(&children, Signal::SIGINT, &done);
            reap_or_kill(&mut children, &mut done, Duration::from_secs(3));
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let wall = started.elapsed();
    if let Some(f) = failed {
        bail!(
            "{f}; the recording {} may be incomplete",
            options.output.display()
        );
    }
    Ok(Outcome { wall, interrupted })
}

fn signal_all(children: &[(&str, Child)], signal: Signal, done: &[bool; 3]) {
    for (i, (_, child)) in children.iter().enumerate().rev() {
        if !done[i] {
            let _ = kill(Pid::from_raw(child.id() as i32), signal);
        }
    }
}

/// Waits up to `grace` for the remaining children, then kills them; always reaps.
fn reap_or_kill(children: &mut [(&str, Child)], done: &mut [bool; 3], grace: Duration) {
    let until = Instant::now() + grace;
    while Instant::now() < until && done.iter().any(|d| !d) {
        for (i, (_, child)) in children.iter_mut().enumerate() {
            if !done[i] && matches!(child.try_wait(), Ok(Some(_))) {
                done[i] = true;
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    for (i, (_, child)) in children.iter_mut().enumerate() {
        if !done[i] {
            let _ = child.kill();
            let _ = child.wait();
            done[i] = true;
        }
    }
}

fn stop_all(children: &mut Vec<(&str, Child)>) {
    for (_, child) in children.iter_mut() {
        let _ = child.kill();
        let _ = child.wait();
    }
    children.clear();
}

/// The resolved scenario, written for the child processes and removed afterwards.
pub(crate) struct ConfigFile {
    pub(crate) path: PathBuf,
}

impl ConfigFile {
    pub(crate) fn write(scenario: &Scenario, namespace: &Namespace) -> anyhow::Result<Self> {
        let path =
            std::env::temp_dir().join(format!("hilrig-{}-{}.toml", namespace, std::process::id()));
        std::fs::write(&path, scenario.to_toml())
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(Self { path })
    }
}

impl Drop for ConfigFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The numbers `rig run` prints after a run, read back from the recording.
#[derive(Debug, Clone)]
pub struct Summary {
    pub ticks: usize,
    pub commands: usize,
    pub diagnostics: usize,
    pub logical_duration: f64,
    pub rms_error: [f64; 2],
    pub missed: u64,
    pub late: u64,
    pub gaps: usize,
    pub stop: String,
}

impl Summary {
    pub fn of(rec: &Recording) -> anyhow::Result<Self> {
        let states = rec.states()?;
        let diags = rec.diagnostics()?;
        let events = rec.events()?;
        let mut sum = [0.0; 2];
        let mut n = 0usize;
        for (s, d) in states.iter().zip(&diags) {
            if s.tick != d.tick {
                continue;
            }
            for i in 0..2 {
                let e = s.q[i] - d.q_nominal[i];
                sum[i] += e * e;
            }
            n += 1;
        }
        let last = states.last();
        Ok(Self {
            ticks: states.len(),
            commands: rec.commands()?.len(),
            diagnostics: diags.len(),
            logical_duration: last.map_or(0.0, |s| s.t),
            rms_error: sum.map(|x| (x / n.max(1) as f64).sqrt()),
            missed: last.map_or(0, |s| s.missed_commands),
            late: last.map_or(0, |s| s.late_commands),
            gaps: events.iter().filter(|e| e.kind == "gap").count(),
            stop: events
                .iter()
                .rev()
                .find(|e| e.kind == "stop")
                .map_or("no stop event".into(), |e| e.detail.clone()),
        })
    }

    fn print(&self, output: &Path, wall: Duration) {
        say!(
            "rig: {}: {} states, {} commands, {} diagnostics over {:.3} s logical in {:.2} s wall",
            self.stop,
            self.ticks,
            self.commands,
            self.diagnostics,
            self.logical_duration,
            wall.as_secs_f64()
        );
        say!(
            "rig: RMS tracking error: q1 {:.3e} rad, q2 {:.3e} m",
            self.rms_error[0],
            self.rms_error[1]
        );
        say!(
            "rig: deadline misses {}, late commands {}, recording gaps {}",
            self.missed,
            self.late,
            self.gaps
        );
        say!("rig: recording: {}", output.display());
    }
}
