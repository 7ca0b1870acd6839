//! The rig across two "hosts" on this machine, beside the local rig of the same bench run:
//! lockstep (ticks per second, and the recording against the local one on every deterministic
//! channel) and realtime at 1 kHz (state-to-command latency, misses and late commands).
//!
//! The hosts are set up as `tests/net/two-hosts.sh` sets them up: a network namespace each, in
//! which a holder process keeps a mount namespace of its own with private tmpfs mounts on
//! /dev/shm and /tmp/iceoryx2, joined by a veth pair. The plant, the recorder and a `rig-bridge
//! --side plant --listen` run on host A; `rig-controller` and a `rig-bridge --side controller
//! --connect` on host B. [`Hosts`] removes its processes, veth and namespaces when dropped,
//! however the run ended.
//!
//! It needs root, `ip`, `unshare` and `nsenter`, and `rig-bridge` next to the bench's own
//! executable; without them the rows are skipped with the reason ([`skip_reason`]).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;
use runtime::supervise::{Children, sibling_binary};
use scenario::{Mode, Scenario, WaitStrategy};
use serde::Serialize;

use crate::BenchError;
use crate::realtime::Realtime;
use crate::roundtrip::TempDir;

/// The tools the hosts are built with.
pub const TOOLS: [&str; 3] = ["ip", "unshare", "nsenter"];

/// The rig's processes of a run across, with the host each runs on, in the order they start:
/// the bridges first, the plant last (it waits for the others' heartbeats).
const PROCESSES: [(&str, Host); 5] = [
    ("rig-bridge", Host::A),
    ("rig-bridge", Host::B),
    ("rig-recorder", Host::A),
    ("rig-controller", Host::B),
    ("rig-plant", Host::A),
];

/// The zenoh port the plant's bridge listens on (each host has a network of its own).
const PORT: u16 = 7447;

/// What the rows across two hosts found, or why they were not measured.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Across {
    /// Why the rows were not measured.
    pub skipped: Option<String>,
    pub lockstep: Option<LockstepAcross>,
    pub realtime: Option<RealtimeAcross>,
}

/// Lockstep across the hosts against the local full rig with recording.
#[derive(Debug, Clone, Serialize)]
pub struct LockstepAcross {
    pub ticks: u64,
    /// First to last state published (`/rig/timing`).
    pub ticks_per_s: f64,
    /// Process start to the last process's end [s].
    pub wall_s: f64,
    /// The local full rig's, from the throughput rows.
    pub local_ticks_per_s: f64,
    /// Every deterministic channel identical to the local recording's (`rig compare`).
    pub identical: bool,
    pub channels_compared: usize,
    /// The summary line of each channel that differs.
    pub differing: Vec<String>,
    /// Why the run did not complete, if it did not.
    pub failed: Option<String>,
}

/// Realtime at 1 kHz across the hosts; the local row of the same wait is in the report's
/// realtime rows.
#[derive(Debug, Clone, Serialize)]
pub struct RealtimeAcross {
    pub run: Option<Realtime>,
    /// Why the run did not complete (e.g. the bridge judged the link too slow).
    pub failed: Option<String>,
}

/// Why the rows cannot be measured here, if they cannot: `root` whether the bench runs as
/// root, `missing` the tools not found, `bridge` where `rig-bridge` is (or why not).
pub fn skip_reason(
    root: bool,
    missing: &[&str],
    bridge: &Result<PathBuf, String>,
) -> Option<String> {
    if !root {
        return Some("not root (network and mount namespaces need root)".into());
    }
    if !missing.is_empty() {
        return Some(format!("{} not found on PATH", missing.join(", ")));
    }
    if let Err(e) = bridge {
        return Some(e.clone());
    }
    None
}

/// [`skip_reason`] for this process and machine.
pub fn skip_here() -> Option<String> {
    let root = is_root();
    let missing: Vec<&str> = TOOLS.into_iter().filter(|t| !on_path(t)).collect();
    let bridge = sibling_binary("rig-bridge").map_err(|e| e.to_string());
    skip_reason(root, &missing, &bridge)
}

/// Whether this process runs as root (the owner of /proc/self is its effective user).
fn is_root() -> bool {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata("/proc/self").is_ok_and(|m| m.uid() == 0)
}

fn on_path(tool: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|p| p.join(tool).is_file()))
}

/// One of the two hosts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Host {
    /// The plant, the recorder and the plant's bridge.
    A,
    /// The controller and its bridge.
    B,
}

/// The names and addresses of a pair of hosts: unique per process (`pid`) and pair (`n`), and
/// in 10.77.1-254.0/24, never two-hosts.sh's 10.77.0.0/24.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Names {
    pub netns_a: String,
    pub netns_b: String,
    pub veth_a: String,
    pub veth_b: String,
    pub addr_a: String,
    pub addr_b: String,
}

impl Names {
    pub fn new(pid: u32, n: u32) -> Self {
        let subnet = 1 + (pid.wrapping_add(n.wrapping_mul(97)) % 254);
        Self {
            netns_a: format!("hilrig-bench-a-{pid}-{n}"),
            netns_b: format!("hilrig-bench-b-{pid}-{n}"),
            // Interface names have at most 15 bytes: 3 + 7 digits of a pid + 1 + n.
            veth_a: format!("hba{pid}x{n}"),
            veth_b: format!("hbb{pid}x{n}"),
            addr_a: format!("10.77.{subnet}.1"),
            addr_b: format!("10.77.{subnet}.2"),
        }
    }
}

/// Two hosts, up; dropping it ends their processes and removes the veth and the namespaces.
///
/// The removal is [`REAPER`]'s, a process started before anything is set up that waits for its
/// standard input to close: it closes when the hosts are dropped, and also when the bench is
/// killed or interrupted (Ctrl-C, which the reaper ignores), so nothing is left either way.
#[derive(Debug)]
pub struct Hosts {
    pub names: Names,
    /// The processes holding each host's mount namespace (A, B), once started.
    holders: Vec<Child>,
    reaper: Child,
}

/// The reaper of a pair of hosts (`sh -c REAPER reaper NETNS_A NETNS_B VETH_A`): ignores the
/// stop signals, waits for its standard input to close, then kills every process in the two
/// network namespaces and removes the veth and the namespaces.
const REAPER: &str = r#"trap '' INT TERM HUP
cat >/dev/null
for ns in "$1" "$2"; do
  pids=$(ip netns pids "$ns" 2>/dev/null)
  [ -n "$pids" ] && kill -KILL $pids 2>/dev/null
done
ip -n "$1" link del "$3" 2>/dev/null
ip link del "$3" 2>/dev/null
ip netns del "$1" 2>/dev/null
ip netns del "$2" 2>/dev/null
exit 0"#;

/// Runs `ip ARGS`; an error names the command and what it said.
fn ip(args: &[&str]) -> Result<(), BenchError> {
    let out = Command::new("ip")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| BenchError::io("running ip", e))?;
    if out.status.success() {
        return Ok(());
    }
    Err(BenchError::Failed(format!(
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr).trim()
    )))
}

/// The holder of a host's mount namespace: private /dev/shm and /tmp/iceoryx2, a mark once
/// both are mounted, then a sleep until it is killed.
const HOLDER: &str = "mount -t tmpfs -o size=512m hilrig-shm /dev/shm && mount -t tmpfs hilrig-iox2 /tmp/iceoryx2 && touch /dev/shm/.host-ready && exec sleep 100000";

impl Hosts {
    /// Sets up the pair `n` of this process; on error, what was set up is removed.
    pub fn up(n: u32) -> Result<Self, BenchError> {
        let names = Names::new(std::process::id(), n);
        let reaper = Command::new("sh")
            .args(["-c", REAPER, "reaper", &names.netns_a, &names.netns_b])
            .arg(&names.veth_a)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| BenchError::io("starting the hosts' reaper", e))?;
        let mut hosts = Hosts {
            names,
            holders: Vec::new(),
            reaper,
        };
        let nm = hosts.names.clone();
        let (a, b) = (nm.netns_a.as_str(), nm.netns_b.as_str());
        let (va, vb) = (nm.veth_a.as_str(), nm.veth_b.as_str());
        ip(&["netns", "add", a])?;
        ip(&["netns", "add", b])?;
        ip(&["link", "add", va, "type", "veth", "peer", "name", vb])?;
        ip(&["link", "set", va, "netns", a])?;
        ip(&["link", "set", vb, "netns", b])?;
        ip(&[
            "-n",
            a,
            "addr",
            "add",
            &format!("{}/24", nm.addr_a),
            "dev",
            va,
        ])?;
        ip(&[
            "-n",
            b,
            "addr",
            "add",
            &format!("{}/24", nm.addr_b),
            "dev",
            vb,
        ])?;
        for (ns, veth) in [(a, va), (b, vb)] {
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
            ip(&["-n", ns, "link", "set", veth, "up"])?;
        }
        std::fs::create_dir_all("/tmp/iceoryx2")
            .map_err(|e| BenchError::io("creating /tmp/iceoryx2", e))?;
        for ns in [a, b] {
            let holder = Command::new("ip")
                .args(["netns", "exec", ns, "unshare", "--mount", "--propagation"])
                .args(["private", "sh", "-c", HOLDER])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .map_err(|e| BenchError::io("starting a host", e))?;
            hosts.holders.push(holder);
        }
        for host in [Host::A, Host::B] {
            hosts.wait_ready(host)?;
        }
        hosts.check_private()?;
        Ok(hosts)
    }

    /// `program` to be run on `host` (nsenter execs it: the child is the program).
    pub fn command(&self, host: Host, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let holder = &self.holders[host as usize];
        let mut cmd = Command::new("nsenter");
        cmd.arg("-t")
            .arg(holder.id().to_string())
            .args(["-m", "-n", "--"])
            .arg(program)
            .stdin(Stdio::null());
        cmd
    }

    /// `program args` on `host`, its standard output.
    pub fn output(&self, host: Host, program: &str, args: &[&str]) -> Option<String> {
        let out = self
            .command(host, program)
            .args(args)
            .stderr(Stdio::null())
            .output()
            .ok()?;
        out.status
            .success()
            .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
    }

    fn wait_ready(&mut self, host: Host) -> Result<(), BenchError> {
        for _ in 0..200 {
            if self
                .output(host, "test", &["-e", "/dev/shm/.host-ready"])
                .is_some()
            {
                return Ok(());
            }
            if let Ok(Some(status)) = self.holders[host as usize].try_wait() {
                return Err(BenchError::Failed(format!(
                    "host {host:?} did not come up: its mount namespace's holder exited {status}"
                )));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        Err(BenchError::Failed(format!(
            "host {host:?} did not come up in 10 s"
        )))
    }

    /// The two hosts' /dev/shm are neither the same nor the machine's.
    fn check_private(&self) -> Result<(), BenchError> {
        let device = |host| self.output(host, "stat", &["-c", "%d", "/dev/shm"]);
        let (a, b) = (device(Host::A), device(Host::B));
        let here = Command::new("stat")
            .args(["-c", "%d", "/dev/shm"])
            .output()
            .ok()
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
        match (a, b) {
            (Some(a), Some(b)) if a != b && Some(&a) != here.as_ref() => Ok(()),
            (a, b) => Err(BenchError::Failed(format!(
                "the hosts' /dev/shm are not private (devices {a:?}, {b:?}, the machine's {here:?})"
            ))),
        }
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // The reaper kills the holders and whatever else runs on the hosts, then removes them.
        drop(self.reaper.stdin.take());
        let _ = self.reaper.wait();
        for holder in &mut self.holders {
            let _ = holder.kill();
            let _ = holder.wait();
        }
    }
}

/// The names `ip netns list` shows (the first word of each line).
pub fn netns_list() -> Vec<String> {
    Command::new("ip")
        .args(["netns", "list"])
        .output()
        .map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .filter_map(|l| l.split_whitespace().next().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

/// The name a process of [`PROCESSES`] is supervised as (the two bridges apart).
fn child_name(program: &str, host: Host) -> String {
    if program == "rig-bridge" {
        format!("{program} on {host:?}")
    } else {
        program.to_string()
    }
}

/// One run of `scenario` across the hosts: its recording, the wall time from the first start
/// to the last of plant, recorder and controller ending, or what a failing process said.
fn run(
    hosts: &Hosts,
    scenario: &Scenario,
    dir: &TempDir,
) -> Result<Result<(PathBuf, Duration), String>, BenchError> {
    let namespace = crate::fresh_namespace("across")?;
    let config = dir.0.join(format!("{namespace}.toml"));
    std::fs::write(&config, scenario.to_toml())
        .map_err(|e| BenchError::io("writing the scenario", e))?;
    let output = dir.0.join(format!("{namespace}.mcap"));
    let endpoint = format!("tcp/{}:{PORT}", hosts.names.addr_a);
    let started = Instant::now();
    let mut children = Children::new();
    for (program, host) in PROCESSES {
        let binary = sibling_binary(program).map_err(|e| BenchError::io("locating the rig", e))?;
        let mut cmd = hosts.command(host, binary);
        cmd.arg("--config")
            .arg(&config)
            .arg(format!("--namespace={namespace}"))
            .stdout(Stdio::null());
        match (program, host) {
            ("rig-bridge", Host::A) => cmd.args(["--side", "plant", "--listen", &endpoint]),
            ("rig-bridge", Host::B) => cmd.args(["--side", "controller", "--connect", &endpoint]),
            _ => cmd.args(["--peer-timeout", "3", "--start-timeout", "30"]),
        };
        if program == "rig-recorder" {
            cmd.arg("--output").arg(&output);
        }
        children
            .spawn_quiet(&child_name(program, host), &mut cmd)
            .map_err(|e| BenchError::io(&format!("starting {program}"), e))?;
    }
    let rig = ["rig-plant", "rig-recorder", "rig-controller"];
    let limit = Duration::from_secs_f64(60.0 + scenario.duration);
    while rig.iter().any(|p| children.status(p).is_none()) && started.elapsed() < limit {
        children
            .poll()
            .map_err(|e| BenchError::io("waiting for the rig", e))?;
        std::thread::sleep(Duration::from_millis(5));
    }
    let wall = started.elapsed();
    // A bridge that ended by itself (e.g. judging the link too slow) has a say in the failure.
    let bridges_ended: Vec<String> = PROCESSES
        .iter()
        .map(|(p, h)| child_name(p, *h))
        .filter(|name| name.starts_with("rig-bridge") && children.status(name).is_some())
        .collect();
    // The bridges run until told to stop; then whatever still runs is stopped.
    children.signal(Signal::SIGTERM);
    children.reap_or_kill(Duration::from_secs(3));
    let _ = std::fs::remove_file(&config);
    if rig
        .iter()
        .all(|p| children.status(p).is_some_and(|s| s.success()))
    {
        return Ok(Ok((output, wall)));
    }
    let failed: Vec<String> = rig
        .iter()
        .map(|p| p.to_string())
        .filter(|name| !children.status(name).is_some_and(|s| s.success()))
        .chain(bridges_ended)
        .collect::<Vec<_>>()
        .into_iter()
        .map(|name| {
            let status = children
                .status(&name)
                .map_or("still running".into(), |s| s.to_string());
            let said = children.last_line(&name).unwrap_or_default();
            format!("{name} ({status}): {said}")
        })
        .collect();
    Ok(Err(failed.join("; ")))
}

/// Lockstep across: `lockstep` is the local full rig's scenario, `local` its recording and
/// `local_rate` its ticks per second.
pub fn lockstep(
    hosts: &Hosts,
    lockstep: &Scenario,
    local: &Path,
    local_rate: f64,
    dir: &TempDir,
) -> Result<LockstepAcross, BenchError> {
    let mut row = LockstepAcross {
        ticks: 0,
        ticks_per_s: 0.0,
        wall_s: 0.0,
        local_ticks_per_s: local_rate,
        identical: false,
        channels_compared: 0,
        differing: Vec::new(),
        failed: None,
    };
    let (output, wall) = match run(hosts, lockstep, dir)? {
        Ok(ran) => ran,
        Err(failed) => {
            row.failed = Some(failed);
            return Ok(row);
        }
    };
    let (ticks, first_to_last_ns) = crate::rigrun::timing(&output)?;
    row.ticks = ticks;
    row.ticks_per_s = crate::rigrun::rate(ticks, first_to_last_ns);
    row.wall_s = wall.as_secs_f64();
    let a = recording::Recording::open_only(local, &[])?;
    let b = recording::Recording::open_only(&output, &[])?;
    let names = recording::compare::default_channels(&a, &b);
    let results =
        recording::compare::compare_recordings(&a, &b, &names, recording::Tolerance::EXACT)?;
    let _ = std::fs::remove_file(&output);
    row.channels_compared = results.len();
    row.differing = results
        .iter()
        .filter(|r| !r.is_identical())
        .map(|r| r.summary("local", "across"))
        .collect();
    row.identical = !results.is_empty() && row.differing.is_empty();
    Ok(row)
}

/// Realtime at 1 kHz across for `duration` seconds with `wait`.
pub fn realtime(
    hosts: &Hosts,
    base: &Scenario,
    wait: WaitStrategy,
    duration: f64,
    dir: &TempDir,
) -> Result<RealtimeAcross, BenchError> {
    let mut scenario = base.clone();
    scenario.mode = Mode::Realtime;
    scenario.duration = duration;
    scenario.realtime.wait = wait;
    let load = crate::machine::load();
    match run(hosts, &scenario, dir)? {
        Ok((output, _)) => {
            let run = crate::realtime::read(&output, wait, duration, load, Default::default())?;
            let _ = std::fs::remove_file(&output);
            Ok(RealtimeAcross {
                run: Some(run),
                failed: None,
            })
        }
        Err(failed) => Ok(RealtimeAcross {
            run: None,
            failed: Some(failed),
        }),
    }
}

/// The wait strategy of the realtime run across: the scenario's own when the local rows ran
/// it, else the first the local rows ran.
pub fn wait_of(scenario: WaitStrategy, local: &[WaitStrategy]) -> Option<WaitStrategy> {
    if local.contains(&scenario) {
        Some(scenario)
    } else {
        local.first().copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_short_and_off_two_hosts_subnet() {
        for pid in [1, 2, 253, 254, 255, 4_194_304] {
            for n in 0..3 {
                let names = Names::new(pid, n);
                assert!(
                    names.veth_a.len() <= 15 && names.veth_b.len() <= 15,
                    "{names:?}"
                );
                assert_ne!(names.veth_a, names.veth_b);
                assert_ne!(names.netns_a, names.netns_b);
                assert!(names.netns_a.contains(&pid.to_string()));
                let subnet = names.addr_a.strip_suffix(".1").unwrap();
                assert_eq!(names.addr_b, format!("{subnet}.2"));
                assert_ne!(subnet, "10.77.0", "two-hosts.sh's subnet");
                let third: u32 = subnet.rsplit('.').next().unwrap().parse().unwrap();
                assert!((1..=254).contains(&third), "{names:?}");
            }
        }
        assert_ne!(Names::new(7, 0), Names::new(7, 1));
        assert_ne!(Names::new(7, 0).addr_a, Names::new(7, 1).addr_a);
    }

    #[test]
    fn the_rows_are_skipped_with_the_reason() {
        let bridge = Ok(PathBuf::from("/x/rig-bridge"));
        assert_eq!(skip_reason(true, &[], &bridge), None);
        let not_root = skip_reason(false, &[], &bridge).unwrap();
        assert!(not_root.contains("not root"), "{not_root}");
        let tools = skip_reason(true, &["unshare", "nsenter"], &bridge).unwrap();
        assert_eq!(tools, "unshare, nsenter not found on PATH");
        let no_bridge = Err("rig-bridge not found next to /x/rig".to_string());
        assert_eq!(
            skip_reason(true, &[], &no_bridge).unwrap(),
            "rig-bridge not found next to /x/rig"
        );
        // Not root is said first: it is what a normal user can do something about.
        assert!(
            skip_reason(false, &["ip"], &no_bridge)
                .unwrap()
                .contains("root")
        );
    }

    #[test]
    fn the_wait_across_is_one_the_local_rows_ran() {
        use WaitStrategy::*;
        assert_eq!(wait_of(Hybrid, &[Spin, Event, Hybrid]), Some(Hybrid));
        assert_eq!(wait_of(Hybrid, &[Event, Spin]), Some(Event));
        assert_eq!(wait_of(Hybrid, &[]), None);
    }

    /// Two hosts set up and dropped, also when the code using them fails: no namespace, veth
    /// or holder process is left. Needs root and the tools; skipped (passing) without them.
    #[test]
    fn hosts_leave_nothing_behind() {
        if !is_root() || TOOLS.iter().any(|t| !on_path(t)) {
            eprintln!("skipped: needs root, ip, unshare and nsenter");
            return;
        }
        for n in [900, 901] {
            let names = Names::new(std::process::id(), n);
            let holders = {
                let hosts = Hosts::up(n).expect("two hosts");
                assert_ne!(
                    hosts.output(Host::A, "stat", &["-c", "%d", "/dev/shm"]),
                    hosts.output(Host::B, "stat", &["-c", "%d", "/dev/shm"])
                );
                let addr = hosts.output(Host::B, "ip", &["-o", "-4", "addr", "show"]);
                assert!(addr.unwrap_or_default().contains(&names.addr_b));
                assert!(netns_list().contains(&names.netns_a));
                let holders: Vec<u32> = hosts.holders.iter().map(Child::id).collect();
                if n == 901 {
                    // A failing run: the hosts are dropped while unwinding.
                    let unwound = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        let _hosts = hosts;
                        panic!("a failing run");
                    }));
                    assert!(unwound.is_err());
                }
                holders
            };
            let left = netns_list();
            assert!(!left.contains(&names.netns_a), "{left:?}");
            assert!(!left.contains(&names.netns_b), "{left:?}");
            for pid in holders {
                assert!(
                    !Path::new(&format!("/proc/{pid}")).exists(),
                    "holder {pid} left"
                );
            }
            let veth = Command::new("ip")
                .args(["link", "show", &names.veth_a])
                .output()
                .unwrap();
            assert!(!veth.status.success(), "veth {} left", names.veth_a);
        }
    }
}
