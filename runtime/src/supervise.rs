//! Child processes started by a tool (`rig run`, `rig replay`): started, watched, signalled
//! and always reaped, so no zombie keeps its bus ports alive and no child outlives its parent.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

/// Where a rig binary is: next to the running executable (cargo puts all of a workspace's
/// binaries in one folder).
pub fn sibling_binary(name: &str) -> std::io::Result<PathBuf> {
    let exe = std::env::current_exe()?;
    let path = exe.with_file_name(name);
    if !path.exists() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!(
                "{name} not found next to {}: build the whole workspace (`cargo build --release`)",
                exe.display()
            ),
        ));
    }
    Ok(path)
}

#[derive(Debug)]
struct Supervised {
    name: String,
    child: Child,
    status: Option<ExitStatus>,
    /// The last line a quiet child wrote to stderr, and the thread reading it.
    last_line: Option<Arc<Mutex<String>>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

/// The children of one tool run. Dropping it kills and reaps the ones still running.
#[derive(Debug, Default)]
pub struct Children {
    children: Vec<Supervised>,
}

impl Children {
    pub fn new() -> Self {
        Self::default()
    }

    /// Starts `command` as the child called `name`.
    pub fn spawn(&mut self, name: &str, command: &mut Command) -> std::io::Result<()> {
        let child = command.spawn()?;
        self.children.push(Supervised {
            name: name.to_string(),
            child,
            status: None,
            last_line: None,
            reader: None,
        });
        Ok(())
    }

    /// Starts `command` as the child called `name` with its stderr not shown, but its last
    /// line kept ([`Children::last_line`]): what a failing child said, for the tool's own error.
    pub fn spawn_quiet(&mut self, name: &str, command: &mut Command) -> std::io::Result<()> {
        let mut child = command.stderr(Stdio::piped()).spawn()?;
        let last = Arc::new(Mutex::new(String::new()));
        let reader = child.stderr.take().map(|stderr| {
            let keep = last.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                    if let Ok(mut l) = keep.lock() {
                        *l = line;
                    }
                }
            })
        });
        self.children.push(Supervised {
            name: name.to_string(),
            child,
            status: None,
            last_line: Some(last),
            reader,
        });
        Ok(())
    }

    /// The last line the quiet child called `name` wrote to stderr, if any; once the child
    /// has ended, everything it wrote has been read.
    pub fn last_line(&mut self, name: &str) -> Option<String> {
        let c = self.children.iter_mut().find(|c| c.name == name)?;
        if c.status.is_some()
            && let Some(reader) = c.reader.take()
        {
            let _ = reader.join();
        }
        let line = c.last_line.as_ref()?.lock().ok()?.clone();
        (!line.is_empty()).then_some(line)
    }

    /// The process id of the child called `name`.
    pub fn pid(&self, name: &str) -> Option<u32> {
        self.children
            .iter()
            .find(|c| c.name == name)
            .map(|c| c.child.id())
    }

    /// Collects the children that ended since the last call: `(name, status)` of each.
    pub fn poll(&mut self) -> std::io::Result<Vec<(String, ExitStatus)>> {
        let mut ended = Vec::new();
        for c in &mut self.children {
            if c.status.is_none()
                && let Some(status) = c.child.try_wait()?
            {
                c.status = Some(status);
                ended.push((c.name.clone(), status));
            }
        }
        Ok(ended)
    }

    /// The exit status of the child called `name`, once it has ended.
    pub fn status(&self, name: &str) -> Option<ExitStatus> {
        self.children
            .iter()
            .find(|c| c.name == name)
            .and_then(|c| c.status)
    }

    pub fn all_ended(&self) -> bool {
        self.children.iter().all(|c| c.status.is_some())
    }

    /// Sends `signal` to every child still running, the last started first.
    pub fn signal(&self, signal: Signal) {
        for c in self.children.iter().rev() {
            if c.status.is_none() {
                let _ = kill(Pid::from_raw(c.child.id() as i32), signal);
            }
        }
    }

    /// Waits up to `grace` for the children still running, then kills them; always reaps.
    pub fn reap_or_kill(&mut self, grace: Duration) {
        let until = Instant::now() + grace;
        while Instant::now() < until && !self.all_ended() {
            let _ = self.poll();
            std::thread::sleep(Duration::from_millis(5));
        }
        self.kill_all();
    }

    /// Waits until every child has ended by itself, sends SIGINT to those still running after
    /// `signal_after`, and kills them 3 s later.
    pub fn finish(&mut self, signal_after: Duration) -> std::io::Result<()> {
        let started = Instant::now();
        let mut signalled = false;
        while !self.all_ended() {
            self.poll()?;
            if !signalled && started.elapsed() >= signal_after {
                self.signal(Signal::SIGINT);
                signalled = true;
            }
            if started.elapsed() > signal_after + Duration::from_secs(3) {
                self.kill_all();
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(())
    }

    fn kill_all(&mut self) {
        for c in &mut self.children {
            if c.status.is_none() {
                let _ = c.child.kill();
                c.status = c.child.wait().ok();
            }
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.kill_all();
    }
}
