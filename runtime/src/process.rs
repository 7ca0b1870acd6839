//! What every rig process does the same way: its command line, its start-up and its exit.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bus::{BusError, Namespace, NamespaceError, Qos, RigNode};
use scenario::{ConfigError, Mode, Scenario};

use crate::clock::{Backoff, Clock, MonotonicClock};

/// The arguments every process takes.
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    /// Scenario file (TOML), the same for all three processes.
    #[arg(long)]
    pub config: PathBuf,
    /// Namespace of the rig's topics (`rig/<namespace>/...`).
    #[arg(long, default_value = "default")]
    pub namespace: String,
    /// Give up if the peers have not connected after this many seconds
    /// (default: wait until interrupted).
    #[arg(long, value_name = "SECONDS", value_parser = crate::cli::seconds, allow_negative_numbers = true)]
    pub peer_timeout: Option<f64>,
}

/// Why a process could not start or find its peers.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Namespace(#[from] NamespaceError),
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("interrupted while waiting for {waiting_for}")]
    Interrupted { waiting_for: String },
    #[error("{waiting_for} did not appear on namespace `{namespace}` within {seconds} s")]
    PeersMissing {
        waiting_for: String,
        namespace: String,
        seconds: f64,
    },
}

/// The bus's quality of service for a run in `mode`.
pub fn qos(mode: Mode) -> Qos {
    match mode {
        Mode::Lockstep => Qos::Lockstep,
        Mode::Realtime => Qos::Realtime,
    }
}

/// A started process: its scenario, its node on the bus and its stop flag.
#[derive(Debug)]
pub struct Process {
    pub name: &'static str,
    pub scenario: Scenario,
    pub namespace: Namespace,
    pub node: RigNode,
    /// Raised by Ctrl-C (SIGINT) or SIGTERM.
    pub stop: Arc<AtomicBool>,
    pub peer_timeout: Option<Duration>,
}

impl ProcessArgs {
    /// Validates the scenario and namespace before touching shared memory, then joins the bus.
    pub fn start(&self, name: &'static str) -> Result<Process, StartError> {
        let scenario = Scenario::load(&self.config)?;
        let namespace = Namespace::new(&self.namespace)?;
        let stop = crate::signals::stop_flag();
        let node = RigNode::new(&namespace, name, qos(scenario.mode))?;
        Ok(Process {
            name,
            scenario,
            namespace,
            node,
            stop,
            peer_timeout: self.peer_timeout.map(Duration::from_secs_f64),
        })
    }
}

impl Process {
    /// Waits for the peers; `Ok(false)` when interrupted first, which is a clean exit.
    pub fn wait_for_peers(
        &self,
        waiting_for: &str,
        ready: impl FnMut() -> bool,
    ) -> Result<bool, StartError> {
        match wait_for_peers(
            self.name,
            waiting_for,
            &self.namespace,
            &self.stop,
            self.peer_timeout,
            ready,
        ) {
            Ok(()) => Ok(true),
            Err(StartError::Interrupted { .. }) => {
                eprintln!("{}: interrupted before the run started", self.name);
                Ok(false)
            }
            Err(e) => Err(e),
        }
    }

    /// In realtime mode, moves this thread to `SCHED_FIFO`; warns and goes on if not permitted.
    pub fn use_realtime_scheduling(&self) {
        let priority = self.scenario.realtime.priority;
        if self.scenario.mode != Mode::Realtime || priority == 0 {
            return;
        }
        if let Err(e) = crate::sched::use_realtime_scheduling(priority) {
            eprintln!(
                "{}: cannot use SCHED_FIFO priority {priority} ({e}); normal scheduling, expect more deadline misses",
                self.name
            );
        }
    }

    pub fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// Waits until `ready()` holds: the process's peers have connected. Tells the user what it is
/// waiting for after a second, and again every ten seconds; gives up on `stop` or `timeout`.
pub fn wait_for_peers(
    me: &str,
    waiting_for: &str,
    namespace: &Namespace,
    stop: &AtomicBool,
    timeout: Option<Duration>,
    mut ready: impl FnMut() -> bool,
) -> Result<(), StartError> {
    let mut clock = MonotonicClock;
    let start = clock.now_ns();
    let mut next_notice = Duration::from_secs(1);
    let mut backoff = Backoff::with_max_sleep(Duration::from_millis(2));
    while !ready() {
        if stop.load(Ordering::Relaxed) {
            return Err(StartError::Interrupted {
                waiting_for: waiting_for.to_string(),
            });
        }
        let waited = Duration::from_nanos(clock.now_ns() - start);
        if let Some(limit) = timeout
            && waited > limit
        {
            return Err(StartError::PeersMissing {
                waiting_for: waiting_for.to_string(),
                namespace: namespace.to_string(),
                seconds: limit.as_secs_f64(),
            });
        }
        if waited > next_notice {
            eprintln!("{me}: waiting for {waiting_for} on namespace `{namespace}` ...");
            next_notice += Duration::from_secs(10);
        }
        backoff.snooze(&mut clock);
    }
    Ok(())
}

/// An error in what the user gave (a file, a flag, a key), not in the run: exit code 2. Tools
/// wrap their own refusals in it; scenario and namespace errors count as bad input already.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// Whether `e` is bad input: a scenario, namespace, flag or file the user gave that cannot be
/// used.
pub fn is_bad_input(e: &anyhow::Error) -> bool {
    e.chain().any(|err| {
        matches!(
            err.downcast_ref::<StartError>(),
            Some(StartError::Config(_) | StartError::Namespace(_))
        ) || err.is::<ConfigError>()
            || err.is::<NamespaceError>()
            || err.is::<BadInput>()
    })
}

/// Exit code for an error that ends a binary: 2 for bad input (a scenario or argument that
/// does not validate), 1 for everything else.
pub fn exit_code(e: &anyhow::Error) -> ExitCode {
    if is_bad_input(e) {
        ExitCode::from(2)
    } else {
        ExitCode::FAILURE
    }
}

/// Ends a process: prints the error and its causes on one line and picks the exit code: 2 for
/// bad input, 1 for another error, and 128 + the signal's number when a stop signal ended the
/// run (130 for SIGINT, 143 for SIGTERM), whether the run then ended cleanly or not.
pub fn exit(name: &str, result: anyhow::Result<()>) -> ExitCode {
    let signal = crate::signals::received();
    match result {
        Ok(()) => signal.map_or(ExitCode::SUCCESS, crate::signals::exit_code),
        Err(e) => {
            eprintln!("{name}: {e:#}");
            match signal {
                Some(s) if !is_bad_input(&e) => crate::signals::exit_code(s),
                _ => exit_code(&e),
            }
        }
    }
}
