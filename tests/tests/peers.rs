//! Peers that notice each other, with the real processes: each is killed (SIGKILL), frozen
//! (SIGSTOP) or interrupted (SIGINT, SIGTERM), started by hand or by `rig run`, and the others
//! must say which peer and end within a bounded time, with the exit codes, messages and a
//! valid recording the issue asks for. A restarted controller takes a realtime run over.
//!
//! Every wait here is a generous timeout that fails the test, never a measured deadline.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use bus::Role;
use bus::cia402::DriveState;
use bus::wire::status;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use recording::{Recording, channels};
use rig_tests::{Heartbeats, Proc, bin, namespace};

/// A rig process by hand with `--peer-timeout 1`.
fn start(name: &str, cfg: &Path, ns: &str, dir: &Path, extra: &[&str]) -> Proc {
    start_with(name, cfg, ns, dir, extra, "1")
}

fn start_with(
    name: &str,
    cfg: &Path,
    ns: &str,
    dir: &Path,
    extra: &[&str],
    peer_timeout: &str,
) -> Proc {
    let mut args = vec!["--peer-timeout", peer_timeout];
    args.extend(extra);
    Proc::start(name, cfg, ns, dir, &args)
}

fn scenario(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("name = \"{name}\"\n{text}")).unwrap();
    path
}

const REALTIME: &str =
    "mode = \"realtime\"\nduration = 60.0\n[realtime]\npriority = 0\nlock-memory = false\n";
const LOCKSTEP: &str = "mode = \"lockstep\"\nduration = 600.0\n";

/// The three processes by hand on one namespace, recorder first.
fn three(dir: &Path, cfg: &Path, ns: &str, out: &Path) -> [Proc; 3] {
    let recorder = start(
        "rig-recorder",
        cfg,
        ns,
        dir,
        &["--output", out.to_str().unwrap()],
    );
    let controller = start("rig-controller", cfg, ns, dir, &[]);
    let plant = start("rig-plant", cfg, ns, dir, &[]);
    [plant, controller, recorder]
}

/// Waits until the run on `ns` is under way: the plant's heartbeat reports `tick`.
fn let_it_run(ns: &str, tick: u64) {
    Heartbeats::of(ns, Role::Plant).wait_for_tick(tick, 120);
}

fn code(s: ExitStatus) -> Option<i32> {
    s.code()
}

/// A finished recording whose states have no gap.
fn valid(out: &Path) -> Recording {
    let rec = Recording::open(out).unwrap_or_else(|e| panic!("{}: {e}", out.display()));
    let states = rec.states().unwrap();
    assert!(!states.is_empty());
    rec.check_contiguous(channels::STATE, states.iter().map(|s| s.tick))
        .unwrap();
    rec
}

/// The details of the recording's `peer` events.
fn peer_events(rec: &Recording) -> Vec<String> {
    rec.events()
        .unwrap()
        .into_iter()
        .filter(|e| e.kind == "peer")
        .map(|e| e.detail)
        .collect()
}

/// Ctrl-C (SIGINT) or SIGTERM in any one of the three terminals ends the run at the next tick
/// for all three: the signalled process exits 128 + the signal, the others 0, and the
/// recording ends with a final stopped state.
#[test]
fn a_stop_request_in_any_terminal_ends_the_run_cleanly_for_all_three() {
    let dir = tempfile::tempdir().unwrap();
    for (mode, text) in [("lockstep", LOCKSTEP), ("realtime", REALTIME)] {
        let cfg = scenario(dir.path(), mode, text);
        for (who, signal) in [
            (0, Signal::SIGINT),
            (1, Signal::SIGINT),
            (2, Signal::SIGTERM),
        ] {
            let ns = namespace("stop");
            let out = dir.path().join(format!("{ns}.mcap"));
            let mut p = three(dir.path(), &cfg, &ns, &out);
            let_it_run(&ns, 1000);
            p[who].signal(signal);
            let expected = 128 + signal as i32;
            for (i, proc) in p.iter_mut().enumerate() {
                let status = proc.wait(20);
                let want = if i == who { Some(expected) } else { Some(0) };
                assert_eq!(
                    code(status),
                    want,
                    "{mode}, signal to #{who}, process #{i}: {}",
                    proc.err()
                );
            }
            let rec = valid(&out);
            let last = rec.states().unwrap().last().unwrap().clone();
            assert_eq!(
                last.status & (status::FINAL | status::STOPPED),
                status::FINAL | status::STOPPED,
                "{mode} #{who}"
            );
            let stop = rec.events().unwrap().into_iter().last().unwrap();
            assert_eq!(
                (stop.kind.as_str(), stop.detail.as_str()),
                ("stop", "stopped early by request")
            );
        }
    }
}

/// A plant killed or frozen: controller and recorder name it, end within the peer timeout
/// (1 s here) with exit 1, and the recording is finished and readable.
#[test]
fn a_killed_or_frozen_plant_is_named_by_both_peers() {
    let dir = tempfile::tempdir().unwrap();
    for (mode, text) in [("lockstep", LOCKSTEP), ("realtime", REALTIME)] {
        let cfg = scenario(dir.path(), mode, text);
        for signal in [Signal::SIGKILL, Signal::SIGSTOP] {
            let ns = namespace("plant");
            let out = dir.path().join(format!("{ns}.mcap"));
            let mut p = three(dir.path(), &cfg, &ns, &out);
            let_it_run(&ns, 1000);
            p[0].signal(signal);
            let words = if signal == Signal::SIGKILL {
                "died"
            } else {
                "stopped responding"
            };
            let pid = p[0].child.id();
            for i in [1, 2] {
                let status = p[i].wait(20);
                let err = p[i].err();
                assert_eq!(code(status), Some(1), "{mode} {signal}: {err}");
                assert!(
                    err.contains(&format!("rig-plant (pid {pid}) {words}")),
                    "{mode} {signal}: {err}"
                );
            }
            let rec = valid(&out);
            // The recorder noted the plant's loss (the controller's giving up may come first).
            let peers = peer_events(&rec);
            assert!(peers.iter().any(|d| d.contains("rig-plant")), "{peers:?}");
        }
    }
}

/// A killed controller, with nobody to take over: the plant waits the peer timeout, ends the
/// run with a final aborted state and says so; the recorder records it to the end.
#[test]
fn a_killed_controller_without_a_replacement_aborts_the_run() {
    let dir = tempfile::tempdir().unwrap();
    for (mode, text) in [("lockstep", LOCKSTEP), ("realtime", REALTIME)] {
        let cfg = scenario(dir.path(), mode, text);
        let ns = namespace("ctl");
        let out = dir.path().join(format!("{ns}.mcap"));
        let mut p = three(dir.path(), &cfg, &ns, &out);
        let_it_run(&ns, 1000);
        let pid = p[1].child.id();
        p[1].signal(Signal::SIGKILL);
        for i in [0, 2] {
            let status = p[i].wait(20);
            let err = p[i].err();
            assert_eq!(code(status), Some(1), "{mode}: {err}");
            assert!(
                err.contains(&format!("rig-controller (pid {pid}) died after tick")),
                "{mode} #{i}: {err}"
            );
        }
        let rec = valid(&out);
        if mode == "realtime" {
            let states = rec.states().unwrap();
            let last = states.last().unwrap();
            assert_ne!(
                last.status & status::ABORTED,
                0,
                "the last of {} states, tick {}, status {:#x}; events {:?}",
                states.len(),
                last.tick,
                last.status,
                rec.events().unwrap()
            );
            assert_eq!(
                DriveState::from_name(&last.drive_state[0]),
                Some(DriveState::Fault)
            );
            let kinds: Vec<String> = rec.events().unwrap().into_iter().map(|e| e.kind).collect();
            assert!(kinds.contains(&"drive-fault".to_string()), "{kinds:?}");
        }
    }
}

/// A frozen controller that the plant gives up on before the recorder does (the recorder waits
/// 30 s, as across a cut link one of the two times out first): the plant ends the run with an
/// aborted state, and the recorder, which never lost the controller itself, still exits 1 and
/// names the cause from the plant's goodbye, in its error and in the recording.
#[test]
fn a_run_the_plant_aborts_first_is_an_error_for_the_recorder_too() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = scenario(dir.path(), "realtime", REALTIME);
    let ns = namespace("abort");
    let out = dir.path().join(format!("{ns}.mcap"));
    let output = ["--output", out.to_str().unwrap()];
    let mut recorder = start_with("rig-recorder", &cfg, &ns, dir.path(), &output, "30");
    let controller = start("rig-controller", &cfg, &ns, dir.path(), &[]);
    let mut plant = start("rig-plant", &cfg, &ns, dir.path(), &[]);
    let_it_run(&ns, 1000);
    controller.signal(Signal::SIGSTOP);
    let cause = format!(
        "rig-controller (pid {}) stopped responding",
        controller.child.id()
    );
    let status = plant.wait(20);
    assert_eq!(code(status), Some(1), "{}", plant.err());
    assert!(plant.err().contains(&cause), "{}", plant.err());
    let status = recorder.wait(20);
    let err = recorder.err();
    assert_eq!(code(status), Some(1), "{err}");
    let goodbye = format!(
        "rig-plant (pid {}) gave up (rig-controller was lost)",
        plant.child.id()
    );
    assert!(err.contains(&goodbye), "{err}");
    assert!(
        !err.contains(&cause),
        "the recorder lost the controller itself: {err}"
    );
    let rec = valid(&out);
    let states = rec.states().unwrap();
    let last = states.last().unwrap();
    assert_ne!(
        last.status & status::ABORTED,
        0,
        "status {:#x}",
        last.status
    );
    let peers = peer_events(&rec);
    assert!(peers.iter().any(|d| d.contains(&goodbye)), "{peers:?}");
}

/// A killed recorder: the plant ends the run at once (nothing would be recorded), and plant
/// and controller name the recorder. Its own file is left unfinished, as a killed writer's is.
#[test]
fn a_killed_recorder_ends_the_run_and_is_named() {
    let dir = tempfile::tempdir().unwrap();
    for (mode, text) in [("lockstep", LOCKSTEP), ("realtime", REALTIME)] {
        let cfg = scenario(dir.path(), mode, text);
        let ns = namespace("rec");
        let out = dir.path().join(format!("{ns}.mcap"));
        let mut p = three(dir.path(), &cfg, &ns, &out);
        let_it_run(&ns, 1000);
        let pid = p[2].child.id();
        p[2].signal(Signal::SIGKILL);
        for i in [0, 1] {
            let status = p[i].wait(20);
            let err = p[i].err();
            assert_eq!(code(status), Some(1), "{mode} #{i}: {err}");
            assert!(
                err.contains(&format!("rig-recorder (pid {pid}) died after tick")),
                "{mode}: {err}"
            );
        }
    }
}

/// Realtime: the controller is killed mid-run and a new one started on the same namespace;
/// it joins, resets the watchdog fault, enables the drives again, and the run goes on to its
/// end. The recording covers every tick of the plant.
#[test]
fn a_restarted_controller_takes_over_a_realtime_run() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = scenario(
        dir.path(),
        "takeover",
        "mode = \"realtime\"\nduration = 4.0\n[realtime]\npriority = 0\nlock-memory = false\n",
    );
    let ns = namespace("take");
    let out = dir.path().join(format!("{ns}.mcap"));
    let out_arg = ["--output", out.to_str().unwrap()];
    let mut recorder = start_with("rig-recorder", &cfg, &ns, dir.path(), &out_arg, "3");
    let mut first = start_with("rig-controller", &cfg, &ns, dir.path(), &[], "3");
    let mut plant = start_with("rig-plant", &cfg, &ns, dir.path(), &[], "3");
    let_it_run(&ns, 1000);
    first.signal(Signal::SIGKILL);
    first.wait(5);
    let mut second = start_with("rig-controller", &cfg, &ns, dir.path(), &[], "3");
    for (name, p) in [
        ("second controller", &mut second),
        ("plant", &mut plant),
        ("recorder", &mut recorder),
    ] {
        let status = p.wait(30);
        assert_eq!(code(status), Some(0), "{name}: {}", p.err());
    }
    assert!(plant.err().contains("joined at tick"), "{}", plant.err());
    let rec = valid(&out);
    let states = rec.states().unwrap();
    assert_eq!(states.len(), 4001, "every tick of the plant is recorded");
    let last = states.last().unwrap();
    assert_eq!(last.status & status::ABORTED, 0);
    // (How it ends depends on the machine's load: a debug controller descheduled for 10 ms
    // trips the watchdog again and recovers; what must hold is the takeover below.)
    let faulted = states
        .iter()
        .position(|s| s.error_code[0] == bus::cia402::error_code::WATCHDOG);
    let faulted = faulted.expect("the watchdog faulted the drives");
    let enabled_again = states[faulted..]
        .iter()
        .position(|s| s.drive_state[0] == "operation-enabled")
        .expect("enabled again");
    assert!(enabled_again > 0);
    let fault_tick = states[faulted].tick;
    let law_again = rec
        .commands()
        .unwrap()
        .iter()
        .any(|c| c.tick > fault_tick && c.force != [0.0; 2]);
    assert!(
        law_again,
        "the new controller's law ran after the re-enable"
    );
    let kinds: Vec<(String, String)> = rec
        .events()
        .unwrap()
        .into_iter()
        .map(|e| (e.kind, e.detail))
        .collect();
    assert!(
        kinds.iter().any(|(k, d)| k == "peer" && d.contains("died")),
        "{kinds:?}"
    );
    assert!(
        kinds
            .iter()
            .any(|(k, d)| k == "peer" && d.contains("joined")),
        "{kinds:?}"
    );
    assert!(
        kinds
            .iter()
            .any(|(k, d)| k == "drive-fault" && d.contains("0x8130")),
        "{kinds:?}"
    );
}

/// One recorder per namespace: a second is refused with a message naming the first.
#[test]
fn a_second_recorder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = scenario(dir.path(), "two", LOCKSTEP);
    let ns = namespace("two");
    let out = dir.path().join("first.mcap");
    let mut first = start(
        "rig-recorder",
        &cfg,
        &ns,
        dir.path(),
        &["--output", out.to_str().unwrap()],
    );
    Heartbeats::of(&ns, Role::Recorder).wait_for_beat(60);
    let second_out = dir.path().join("second.mcap");
    let mut second = start(
        "rig-recorder",
        &cfg,
        &ns,
        dir.path(),
        &["--output", second_out.to_str().unwrap()],
    );
    let status = second.wait(10);
    let err = second.err();
    assert_eq!(code(status), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "namespace `{ns}` already has a rig-recorder (pid {})",
            first.child.id()
        )),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        first.child.try_wait().unwrap().is_none(),
        "the first recorder goes on"
    );
    first.signal(Signal::SIGINT);
    assert_eq!(code(first.wait(10)), Some(130), "{}", first.err());
}

/// Another scenario is refused by both sides with the first differing key, exit 2; nobody
/// waits forever.
#[test]
fn a_peer_with_another_scenario_is_refused_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let a = scenario(dir.path(), "same", LOCKSTEP);
    let b = dir.path().join("other.toml");
    std::fs::write(
        &b,
        format!("name = \"same\"\n{LOCKSTEP}[controller]\nlaw = \"pd\"\n"),
    )
    .unwrap();
    let ns = namespace("agree");
    let mut plant = start("rig-plant", &a, &ns, dir.path(), &[]);
    let mut controller = start("rig-controller", &b, &ns, dir.path(), &[]);
    let status = controller.wait(10);
    let err = controller.err();
    assert_eq!(code(status), Some(2), "{err}");
    assert!(
        err.contains("rig-plant (pid ")
            && err.contains("first difference at `controller.law`: \"pd\" here vs \"rfpt\" there"),
        "{err}"
    );
    let status = plant.wait(10);
    let err = plant.err();
    assert_eq!(code(status), Some(2), "{err}");
    // It names the key itself, or says the controller refused, whichever it saw first.
    assert!(
        err.contains("rig-controller")
            && (err.contains("controller.law") || err.contains("refused the scenario")),
        "{err}"
    );
}

/// Under `rig run`: a killed controller and a frozen plant are named, `rig run` exits 1 and
/// the recording is finished and readable; a frozen plant no longer hangs the run.
#[test]
fn rig_run_survives_a_killed_controller_and_a_frozen_plant() {
    let dir = tempfile::tempdir().unwrap();
    for (victim, signal, text) in [
        ("rig-controller", Signal::SIGKILL, REALTIME),
        ("rig-plant", Signal::SIGSTOP, LOCKSTEP),
    ] {
        let cfg = scenario(dir.path(), "run", text);
        let ns = namespace("run");
        let out = dir.path().join(format!("{ns}.mcap"));
        let err_path = dir.path().join(format!("{ns}.err"));
        let mut rig = Command::new(bin("rig"))
            .args([
                "run",
                cfg.to_str().unwrap(),
                "--namespace",
                &ns,
                "--peer-timeout",
                "1",
                "--output",
            ])
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&err_path).unwrap())
            .spawn()
            .unwrap();
        let role = if victim == "rig-plant" {
            Role::Plant
        } else {
            Role::Controller
        };
        let mut beats = Heartbeats::of(&ns, role);
        beats.wait_for_tick(1000, 120);
        let pid = beats.last.expect("a heartbeat").pid as i32;
        kill(Pid::from_raw(pid), signal).unwrap();
        let until = Instant::now() + Duration::from_secs(30);
        let status = loop {
            if let Some(s) = rig.try_wait().unwrap() {
                break s;
            }
            assert!(
                Instant::now() < until,
                "rig run hangs after {signal} of {victim}"
            );
            std::thread::sleep(Duration::from_millis(50));
        };
        let err = std::fs::read_to_string(&err_path).unwrap();
        assert_eq!(status.code(), Some(1), "{err}");
        let words = if signal == Signal::SIGKILL {
            "died"
        } else {
            "stopped responding"
        };
        assert!(
            err.contains(&format!("{victim} (pid {pid}) {words}")),
            "{err}"
        );
        valid(&out);
    }
}
