//! `rig run`: spawns plant, controller and recorder on one namespace, waits for them, reaps
//! them, forwards Ctrl-C so the recording is finished cleanly, and summarises the recording.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use bus::{Namespace, RigNode};
use nix::sys::signal::Signal;
use recorder::Recording;
use runtime::supervise::{Children, sibling_binary};
use scenario::Scenario;

use crate::cli::RunArgs;
use crate::report::ErrorStats;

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
        live: args.live.map(|addr| Live {
            addr,
            linger: args.live_linger,
        }),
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
    // Ctrl-C after a completed run (the live view lingering) interrupted nothing.
    Ok(if outcome.interrupted && summary.stop != "completed" {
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
    /// Serve the live view from the recorder.
    pub live: Option<Live>,
}

/// The live view of a run: where, and how long it outlives the run [s].
#[derive(Debug, Clone, Copy)]
pub struct Live {
    pub addr: SocketAddr,
    pub linger: f64,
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

/// The three processes, in the order they are started.
const PROCESSES: [&str; 3] = ["rig-recorder", "rig-controller", "rig-plant"];

/// Where a process binary is, with an error that says how to build it.
pub fn binary(name: &str) -> anyhow::Result<PathBuf> {
    Ok(sibling_binary(name)?)
}

/// Runs one scenario through the three real processes and waits until all have ended.
pub fn run_scenario(scenario: &Scenario, options: &RunOptions) -> anyhow::Result<Outcome> {
    let stop = runtime::signals::stop_flag();
    // Creating a node cleans up after dead rigs; a service that still exists then is live.
    let node = RigNode::new(
        &options.namespace,
        "rig",
        runtime::process::qos(scenario.mode),
    )?;
    if node.namespace_in_use()? {
        bail!(
            "namespace `{}` is already in use by another rig; stop it or pick another --namespace",
            options.namespace
        );
    }
    drop(node);
    let config = ConfigFile::write(scenario, &options.namespace)?;
    let started = Instant::now();
    let mut children = Children::new();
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
            if let Some(live) = options.live {
                cmd.arg(format!("--live={}", live.addr))
                    .arg(format!("--live-linger={}", live.linger));
            }
        }
        if options.quiet {
            cmd.stderr(Stdio::null());
        }
        children
            .spawn(name, &mut cmd)
            .with_context(|| format!("starting {name}"))?;
    }
    let mut failed: Option<String> = None;
    let mut interrupted = false;
    while !children.all_ended() {
        if stop.load(Ordering::Relaxed) && !interrupted {
            // The terminal sent SIGINT to the whole group already; forwarding covers `kill`.
            interrupted = true;
            children.signal(Signal::SIGINT);
        }
        for (name, status) in children.poll()? {
            if !status.success() && failed.is_none() {
                failed = Some(format!("{name} failed ({status})"));
            }
        }
        if failed.is_some() {
            // Stop the plant first so the recorder still gets a final state if it can.
            children.signal(Signal::SIGINT);
            children.reap_or_kill(Duration::from_secs(3));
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
        let rms = ErrorStats::of(diags.iter().map(|d| d.error)).map_or([0.0; 2], |s| s.rms);
        let last = states.last();
        Ok(Self {
            ticks: states.len(),
            commands: rec.commands()?.len(),
            diagnostics: diags.len(),
            logical_duration: last.map_or(0.0, |s| s.t),
            rms_error: rms,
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
