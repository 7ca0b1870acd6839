//! What every rig process does the same way: its command line, its start-up and its exit.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use crate::ports::{self, BusError, RigNode};
use crate::scenario::{ConfigError, Mode, Scenario};
use crate::topics::{Namespace, NamespaceError};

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
    #[arg(long)]
    pub peer_timeout: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Namespace(#[from] NamespaceError),
    #[error(transparent)]
    Bus(#[from] BusError),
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
        let stop = ports::stop_flag_on_signals();
        let node = RigNode::new(&namespace, name, scenario.mode)?;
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
    ) -> Result<bool, BusError> {
        match ports::wait_for_peers(
            self.name,
            waiting_for,
            &self.namespace,
            &self.stop,
            self.peer_timeout,
            ready,
        ) {
            Ok(()) => Ok(true),
            Err(BusError::Interrupted { .. }) => {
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
        if let Err(e) = crate::clock::use_realtime_scheduling(priority) {
            eprintln!(
                "{}: cannot use SCHED_FIFO priority {priority} ({e}); normal scheduling, expect more deadline misses",
                self.name
            );
        }
    }
}

/// Ends a process: prints the error and its causes on one line and picks the exit code
/// (2 for bad input, 1 otherwise).
pub fn exit(name: &str, result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e:#}");
            crate::exit_code(&e)
        }
    }
}
