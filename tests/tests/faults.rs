//! Faults from outside, with the real processes (issue 16): recordings of runs that lost a
//! peer, and recovered ones, replay as identical through the controller process and the
//! controller library; a scenario that differs only in `mode` is refused by all three
//! processes naming the key; a frozen recorder is named as the one that stopped, by both of
//! its peers, although it holds them back.
//!
//! Kills and pauses are real signals to real processes. Every wait is on something the test
//! observes (a heartbeat's tick, a process's exit), with a generous bound that fails the test,
//! never a measured deadline.

use std::path::{Path, PathBuf};
use std::process::Output;

use bus::Role;
use nix::sys::signal::Signal;
use recording::{Recording, channels};
use rig_tests::{Heartbeats, Proc, namespace, rig, workspace};

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn scenario(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("name = \"{name}\"\n{text}")).unwrap();
    path
}

const REALTIME: &str =
    "mode = \"realtime\"\nduration = 60.0\n[realtime]\npriority = 0\nlock-memory = false\n";
const LOCKSTEP: &str = "mode = \"lockstep\"\nduration = 600.0\n";

/// The three processes by hand on `ns`, recorder first, each with `args`:
/// `[plant, controller, recorder]`.
fn three(dir: &Path, cfg: &Path, ns: &str, out: &Path, args: &[&str]) -> [Proc; 3] {
    let mut recorder_args = vec!["--output", out.to_str().unwrap()];
    recorder_args.extend(args);
    let recorder = Proc::start("rig-recorder", cfg, ns, dir, &recorder_args);
    let controller = Proc::start("rig-controller", cfg, ns, dir, args);
    let plant = Proc::start("rig-plant", cfg, ns, dir, args);
    [plant, controller, recorder]
}

/// A run of `cfg` whose controller is SIGKILLed once the plant has reported `tick`: the
/// recording its recorder finishes.
fn killed_controller(dir: &Path, cfg: &Path, tick: u64) -> PathBuf {
    let ns = namespace("fault");
    let out = dir.join(format!("{ns}.mcap"));
    let mut plant_beats = Heartbeats::of(&ns, Role::Plant);
    let mut p = three(dir, cfg, &ns, &out, &["--peer-timeout", "1"]);
    plant_beats.wait_for_tick(tick, 120);
    p[1].signal(Signal::SIGKILL);
    for i in [0, 2] {
        let status = p[i].wait(60);
        assert_eq!(status.code(), Some(1), "#{i}: {}", p[i].err());
    }
    out
}

/// Both replays of a controller's recording: through `rig-controller` and in the library.
fn assert_replays_identically(path: &Path, what: &str) {
    let rec = Recording::open(path).unwrap_or_else(|e| panic!("{what}: {e}"));
    // A cut file may hold answers to states cut off: those are not compared.
    let states = rec.messages(channels::STATE).len();
    let commands = rec.messages(channels::COMMAND).len().min(states);
    let diagnostics = rec.messages(channels::DIAGNOSTICS).len().min(states);
    // The replay records its answers as the recorder does: the 3D ghost of the answered
    // states, and the recorder's events and log (the peer events carried over) come out too.
    let answered =
        channels::Context::new(&rec.scenario().unwrap()).log_time(commands.max(diagnostics) as u64);
    let nominal = rec.messages(channels::SCENE_NOMINAL);
    let nominal = nominal.iter().filter(|m| m.log_time < answered).count();
    let events = rec.messages(channels::EVENTS).len();
    let p = path.to_str().unwrap();
    let ns = namespace("replay");
    for args in [
        vec!["replay", p, "--namespace", &ns],
        vec!["replay", p, "--in-process"],
    ] {
        let out = rig(&args);
        let (stdout, stderr) = text(&out);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{what}: rig {args:?}:\n{stdout}{stderr}"
        );
        let lines: Vec<&str> = stdout.lines().filter(|l| l.starts_with('/')).collect();
        assert_eq!(
            lines,
            [
                format!("{}: identical ({commands} messages)", channels::COMMAND),
                format!(
                    "{}: identical ({diagnostics} messages)",
                    channels::DIAGNOSTICS
                ),
                format!("{}: identical ({events} messages)", channels::EVENTS),
                format!("{}: identical ({events} messages)", channels::LOG),
                format!(
                    "{}: identical ({nominal} messages)",
                    channels::SCENE_NOMINAL
                ),
            ],
            "{what}: rig {args:?}:\n{stdout}"
        );
    }
}

/// Recordings that end with states nobody answered replay as identical, through the process
/// and in the library: a lockstep run and a realtime run whose controller was SIGKILLed (the
/// realtime plant goes on to a final aborted state), and a recording `rig recover` saved from
/// a copy of a golden cut in the middle.
#[test]
fn recordings_with_unanswered_states_replay_identically() {
    let dir = tempfile::tempdir().unwrap();
    let lockstep = scenario(dir.path(), "lockstep", LOCKSTEP);
    let realtime = scenario(dir.path(), "realtime", REALTIME);
    let mut cases = vec![
        (
            "lockstep, controller killed",
            killed_controller(dir.path(), &lockstep, 3000),
        ),
        (
            "realtime, controller killed",
            killed_controller(dir.path(), &realtime, 1500),
        ),
    ];
    for (what, path) in &cases {
        let rec = Recording::open(path).unwrap();
        let (states, commands) = (
            rec.messages(channels::STATE).len(),
            rec.messages(channels::COMMAND).len(),
        );
        assert!(
            commands > 1000 && states > commands,
            "{what}: {states} states, {commands} commands"
        );
    }
    // A golden of format 2, whose chunks of about 130 ms hold the channels unevenly: cut at 55 %,
    // it keeps more states than answers. (Format 3 closes a chunk per second, all channels in it.)
    let golden =
        std::fs::read(workspace().join("tests/golden-format-2/slotine-li-disturbed.mcap")).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &golden[..golden.len() * 11 / 20]).unwrap();
    let recovered = dir.path().join("recovered.mcap");
    let out = rig(&[
        "recover",
        cut.to_str().unwrap(),
        "-o",
        recovered.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{:?}", text(&out));
    cases.push(("recovered from a cut golden", recovered));
    for (what, path) in &cases {
        assert_replays_identically(path, what);
    }
}

/// Processes whose scenarios differ only in `mode` (plant and controller realtime, the
/// recorder lockstep) refuse each other as any other difference: all three exit 2 naming the
/// key, although none was given a start timeout.
#[test]
fn a_mode_difference_is_refused_by_all_three_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let realtime = scenario(dir.path(), "mode", REALTIME);
    let lockstep = scenario(
        dir.path(),
        "mode-lockstep",
        &REALTIME.replace("mode = \"realtime\"", "mode = \"lockstep\""),
    );
    // Same name: the files differ in `mode` alone.
    let text = std::fs::read_to_string(&lockstep)
        .unwrap()
        .replace("mode-lockstep", "mode");
    std::fs::write(&lockstep, text).unwrap();
    let ns = namespace("mode");
    let out = dir.path().join("mode.mcap");
    let out_arg = ["--output", out.to_str().unwrap()];
    let mut p = [
        Proc::start("rig-plant", &realtime, &ns, dir.path(), &[]),
        Proc::start("rig-controller", &realtime, &ns, dir.path(), &[]),
        Proc::start("rig-recorder", &lockstep, &ns, dir.path(), &out_arg),
    ];
    for (i, proc) in p.iter_mut().enumerate() {
        let status = proc.wait(60);
        let err = proc.err();
        assert_eq!(status.code(), Some(2), "#{i}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "#{i}: {err}");
        assert!(
            err.contains("runs another scenario: first difference at `mode`"),
            "#{i}: {err}"
        );
    }
    let recorder = p[2].err();
    assert!(
        recorder.contains("\"lockstep\" here vs \"realtime\" there"),
        "{recorder}"
    );
    assert!(!out.exists(), "no recording of a run that never started");
}

/// A recorder frozen (SIGSTOP) in lockstep holds plant and controller back on the bus; they
/// still beat, so both name the recorder as the one that stopped responding, and neither
/// names the other. Three runs: which of the two is held first varies.
#[test]
fn a_frozen_recorder_is_named_by_both_peers_however_it_holds_them() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = scenario(dir.path(), "frozen", LOCKSTEP);
    for run in 0..3 {
        let ns = namespace("frozen");
        let out = dir.path().join(format!("{ns}.mcap"));
        let mut plant_beats = Heartbeats::of(&ns, Role::Plant);
        let mut p = three(dir.path(), &cfg, &ns, &out, &["--peer-timeout", "2"]);
        plant_beats.wait_for_tick(2000 + 1000 * run, 120);
        let pids = p.each_ref().map(|p| p.child.id());
        p[2].signal(Signal::SIGSTOP);
        for i in [0, 1] {
            let status = p[i].wait(120);
            let err = p[i].err();
            assert_eq!(status.code(), Some(1), "run {run} #{i}: {err}");
            let last = err.trim().lines().last().unwrap_or_default();
            let name = ["rig-plant", "rig-controller"][i];
            assert!(
                last.starts_with(&format!(
                    "{name}: rig-recorder (pid {}) stopped responding (no heartbeat for ",
                    pids[2]
                )),
                "run {run}: {err}"
            );
            for (j, other) in ["rig-plant", "rig-controller"].iter().enumerate() {
                let blamed = format!("{other} (pid {}) stopped responding", pids[j]);
                assert!(!err.contains(&blamed), "run {run}: {err}");
            }
        }
        p[2].signal(Signal::SIGCONT);
        p[2].wait(60);
    }
}
