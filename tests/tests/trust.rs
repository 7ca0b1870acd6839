//! Recordings you can trust (issue 9), with the real processes: a lockstep recording is the
//! same however often the recorder is paused; a killed recorder or a full disk leaves a file
//! that `rig recover` saves, losing at most the last second; damage is reported as damage, never
//! as a regression; no file is destroyed; bad input is one line and exit code 2; a signal's exit
//! code says which signal.
//!
//! Pauses and kills are real signals to real processes. Nothing here asserts a wall-clock
//! deadline: sleeps only space the signals out, and every assertion is on what was recorded.

use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use bus::wire::PlantStateV2;
use bus::{Namespace, Qos, RigNode};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use recording::{Recording, channels};
use rig_tests::{bin, namespace, rig, run_lockstep, workspace};

fn golden(name: &str) -> PathBuf {
    workspace().join(format!("tests/golden/{name}.mcap"))
}

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn signal(pid: u32, s: Signal) {
    // The process may have ended already; that is not an error here.
    let _ = kill(Pid::from_raw(pid as i32), s);
}

/// The pid of the child of `parent` whose command is `name`, once it exists.
fn child_named(parent: &mut Child, name: &str) -> u32 {
    loop {
        for entry in std::fs::read_dir("/proc").unwrap().flatten() {
            let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
                continue;
            };
            // pid (comm) state ppid ...
            let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
                continue;
            };
            let comm = &stat[open + 1..close];
            let ppid = stat[close + 2..].split(' ').nth(1);
            if comm == name && ppid == Some(parent.id().to_string().as_str()) {
                return stat[..open].trim().parse().unwrap();
            }
        }
        assert!(
            parent.try_wait().unwrap().is_none(),
            "{name} never appeared"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The cyclic channels' complete ticks in a recording: the shortest of them.
fn complete_ticks(rec: &Recording) -> usize {
    channels::cyclic()
        .map(|c| rec.messages(c).len())
        .min()
        .unwrap()
}

/// A lockstep recording holds exactly what ran, however often the recorder is descheduled:
/// the recorder of a 20 s lockstep run is paused 20 times for 0.3 s (SIGSTOP, SIGCONT), and the
/// recording is identical, on every deterministic channel, to an undisturbed run's.
///
/// The test takes the plant's states itself, as a lossless lockstep subscriber whose small
/// buffer holds the plant back: it pauses the recorder at ticks 1000, 1500, ..., 10500 of
/// 20000, so every pause falls inside the run whatever the machine's speed, and checks that
/// while the recorder is stopped the plant is held within the recorder's buffer.
#[test]
fn lockstep_recording_is_identical_when_the_recorder_is_paused_again_and_again() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = workspace().join("tests/golden/rfpt-disturbed.toml");
    let (calm, paused) = (dir.path().join("calm.mcap"), dir.path().join("paused.mcap"));
    run_lockstep(Some(&cfg), Some(20.0), &calm);

    let scenario = dir.path().join("paused.toml");
    let golden_text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(
        &scenario,
        format!("{golden_text}\n").replace("\nduration = ", "\nduration = 20.0\n#"),
    )
    .unwrap();
    let ns = namespace("paused");
    // Subscribed before the plant exists: it is connected from tick 0 on.
    let node = RigNode::new(&Namespace::new(&ns).unwrap(), "observer", Qos::Lockstep).unwrap();
    let states = node
        .topic(bus::PLANT_STATE)
        .unwrap()
        .subscriber(16)
        .unwrap();
    let start =
        |name: &str, args: &[&str]| rig_tests::Proc::start(name, &scenario, &ns, dir.path(), args);
    let mut recorder = start("rig-recorder", &["--output", paused.to_str().unwrap()]);
    let mut controller = start("rig-controller", &[]);
    let mut plant = start("rig-plant", &[]);
    let mut pauses = 0u64;
    let mut seen = 0u64;
    let take = |seen: &mut u64| -> Option<PlantStateV2> {
        let s = bus::ports::take(&states).unwrap()?;
        *seen = s.tick;
        Some(s)
    };
    let final_seen = loop {
        let Some(s) = take(&mut seen) else {
            assert!(
                plant.child.try_wait().unwrap().is_none(),
                "the plant ended before its final state: {}",
                plant.err()
            );
            std::thread::sleep(Duration::from_micros(200));
            continue;
        };
        if s.is_final() {
            break s.tick;
        }
        if pauses < 20 && s.tick >= 1000 + 500 * pauses {
            let held_at = s.tick;
            signal(recorder.child.id(), Signal::SIGSTOP);
            let until = Instant::now() + Duration::from_millis(300);
            while Instant::now() < until {
                while let Some(s) = take(&mut seen) {
                    assert!(!s.is_final(), "the run ended during a pause");
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            // The recorder took at most the states the test took, its buffer holds 256 more.
            let bound = held_at + bus::ports::LOCKSTEP_RECORDER_BUFFER as u64 + 32;
            assert!(
                seen <= bound,
                "pause {pauses} at tick {held_at}: the plant ran on to tick {seen}"
            );
            signal(recorder.child.id(), Signal::SIGCONT);
            pauses += 1;
        }
    };
    for (name, p) in [
        ("plant", &mut plant),
        ("controller", &mut controller),
        ("recorder", &mut recorder),
    ] {
        let status = p.wait(120);
        assert_eq!(status.code(), Some(0), "{name}: {}", p.err());
    }
    drop(states);
    eprintln!("{pauses} pauses of 0.3 s during the run, the last state tick {final_seen}");
    assert_eq!(pauses, 20);
    assert!(
        recorder.err().contains(" 0 gaps (0 samples lost)"),
        "{}",
        recorder.err()
    );
    let cmp = rig(&["compare", calm.to_str().unwrap(), paused.to_str().unwrap()]);
    let (stdout, stderr) = text(&cmp);
    assert!(cmp.status.success(), "{stdout}{stderr}");
    let lines: Vec<&str> = stdout.lines().filter(|l| l.starts_with('/')).collect();
    // Every channel but the wall clock's, the 3D scene and the log included.
    let compared = channels::CHANNELS.len() - channels::wall_clock().count();
    assert_eq!(lines.len(), compared, "{stdout}");
    for line in &lines {
        assert!(line.contains(": identical ("), "{stdout}");
    }
    assert!(
        stdout.contains("/plant/state: identical (20001 messages)"),
        "{stdout}"
    );
}

/// Past the liveness timeout (`--peer-timeout`, 10 s here), the lockstep run stops, with an
/// error that names the recorder, instead of waiting forever.
#[test]
fn a_recorder_stopped_past_the_stall_limit_ends_the_run_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("stalled.mcap");
    let ns = namespace("stalled");
    let mut run = Command::new(bin("rig"))
        .args([
            "run",
            "--mode",
            "lockstep",
            "--duration",
            "600",
            "--quiet",
            "--peer-timeout",
            "10",
            "--namespace",
            &ns,
            "--output",
        ])
        .arg(&out_path)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let recorder = child_named(&mut run, "rig-recorder");
    rig_tests::Heartbeats::of(&ns, bus::Role::Plant).wait_for_tick(1000, 120);
    signal(recorder, Signal::SIGSTOP);
    let stopped = Instant::now();
    // The run must still be going after a long pause shorter than the limit...
    std::thread::sleep(Duration::from_secs(5));
    assert!(
        run.try_wait().unwrap().is_none(),
        "the run ended during a 5 s pause"
    );
    // ...and end by itself once the limit has passed.
    while run.try_wait().unwrap().is_none() {
        assert!(
            stopped.elapsed() < Duration::from_secs(120),
            "the run did not end with its recorder stopped"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    signal(recorder, Signal::SIGCONT);
    let out = run.wait_with_output().unwrap();
    let (stdout, stderr) = text(&out);
    eprintln!("{}", stderr.trim());
    assert_eq!(out.status.code(), Some(1), "{stdout}{stderr}");
    assert!(
        stderr.contains("rig-recorder (pid ") && stderr.contains("stopped responding"),
        "{stderr}"
    );
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
}

/// A recorder killed with SIGKILL leaves a file that `rig recover` makes complete, and at
/// most the last second of the run is lost. The test stands in for a viewer of the plant's
/// states to know the last tick published: it stops the plant, takes every state, then kills
/// the recorder.
#[test]
fn a_killed_recorder_loses_at_most_the_last_second() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("long.toml");
    std::fs::write(&cfg, "name = \"long\"\nduration = 600.0\n").unwrap();
    let damaged = dir.path().join("killed.mcap");
    let ns = namespace("killed");
    let common = ["--config", cfg.to_str().unwrap(), "--namespace", &ns];
    let spawn = |name: &str, extra: &[&str]| {
        Command::new(bin(name))
            .args(common)
            .args(extra)
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    let mut plant = spawn("rig-plant", &[]);
    let mut controller = spawn("rig-controller", &[]);
    let mut recorder = spawn("rig-recorder", &["--output", damaged.to_str().unwrap()]);
    // Some seconds of chunks on disk.
    while std::fs::metadata(&damaged).map_or(0, |m| m.len()) < 1_200_000 {
        assert!(recorder.try_wait().unwrap().is_none(), "the recorder ended");
        std::thread::sleep(Duration::from_millis(20));
    }
    let node = RigNode::new(&Namespace::new(&ns).unwrap(), "observer", Qos::Lockstep).unwrap();
    let states = node
        .topic(bus::PLANT_STATE)
        .unwrap()
        .subscriber(4096)
        .unwrap();
    let mut last = None;
    let drain = |last: &mut Option<u64>| {
        while let Some(s) = bus::ports::take(&states).unwrap() {
            *last = Some(s.tick);
        }
    };
    // Let the observer connect and keep up, then stop the plant and take what it published.
    let until = Instant::now() + Duration::from_millis(500);
    while Instant::now() < until {
        drain(&mut last);
        std::thread::sleep(Duration::from_millis(1));
    }
    signal(plant.id(), Signal::SIGSTOP);
    let mut quiet_since = Instant::now();
    while quiet_since.elapsed() < Duration::from_millis(300) {
        let before = last;
        drain(&mut last);
        if last != before {
            quiet_since = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let published = last.expect("the observer saw the plant's states") + 1;
    recorder.kill().unwrap();
    recorder.wait().unwrap();
    for p in [&mut plant, &mut controller] {
        p.kill().unwrap();
        p.wait().unwrap();
    }
    drop(states);

    assert!(
        Recording::open(&damaged).is_err(),
        "a killed recording reads whole"
    );
    let fixed = dir.path().join("fixed.mcap");
    let out = rig(&[
        "recover",
        damaged.to_str().unwrap(),
        "-o",
        fixed.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stdout}{stderr}");
    let rec = Recording::open(&fixed).unwrap();
    let saved = complete_ticks(&rec);
    assert!(
        stdout.contains(&format!("rig recover: {saved} complete ticks saved")),
        "{stdout}"
    );
    let lost = published as usize - saved;
    eprintln!(
        "killed after {published} states were published: {saved} complete ticks recovered, {lost} lost ({:.3} s of logical time)",
        lost as f64 * 1e-3
    );
    assert!(saved > 1000, "{saved}");
    assert!(lost <= 1000, "{lost} ticks lost, more than one second");
    let states = rec.states().unwrap();
    rec.check_contiguous(channels::STATE, states.iter().map(|s| s.tick))
        .unwrap();
}

/// A recorder whose file cannot grow (the file size limit of `ulimit -f`, which needs no root,
/// like a full disk that needs a mount) stops cleanly, says so in plain words, and leaves a
/// file that `rig recover` makes complete.
#[test]
fn a_recorder_out_of_space_stops_cleanly_and_leaves_a_recoverable_file() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("long.toml");
    std::fs::write(&cfg, "name = \"long\"\nduration = 600.0\n").unwrap();
    let full = dir.path().join("full.mcap");
    let ns = namespace("full");
    let common = ["--config", cfg.to_str().unwrap(), "--namespace", &ns];
    let mut plant = Command::new(bin("rig-plant"))
        .args(common)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut controller = Command::new(bin("rig-controller"))
        .args(common)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // SIGXFSZ ignored, as a process that handles a full disk would: the write fails instead.
    let recorder = Command::new("sh")
        .arg("-c")
        // 4 MB: above the recorder's own shared-memory segments (created as files in /dev/shm,
        // which the limit also covers), below what the run writes.
        .arg("trap '' XFSZ; exec prlimit --fsize=4000000 -- \"$@\"")
        .arg("sh")
        .arg(bin("rig-recorder"))
        .args(common)
        .args(["--output", full.to_str().unwrap()])
        .output()
        .unwrap();
    for p in [&mut plant, &mut controller] {
        signal(p.id(), Signal::SIGINT);
        p.wait().unwrap();
    }
    let (_, stderr) = text(&recorder);
    eprintln!("{stderr}");
    assert_eq!(recorder.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains(
            "full.mcap: the file has reached the largest size allowed: recording stopped at tick "
        ) && stderr.contains("rig recover"),
        "{stderr}"
    );
    let stopped_at: usize = stderr
        .split("recording stopped at tick ")
        .nth(1)
        .and_then(|s| s.split('.').next())
        .and_then(|s| s.parse().ok())
        .unwrap();
    assert_eq!(std::fs::metadata(&full).unwrap().len(), 4_000_000);
    let fixed = dir.path().join("fixed.mcap");
    let out = rig(&[
        "recover",
        full.to_str().unwrap(),
        "-o",
        fixed.to_str().unwrap(),
    ]);
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{stdout}{err}");
    let saved = complete_ticks(&Recording::open(&fixed).unwrap());
    eprintln!("stopped at tick {stopped_at}: {saved} complete ticks recovered");
    // What is lost is the open chunk, whose compressed bytes the file could not take: its
    // second of logical time (1000 ticks) from `saved`, which every chunk before it ends at,
    // and the few ticks the other channels were written ahead of the slowest (the recorder
    // takes up to 64 samples of a topic at a time; `stopped_at` is the newest tick written).
    // A chunk lost besides would be 1000 ticks more.
    assert!(
        saved > 0 && saved.is_multiple_of(1000) && saved <= stopped_at && stopped_at - saved < 1100,
        "stopped at tick {stopped_at}, {saved} complete ticks saved: {stdout}"
    );
}

/// Seeded positions in the message chunks of a golden: a flipped bit there is damage (exit
/// 2, one line naming the file), for `rig compare` on either side and for `rig replay`, never
/// a difference (exit 1).
#[test]
fn a_flipped_bit_is_reported_as_damage_by_replay_and_compare() {
    let g = golden("rfpt-disturbed");
    let bytes = std::fs::read(&g).unwrap();
    // The chunk records (opcode 0x06) of the file.
    let mut chunks = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == 0x06 {
            chunks.push((at, at + 9 + len));
        }
        at += 9 + len;
    }
    // Format 3 writes a chunk per second of logical time: the golden's second and its last tick.
    assert!(chunks.len() >= 2, "{chunks:?}");
    let dir = tempfile::tempdir().unwrap();
    let gs = g.to_str().unwrap();
    let mut tried = 0;
    for i in 0..12usize {
        let (start, end) = chunks[i % chunks.len()];
        let pos = start + (i * 7919 + 13) % (end - start);
        let mut flipped = bytes.clone();
        flipped[pos] ^= 1 << (i % 8);
        let path = dir.path().join(format!("flip-{i}.mcap"));
        std::fs::write(&path, &flipped).unwrap();
        let p = path.to_str().unwrap();
        for args in [
            vec!["compare", gs, p],
            vec!["compare", p, gs],
            vec!["replay", p, "--in-process"],
            vec!["replay", p, "--plant"],
        ] {
            let out = rig(&args);
            let (stdout, stderr) = text(&out);
            assert_eq!(
                out.status.code(),
                Some(2),
                "byte {pos}: rig {args:?}: {stdout}{stderr}"
            );
            assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
            assert!(
                stderr.contains(p)
                    && ["damaged", "corrupt", "cut off"]
                        .iter()
                        .any(|w| stderr.contains(w)),
                "byte {pos}: rig {args:?}: {stderr}"
            );
            assert!(!stdout.contains("DIFFERS"), "{stdout}");
            tried += 1;
        }
    }
    eprintln!("{tried} commands on 12 flipped files: every one reported damage (exit 2)");
}

/// No recording replaces a file unless asked to, and with `--force` only once the new run has
/// started; the recorder never truncates a file when no run starts.
#[test]
fn files_are_never_destroyed() {
    let dir = tempfile::tempdir().unwrap();
    let existing = dir.path().join("keep.mcap");
    std::fs::write(&existing, "precious").unwrap();
    let ns = namespace("keep");
    let e = existing.to_str().unwrap();
    // rig run: refused before anything starts.
    let out = rig(&["run", "--duration", "0.1", "--namespace", &ns, "-o", e]);
    let (_, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("keep.mcap: the file exists") && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(std::fs::read_to_string(&existing).unwrap(), "precious");
    // The scenario itself, even with --force.
    let scenario = dir.path().join("x.toml");
    std::fs::write(&scenario, "duration = 0.1\n").unwrap();
    let s = scenario.to_str().unwrap();
    for extra in [&[][..], &["--force"][..]] {
        let mut args = vec!["run", s, "--namespace", &ns, "-o", s];
        args.extend_from_slice(extra);
        let out = rig(&args);
        let (_, stderr) = text(&out);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains("is the scenario being run"), "{stderr}");
        assert_eq!(
            std::fs::read_to_string(&scenario).unwrap(),
            "duration = 0.1\n"
        );
    }
    // rig-recorder by hand: refused without --force, whether a run would start or not.
    let recorder = |extra: &[&str]| {
        Command::new(bin("rig-recorder"))
            .args([
                "--config",
                s,
                "--namespace",
                &ns,
                "--peer-timeout",
                "0.5",
                "--output",
                e,
            ])
            .args(extra)
            .output()
            .unwrap()
    };
    let out = recorder(&[]);
    let (_, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("the file exists"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&existing).unwrap(), "precious");
    // With --force and no run (no peers): the old file stays, nothing is left beside it.
    let out = recorder(&["--force"]);
    let (_, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("left as it was"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&existing).unwrap(), "precious");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        2,
        "a partial file was left"
    );
    // With --force and a run: replaced.
    let out = rig(&["run", s, "--namespace", &ns, "--quiet", "--force", "-o", e]);
    assert!(out.status.success(), "{}", text(&out).1);
    assert_eq!(complete_ticks(&Recording::open(&existing).unwrap()), 101);
    // Two rigs, one output: the second recorder cannot create it.
    let shared = dir.path().join("shared.mcap");
    let (ns1, ns2) = (namespace("one"), namespace("two"));
    // The first waits for its peers until it is stopped: its file stays while the second tries.
    let first = Command::new(bin("rig-recorder"))
        .args(["--config", s, "--namespace", &ns1, "--output"])
        .arg(&shared)
        .stderr(Stdio::null())
        .spawn();
    let mut first = first.unwrap();
    while !shared.exists() {
        std::thread::sleep(Duration::from_millis(5));
    }
    let second = Command::new(bin("rig-recorder"))
        .args([
            "--config",
            s,
            "--namespace",
            &ns2,
            "--peer-timeout",
            "1",
            "--output",
        ])
        .arg(&shared)
        .output()
        .unwrap();
    let (_, stderr) = text(&second);
    assert_eq!(second.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("shared.mcap: the file exists"), "{stderr}");
    kill(Pid::from_raw(first.id() as i32), Signal::SIGTERM).unwrap();
    first.wait().unwrap();
}

/// Every kind of bad input is one line naming the flag, key or file, with exit code 2, and
/// never a panic.
#[test]
fn bad_input_is_one_line_naming_what_is_wrong_with_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p.to_str().unwrap().to_string()
    };
    let ok = write("ok.toml", b"duration = 0.01\n");
    let three = write("three.toml", b"[plant.initial]\nq = [0, 1, 2]\n");
    let missing = write("missing.toml", b"[controller]\nlambda =\n");
    let damaged = {
        let b = std::fs::read(golden("pd-disturbed")).unwrap();
        write("damaged.mcap", &b[..b.len() / 2])
    };
    let out_file = dir.path().join("out.mcap");
    let o = out_file.to_str().unwrap().to_string();
    let g = golden("pd-disturbed").to_str().unwrap().to_string();
    let ns = namespace("bad");
    let mut cases: Vec<(Vec<String>, &str)> = Vec::new();
    let v = |xs: &[&str]| xs.iter().map(|s| s.to_string()).collect::<Vec<String>>();
    for value in ["nan", "-1", "1e300"] {
        cases.push((
            v(&["rig", "run", &ok, "--duration", value, "-o", &o]),
            "--duration",
        ));
        for binary in ["rig-plant", "rig-controller", "rig-recorder"] {
            let mut args = v(&[
                binary,
                "--config",
                &ok,
                "--namespace",
                &ns,
                "--peer-timeout",
                value,
            ]);
            if binary == "rig-recorder" {
                args.extend(v(&["--output", &o]));
            }
            cases.push((args, "--peer-timeout"));
        }
    }
    for value in ["nan", "2", "-0.1"] {
        cases.push((
            v(&["rig", "compare", &g, &g, "--tolerance", value]),
            "--tolerance",
        ));
        cases.push((
            v(&["rig", "replay", &g, "--in-process", "--tolerance", value]),
            "--tolerance",
        ));
    }
    cases.push((
        v(&["rig", "run", &ok, "--namespace=-x", "-o", &o]),
        "namespace `-x`",
    ));
    cases.push((
        v(&["rig-plant", "--config", &ok, "--namespace=-x"]),
        "namespace `-x`",
    ));
    cases.push((
        v(&["rig", "run", "/dev/zero", "-o", &o]),
        "/dev/zero: cannot read: is a character device, not a regular file",
    ));
    cases.push((
        v(&["rig", "run", &three, "-o", &o]),
        "key `plant.initial.q`",
    ));
    cases.push((
        v(&["rig", "run", &missing, "-o", &o]),
        "key `controller.lambda` has no value",
    ));
    cases.push((
        v(&["rig", "report", &g, &damaged]),
        "damaged.mcap: the file ends inside",
    ));
    cases.push((v(&["rig", "recover", &ok, "-o", &o]), "ok.toml"));
    cases.push((v(&["rig", "recover", &g, "-o", &ok]), "ok.toml"));
    for (args, needle) in &cases {
        let out = Command::new(bin(&args[0]))
            .args(&args[1..])
            .output()
            .unwrap();
        let (stdout, stderr) = text(&out);
        eprintln!(
            "{} -> {:?}: {}",
            args.join(" "),
            out.status.code(),
            stderr.trim()
        );
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stdout}{stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        assert!(
            stderr.contains(needle),
            "{args:?}: expected `{needle}` in {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    assert!(!out_file.exists(), "a refused command wrote its output");
}

/// SIGTERM ends `rig run` cleanly with exit code 143 (SIGINT's 130 is tested in end_to_end).
#[test]
fn sigterm_ends_a_run_cleanly_with_exit_code_143() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("term.mcap");
    let ns = namespace("term");
    let mut run = Command::new(bin("rig"))
        .args([
            "run",
            "--mode",
            "realtime",
            "--duration",
            "120",
            "--quiet",
            "--namespace",
            &ns,
            "-o",
        ])
        .arg(&out_path)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Once the recorder has flushed its first chunk, the run has started.
    while std::fs::metadata(&out_path).map_or(0, |m| m.len()) < 2000 {
        assert!(run.try_wait().unwrap().is_none());
        std::thread::sleep(Duration::from_millis(20));
    }
    signal(run.id(), Signal::SIGTERM);
    let out = run.wait_with_output().unwrap();
    let (stdout, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(143), "{stdout}{stderr}");
    assert!(stdout.contains("stopped early by request"), "{stdout}");
    let rec = Recording::open(&out_path).unwrap();
    let stop = rec.events().unwrap().into_iter().last().unwrap();
    assert_eq!(stop.kind, "stop");
}

/// In realtime a recorder that falls more than its buffer behind loses samples: they are
/// counted, recorded as `gap` events, printed by `rig run`, and fail the run when the scenario
/// asks for lossless recording.
#[test]
fn realtime_loss_is_counted_and_fails_a_lossless_run() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("lossless.toml");
    std::fs::write(
        &cfg,
        "name = \"lossless\"\nmode = \"realtime\"\nduration = 9.0\n[recording]\nlossless = true\n",
    )
    .unwrap();
    let out_path = dir.path().join("lossy.mcap");
    let ns = namespace("lossy");
    let mut run = Command::new(bin("rig"))
        .args([
            "run",
            cfg.to_str().unwrap(),
            "--quiet",
            "--namespace",
            &ns,
            // Past the 6 s pause: a frozen recorder must stay a lossy one, not a lost peer.
            "--peer-timeout",
            "30",
            "-o",
        ])
        .arg(&out_path)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let recorder = child_named(&mut run, "rig-recorder");
    // Until the run records (its first second's chunk is in the file): a loaded machine can
    // take seconds to start it, and a pause during the start loses nothing.
    let mut waited = 0;
    while std::fs::metadata(&out_path).map_or(0, |m| m.len()) < 20_000 {
        assert!(
            waited < 6000,
            "the run did not record its first second in 60 s"
        );
        std::thread::sleep(Duration::from_millis(10));
        waited += 1;
    }
    // 4096 samples (4.1 s at 1 ms) fit the recorder's buffer; a 6 s pause loses some.
    signal(recorder, Signal::SIGSTOP);
    std::thread::sleep(Duration::from_secs(6));
    signal(recorder, Signal::SIGCONT);
    let mut stdout = String::new();
    run.stdout
        .take()
        .unwrap()
        .read_to_string(&mut stdout)
        .unwrap();
    let out = run.wait_with_output().unwrap();
    let (_, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{stdout}{stderr}");
    assert!(
        stdout.contains("samples lost, which this run must not lose"),
        "{stdout}"
    );
    assert!(
        stderr.contains("samples were lost") && stderr.contains("recording.lossless"),
        "{stderr}"
    );
    let rec = Recording::open(&out_path).unwrap();
    let gaps = rec
        .events()
        .unwrap()
        .into_iter()
        .filter(|e| e.kind == "gap")
        .count();
    assert!(gaps > 0, "no gap event");
}

/// The independent Python check reports a damaged file as invalid instead of crashing (when the
/// Python `mcap` and `jsonschema` packages are installed, as CI installs them).
#[test]
fn validate_mcap_reports_a_damaged_file_as_invalid() {
    let have = Command::new("python3")
        .args(["-c", "import mcap, jsonschema"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        rig_tests::skip(
            "validate_mcap_reports_a_damaged_file_as_invalid",
            "python3 with mcap and jsonschema is not installed (CI installs them)",
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(golden("pd-disturbed")).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let script = workspace().join("tests/validate_mcap.py");
    let check = |args: &[&Path]| {
        let out = Command::new("python3")
            .arg(&script)
            .args(args)
            .output()
            .unwrap();
        (out.status.code(), text(&out))
    };
    let g = golden("pd-disturbed");
    let (code, (stdout, stderr)) = check(&[g.as_path(), cut.as_path()]);
    assert_eq!(code, Some(1), "{stdout}{stderr}");
    assert!(!stderr.contains("Traceback"), "{stderr}");
    assert!(
        stdout.contains(&format!("valid {}", g.display())),
        "{stdout}"
    );
    assert!(
        stdout.contains(&format!("INVALID {}", cut.display())),
        "{stdout}"
    );
}
