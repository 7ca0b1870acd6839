//! hilrig-launch: `rig run`. Spawns plant, controller and recorder on one namespace, waits for
//! them, reaps them, forwards Ctrl-C so the recording is finished cleanly, and summarises the
//! recording. [`run`] is the command, [`run_scenario`] one run for the other tools (`rig
//! regress`, `rig sweep --record`, `rig paper`).

/// Like `println!`, but a closed stdout (`rig run | head -1`) ends the output instead of
/// panicking; the exit code still tells the result.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout().lock(), $($arg)*);
    }};
}

/// Prints a line as [`say!`] does.
pub fn say(line: &str) {
    say!("{line}");
}

mod error;
pub mod paper;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, ExitStatus, Stdio};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use bus::{Namespace, RigNode};
use nix::sys::signal::Signal;
use recorder::summary::RunSummary;
use recording::channels::Format;
use runtime::RuntimeError::BadInput;
use runtime::supervise::{Children, sibling_binary};
use scenario::{Mode, Scenario};

pub use error::LaunchError;

/// The result of the launcher's functions.
pub type Result<T> = std::result::Result<T, LaunchError>;

/// The scenario `rig run` uses without a config file.
pub const DEFAULT_SCENARIO: &str = include_str!("../../configs/paper/rfpt-disturbed.toml");

/// What `rig run` was asked for: the scenario file and the command line's overrides.
#[derive(Debug, Clone)]
pub struct Request {
    /// Scenario file; without it, [`DEFAULT_SCENARIO`].
    pub config: Option<PathBuf>,
    pub mode: Option<Mode>,
    /// The scenario's duration [s].
    pub duration: Option<f64>,
    /// Without it, `<scenario name>.mcap`, or `<name>-N.mcap` for the first N not taken.
    pub output: Option<PathBuf>,
    pub force: bool,
    pub namespace: String,
    pub quiet: bool,
    /// [s]
    pub peer_timeout: f64,
    pub live: Option<Live>,
    /// Start only the plant and the recorder; a controller of the user's attaches.
    pub external_controller: bool,
    /// The recording's format (`rig-recorder --format`).
    pub format: Format,
}

/// `rig run`: runs the request's scenario, prints the summary; the exit code of the run.
pub fn run(args: Request) -> Result<ExitCode> {
    let mut scenario = match &args.config {
        Some(path) => Scenario::load(path)?,
        None => Scenario::from_toml(DEFAULT_SCENARIO, "<embedded rfpt-disturbed.toml>")?,
    };
    let source = args
        .config
        .as_ref()
        .map_or("embedded default".to_string(), |p| p.display().to_string());
    if let Some(mode) = args.mode {
        scenario.mode = mode;
    }
    if let Some(d) = args.duration {
        scenario.duration = d;
        scenario.validate("--duration")?;
    }
    let namespace = Namespace::new(&args.namespace)?;
    let output = match args.output {
        Some(o) => o,
        None => free_name(&scenario),
    };
    check_output(&output, args.config.as_deref(), args.force)?;
    let options = RunOptions {
        namespace,
        output,
        quiet: args.quiet,
        peer_timeout: args.peer_timeout,
        force: args.force,
        live: args.live,
        external_controller: args.external_controller,
        format: args.format,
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
    if let Some(summary) = &outcome.summary {
        print_summary(summary, outcome.wall);
    }
    if let Some(failed) = outcome.failed {
        if outcome.refused {
            return Err(BadInput(failed).into());
        }
        return Err(LaunchError::Failed(failed));
    }
    // Ctrl-C after a completed run (the live view lingering) interrupted nothing.
    let completed = outcome
        .summary
        .as_ref()
        .is_some_and(|s| s.stop == recorder::process::Outcome::Completed.reason());
    if let Some(signal) = outcome.interrupted
        && !completed
    {
        return Ok(runtime::signals::exit_code(signal));
    }
    Ok(ExitCode::SUCCESS)
}

/// Refuses an output that would destroy a file: the scenario itself, anything but a regular
/// file (a device, a FIFO, a socket, a directory), even with `--force`, and any existing file
/// without `--force`.
fn check_output(output: &Path, config: Option<&Path>, force: bool) -> Result<()> {
    if let Some(config) = config
        && let (Ok(a), Ok(b)) = (output.canonicalize(), config.canonicalize())
        && a == b
    {
        return Err(BadInput(format!(
            "{}: is the scenario being run; the recording needs another --output",
            output.display()
        ))
        .into());
    }
    match scenario::files::replaceable(output) {
        Err(cause) => Err(BadInput(format!(
            "{}: {cause}; --output names the recording file, and rig run replaces nothing but a regular file, even with --force",
            output.display()
        ))
        .into()),
        Ok(true) if !force => Err(BadInput(format!(
            "{}: the file exists; rig run never replaces a file: pick another --output, or pass --force to replace it once the new run has started",
            output.display()
        ))
        .into()),
        Ok(_) => Ok(()),
    }
}

/// How one rig run is set up, beyond its scenario.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub namespace: Namespace,
    pub output: PathBuf,
    pub quiet: bool,
    /// `--peer-timeout` of the three processes [s].
    pub peer_timeout: f64,
    /// Replace an existing output once the run has started.
    pub force: bool,
    /// Serve the live view from the recorder.
    pub live: Option<Live>,
    /// Start only the plant and the recorder; a controller of the user's attaches.
    pub external_controller: bool,
    /// The recording's format.
    pub format: Format,
}

impl RunOptions {
    /// A run of the rig for a tool: quiet, the default peer timeout, no live view, the
    /// built-in controller, format 2, and an output that must not exist.
    pub fn quiet(namespace: Namespace, output: PathBuf) -> Self {
        Self {
            namespace,
            output,
            quiet: true,
            peer_timeout: runtime::peers::DEFAULT_PEER_TIMEOUT,
            force: false,
            live: None,
            external_controller: false,
            format: Format::Json,
        }
    }
}

/// The live view of a run: where, and how long it outlives the run [s].
#[derive(Debug, Clone, Copy)]
pub struct Live {
    pub addr: SocketAddr,
    pub linger: f64,
}

/// How the three processes ended.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub wall: Duration,
    /// The stop signal that ended the run early, if one did.
    pub interrupted: Option<Signal>,
    /// The first process that failed, with what it said.
    pub failed: Option<String>,
    /// A process refused its input (exit code 2): the failure is bad input.
    pub refused: bool,
    /// What the recorder recorded, if it finished its file.
    pub summary: Option<RunSummary>,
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
pub fn binary(name: &str) -> Result<PathBuf> {
    Ok(sibling_binary(name)?)
}

/// Runs one scenario through the three real processes and waits until all have ended. A
/// process that fails stops the others; the outcome says which and what it said.
pub fn run_scenario(scenario: &Scenario, options: &RunOptions) -> Result<Outcome> {
    // Checked before anything starts, whoever built the options.
    let peer_timeout = runtime::cli::seconds_in_range(options.peer_timeout)
        .map_err(|e| BadInput(format!("--peer-timeout {}: {e}", options.peer_timeout)))?;
    refuse_a_namespace_in_use(&options.namespace, scenario.mode)?;
    let config = ConfigFile::write(scenario, &options.namespace)?;
    let summary = TempFile(config.path.with_extension("summary.json"));
    let started = Instant::now();
    let mut children = start(&config.path, &summary.0, options)?;
    let Watched {
        mut failed,
        interrupted,
        refused,
    } = watch(&mut children, options.quiet, peer_timeout)?;
    let wall = started.elapsed();
    let summary = if summary.0.exists() {
        Some(RunSummary::read(&summary.0)?)
    } else {
        None
    };
    // A recorder that refused its output wrote nothing: the file there is not this run's.
    let recorder_refused = children
        .status("rig-recorder")
        .is_some_and(|s| s.code() == Some(2));
    if let Some(f) = &mut failed
        && summary.is_none()
        && !recorder_refused
        && options.output.exists()
    {
        f.push_str(&format!(
            "; the recording {} may be incomplete (`rig recover` saves its complete chunks)",
            options.output.display()
        ));
    }
    Ok(Outcome {
        wall,
        interrupted,
        failed,
        refused,
        summary,
    })
}

/// Refuses a namespace another rig uses. Creating a node cleans up after dead rigs, so a
/// service that still exists then is live.
fn refuse_a_namespace_in_use(namespace: &Namespace, mode: Mode) -> Result<()> {
    let node = RigNode::new(namespace, "rig", runtime::process::qos(mode))?;
    if node.namespace_in_use()? {
        return Err(LaunchError::NamespaceInUse {
            namespace: namespace.clone(),
        });
    }
    Ok(())
}

/// Starts the processes of the run on the resolved scenario `config`; the recorder writes its
/// summary to `summary`.
fn start(config: &Path, summary: &Path, options: &RunOptions) -> Result<Children> {
    let mut children = Children::new();
    for name in PROCESSES {
        if name == "rig-controller" && options.external_controller {
            attach_notice(config, &options.namespace);
            continue;
        }
        let mut cmd = command(name, config, summary, options)?;
        let spawned = if options.quiet {
            children.spawn_quiet(name, &mut cmd)
        } else {
            children.spawn(name, &mut cmd)
        };
        spawned.map_err(|cause| LaunchError::file(format!("starting {name}"), cause))?;
    }
    Ok(children)
}

/// The command line of the process `name`.
fn command(name: &str, config: &Path, summary: &Path, options: &RunOptions) -> Result<Command> {
    let mut cmd = Command::new(binary(name)?);
    cmd.arg("--config")
        .arg(config)
        .arg(format!("--namespace={}", options.namespace))
        .stdin(Stdio::null());
    // A peer that never appears must not hang the run; an outside controller is started by
    // hand, and the run waits for it until Ctrl-C.
    if !options.external_controller {
        cmd.arg("--start-timeout").arg("30");
    }
    cmd.arg("--peer-timeout")
        .arg(options.peer_timeout.to_string());
    if name == "rig-recorder" {
        cmd.arg("--output").arg(&options.output);
        cmd.arg("--summary").arg(summary);
        cmd.arg(format!("--format={}", options.format));
        if options.force {
            cmd.arg("--force");
        }
        if let Some(live) = options.live {
            cmd.arg(format!("--live={}", live.addr))
                .arg(format!("--live-linger={}", live.linger));
        }
    }
    Ok(cmd)
}

/// How [`watch`] saw the processes end.
#[derive(Debug, Default)]
struct Watched {
    failed: Option<String>,
    interrupted: Option<Signal>,
    refused: bool,
}

/// Waits until every process has ended: forwards a stop signal to them, stops the others at
/// once when one refuses its input, and kills what still runs `peer_timeout` + 5 s after a
/// failure.
fn watch(children: &mut Children, quiet: bool, peer_timeout: f64) -> Result<Watched> {
    let stop = runtime::signals::stop_flag();
    let mut watched = Watched::default();
    let mut give_up: Option<Instant> = None;
    while !children.all_ended() {
        if stop.load(Ordering::Relaxed) && watched.interrupted.is_none() {
            // The terminal sent SIGINT to the whole group already; forwarding covers `kill`.
            // One stop request reaches all three: the plant ends the run at its next tick.
            let signal = runtime::signals::received().unwrap_or(Signal::SIGINT);
            watched.interrupted = Some(signal);
            children.signal(signal);
        }
        for (name, status) in children.poll()? {
            let by_request = (watched.interrupted.is_some() || watched.refused)
                && runtime::signals::is_stop_status(status);
            if status.success() || by_request {
                continue;
            }
            let line = failure(children, &name, status, quiet);
            if status.code() == Some(2) && !watched.refused {
                // Bad input (an output it must not write, another scenario on the namespace):
                // the run cannot go on, so the others are stopped at once.
                watched.refused = true;
                children.signal(Signal::SIGTERM);
            }
            watched.failed = Some(match watched.failed.take() {
                Some(f) => format!("{f}; {line}"),
                None => line,
            });
            // The others notice a lost peer by themselves (its heartbeat) and end the run
            // within the peer timeout, naming it; one still running after that (frozen) is
            // killed.
            give_up.get_or_insert(
                Instant::now() + Duration::from_secs_f64(peer_timeout) + Duration::from_secs(5),
            );
        }
        if give_up.is_some_and(|t| Instant::now() > t) {
            children.reap_or_kill(Duration::ZERO);
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(watched)
}

/// What a failed process did, with the last line it said.
fn failure(children: &mut Children, name: &str, status: ExitStatus, quiet: bool) -> String {
    let said = match children.last_line(name) {
        Some(line) => format!(": {line}"),
        None if quiet => String::new(),
        None => " (its error is above)".to_string(),
    };
    let what = if status.code() == Some(2) {
        "refused to run"
    } else {
        "failed"
    };
    format!("{name} {what} ({status}){said}")
}

/// How to attach an outside controller to the run: the resolved scenario file (with the
/// command line's overrides) that the plant and the recorder run, and the namespace.
fn attach_notice(config: &Path, namespace: &Namespace) {
    let config = config.display();
    say!(
        "rig: waiting for an outside controller on namespace `{namespace}` (Ctrl-C to give up); attach one with --config {config} --namespace {namespace}, e.g.:"
    );
    say!("rig:   python3 examples/python/pd.py --config {config} --namespace {namespace}");
    say!(
        "rig:   or a C program built against ffi/include/hilrig.h and target/release/libhilrig.so (examples/c/pd.c)"
    );
}

/// The resolved scenario, written for the child processes and removed afterwards.
#[derive(Debug)]
pub struct ConfigFile {
    pub path: PathBuf,
}

impl ConfigFile {
    pub fn write(scenario: &Scenario, namespace: &Namespace) -> Result<Self> {
        let path =
            std::env::temp_dir().join(format!("hilrig-{}-{}.toml", namespace, std::process::id()));
        std::fs::write(&path, scenario.to_toml())
            .map_err(|cause| LaunchError::file(format!("writing {}", path.display()), cause))?;
        Ok(Self { path })
    }
}

impl Drop for ConfigFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// A file of this run, removed afterwards.
struct TempFile(PathBuf);

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The numbers `rig run` prints after a run: the recorder's own counts.
fn print_summary(s: &RunSummary, wall: Duration) {
    for line in summary_lines(s, wall) {
        say!("{line}");
    }
}

fn summary_lines(s: &RunSummary, wall: Duration) -> [String; 4] {
    let rms = match s.rms_error {
        Some(e) => format!("q1 {:.3e} rad, q2 {:.3e} m", e[0], e[1]),
        None => "none: no diagnostics were recorded".to_string(),
    };
    [
        format!(
            "rig: {}: recorded {} over {:.3} s logical in {:.2} s wall",
            s.stop,
            s.counts(),
            s.logical_duration,
            wall.as_secs_f64()
        ),
        format!("rig: RMS tracking error: {rms}"),
        format!(
            "rig: deadline misses {}, late commands {}, faults {}, recording gaps {} ({} samples lost{})",
            s.missed_commands,
            s.late_commands,
            s.faults,
            s.gaps,
            s.lost_samples,
            if s.lost_too_much() {
                ", which this run must not lose"
            } else {
                ""
            }
        ),
        format!("rig: recording: {}", s.output.display()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(rms_error: Option<[f64; 2]>, faults: u64) -> RunSummary {
        RunSummary {
            output: "x.mcap".into(),
            stop: "completed".into(),
            messages: vec![recorder::summary::ChannelCount {
                channel: "/plant/state".into(),
                messages: 7,
            }],
            logical_duration: 0.006,
            rms_error,
            missed_commands: 0,
            late_commands: 0,
            gaps: 0,
            lost_samples: 0,
            faults,
            lossless: true,
        }
    }

    #[test]
    fn no_diagnostics_is_no_rms_and_faults_are_always_printed() {
        let lines = summary_lines(&summary(None, 6), Duration::ZERO);
        assert_eq!(
            lines[1],
            "rig: RMS tracking error: none: no diagnostics were recorded"
        );
        assert!(lines[2].contains("faults 6,"), "{}", lines[2]);
        let lines = summary_lines(&summary(Some([0.0, 2.5e-3]), 0), Duration::ZERO);
        assert_eq!(
            lines[1],
            "rig: RMS tracking error: q1 0.000e0 rad, q2 2.500e-3 m"
        );
        assert!(lines[2].contains("faults 0,"), "{}", lines[2]);
    }

    #[test]
    fn an_output_that_would_destroy_a_file_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let config = dir.path().join("scenario.toml");
        std::fs::write(&config, "").unwrap();
        let existing = dir.path().join("old.mcap");
        std::fs::write(&existing, b"").unwrap();
        let new = dir.path().join("new.mcap");
        for (output, force, needle) in [
            (&config, true, "is the scenario being run"),
            (
                &dir.path().to_path_buf(),
                true,
                "replaces nothing but a regular file",
            ),
            (&existing, false, "the file exists"),
        ] {
            let e = check_output(output, Some(&config), force).unwrap_err();
            assert!(e.is_bad_input(), "{e}");
            assert!(e.to_string().contains(needle), "{e}");
        }
        check_output(&existing, Some(&config), true).unwrap();
        check_output(&new, Some(&config), false).unwrap();
        check_output(&new, None, false).unwrap();
    }

    /// A process that refuses its input stops the run at once: the others are stopped, and
    /// only the refusal is the failure, with the line it said.
    #[test]
    fn a_refusal_stops_the_others_and_is_the_failure_named_with_what_it_said() {
        let mut children = Children::new();
        let mut waits = Command::new("sleep");
        waits.arg("30");
        children.spawn_quiet("rig-recorder", &mut waits).unwrap();
        let mut refuses = Command::new("sh");
        refuses.args(["-c", "echo 'bad key `x`' >&2; exit 2"]);
        children.spawn_quiet("rig-plant", &mut refuses).unwrap();
        let watched = watch(&mut children, true, 60.0).unwrap();
        assert!(watched.refused);
        assert_eq!(watched.interrupted, None);
        assert_eq!(
            watched.failed.as_deref(),
            Some("rig-plant refused to run (exit status: 2): bad key `x`")
        );
        assert!(
            children
                .status("rig-recorder")
                .is_some_and(|s| !s.success())
        );
    }

    #[test]
    fn a_bad_peer_timeout_is_refused_before_anything_starts() {
        for bad in [f64::NAN, -0.5, 0.0, 2e6, f64::NEG_INFINITY] {
            let options = RunOptions {
                peer_timeout: bad,
                ..RunOptions::quiet(
                    Namespace::new("peer-timeout-never-used").unwrap(),
                    "/nonexistent/never.mcap".into(),
                )
            };
            let e = run_scenario(&Scenario::default(), &options).unwrap_err();
            assert!(e.is_bad_input(), "{bad}: {e}");
            assert!(e.to_string().starts_with("--peer-timeout"), "{bad}: {e}");
        }
    }
}
