//! What the rig does with inputs and outputs it must not use, through the real binaries: files
//! that are not regular files (FIFOs, sockets), flags out of range, outputs the recorder
//! refuses, peers that never come, absurd trajectories, and recordings with nothing in them.

use std::fs::OpenOptions;
use std::io::{BufRead, BufReader};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::os::unix::net::UnixListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use rig_tests::{bin, copy_recording, namespace, rig, workspace};

fn golden(name: &str) -> PathBuf {
    workspace()
        .join("tests/golden")
        .join(format!("{name}.mcap"))
}

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

fn mkfifo(path: &Path) {
    let made = Command::new("mkfifo").arg(path).status().unwrap();
    assert!(made.success(), "mkfifo {}", path.display());
}

fn is_fifo(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_fifo())
}

fn is_socket(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_socket())
}

/// A short lockstep scenario.
fn scenario(dir: &Path) -> PathBuf {
    let path = dir.join("short.toml");
    std::fs::write(&path, "duration = 0.05\nmode = \"lockstep\"\n").unwrap();
    path
}

/// Whether the stop signals SIGINT and SIGTERM are blocked in the main thread of `pid`.
fn stop_signals_blocked(pid: u32) -> Option<bool> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let mask = status.lines().find_map(|l| l.strip_prefix("SigBlk:"))?;
    let mask = u64::from_str_radix(mask.trim(), 16).ok()?;
    let bit = |s: Signal| 1u64 << (s as u32 - 1);
    Some(mask & (bit(Signal::SIGINT) | bit(Signal::SIGTERM)) != 0)
}

/// Runs `cmd` to its end, watching the FIFO `fifo`: a process that opened it for reading
/// (where it would block until a writer comes, for ever) is caught doing so, released and
/// reported. Opening a FIFO for writing without blocking succeeds only while it has a reader.
fn run_beside_fifo(cmd: &mut Command, fifo: &Path) -> Output {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if let Ok(writer) = OpenOptions::new()
            .write(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(fifo)
        {
            let blocked = stop_signals_blocked(child.id());
            // The reader sees the end of the file and goes on.
            drop(writer);
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "{cmd:?} opened the FIFO {} for reading (SIGINT and SIGTERM blocked: {blocked:?}): {}",
                fifo.display(),
                text(&out).1
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Asserts `out` is one line of bad input (exit code 2) containing every one of `needles`.
fn assert_bad_input(what: &str, out: &Output, needles: &[&str]) {
    let (stdout, stderr) = text(out);
    assert_eq!(out.status.code(), Some(2), "{what}: {stdout}{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{what}: {stderr}");
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{what}: expected `{needle}` in {stderr}"
        );
    }
}

/// A FIFO, a socket or a directory given as a scenario, a sweep or a recording is refused
/// before it is opened, by every tool and process that reads one.
#[test]
fn inputs_that_are_not_regular_files_are_refused_before_they_are_opened() {
    let dir = tempfile::tempdir().unwrap();
    let (toml, mcap) = (dir.path().join("fifo.toml"), dir.path().join("fifo.mcap"));
    mkfifo(&toml);
    mkfifo(&mcap);
    let socket = dir.path().join("socket.mcap");
    let _listener = UnixListener::bind(&socket).unwrap();
    let out = dir.path().join("out.mcap");
    let ns = namespace("fifo");
    let g = golden("pd-disturbed");
    let (t, m, o) = (s(&toml), s(&mcap), s(&out));
    let process = |name: &str| {
        let mut c = Command::new(bin(name));
        c.args(["--config", t, "--namespace", &ns, "--start-timeout", "5"]);
        if name == "rig-recorder" {
            c.args(["--output", o]);
        }
        c
    };
    let tool = |args: &[&str]| {
        let mut c = Command::new(bin("rig"));
        c.args(args);
        c
    };
    let cases: Vec<(Command, &Path)> = vec![
        (tool(&["run", t, "--namespace", &ns, "-o", o]), &toml),
        (process("rig-plant"), &toml),
        (process("rig-controller"), &toml),
        (process("rig-recorder"), &toml),
        (tool(&["sweep", t, "--out", o]), &toml),
        (tool(&["compare", m, s(&g)]), &mcap),
        (tool(&["compare", s(&g), m]), &mcap),
        (tool(&["replay", m, "--in-process"]), &mcap),
        (tool(&["report", m]), &mcap),
        (tool(&["recover", m, "-o", o]), &mcap),
    ];
    for (mut cmd, fifo) in cases {
        let what = format!("{cmd:?}");
        let result = run_beside_fifo(&mut cmd, fifo);
        assert_bad_input(
            &what,
            &result,
            &[s(fifo), "is a FIFO (named pipe), not a regular file"],
        );
        assert!(is_fifo(fifo));
    }
    for args in [
        vec!["compare", s(&socket), s(&g)],
        vec!["report", s(&socket)],
        vec!["run", s(dir.path()), "--namespace", &ns, "-o", o],
    ] {
        let result = rig(&args);
        assert_bad_input(&format!("rig {args:?}"), &result, &["not a regular file"]);
    }
    assert!(!out.exists(), "a refused command wrote its output");
}

/// `--force` replaces a regular file only: a FIFO or a socket under the output's name is left
/// as it is, by `rig run` and by `rig-recorder`, and the refusal says what the path is.
#[test]
fn force_never_replaces_what_is_not_a_regular_file() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = scenario(dir.path());
    let fifo = dir.path().join("fifo.mcap");
    mkfifo(&fifo);
    let socket = dir.path().join("socket.mcap");
    let _listener = UnixListener::bind(&socket).unwrap();
    assert!(is_fifo(&fifo) && is_socket(&socket));
    for (path, what) in [(&fifo, "is a FIFO (named pipe)"), (&socket, "is a socket")] {
        let kind = |p: &Path| std::fs::symlink_metadata(p).map(|m| m.file_type()).ok();
        let before = kind(path);
        let ns = namespace("force");
        let out = rig(&[
            "run",
            s(&cfg),
            "--quiet",
            "--force",
            "--namespace",
            &ns,
            "-o",
            s(path),
        ]);
        assert_bad_input(
            "rig run --force",
            &out,
            &[s(path), what, "even with --force"],
        );
        assert_eq!(kind(path), before, "rig run replaced {}", path.display());
        let out = Command::new(bin("rig-recorder"))
            .args([
                "--config",
                s(&cfg),
                "--namespace",
                &ns,
                "--peer-timeout",
                "0.5",
            ])
            .args(["--force", "--output", s(path)])
            .output()
            .unwrap();
        assert_bad_input("rig-recorder --force", &out, &[s(path), what]);
        assert_eq!(
            kind(path),
            before,
            "rig-recorder replaced {}",
            path.display()
        );
    }
    // Nothing was left beside them.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);
}

/// Every flag of `rig run` is checked before anything starts: a `--peer-timeout` that is not
/// a usable number of seconds is one line and exit code 2, and no process ran.
#[test]
fn a_peer_timeout_out_of_range_is_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = scenario(dir.path());
    let out = dir.path().join("out.mcap");
    let ns = namespace("timeout");
    for value in ["-0.5", "0.0", "1e-400", "2e6", "-inf", "soon"] {
        let result = rig(&[
            "run",
            s(&cfg),
            "--namespace",
            &ns,
            "--peer-timeout",
            value,
            "-o",
            s(&out),
        ]);
        assert_bad_input(
            &format!("--peer-timeout {value}"),
            &result,
            &["--peer-timeout"],
        );
        assert!(text(&result).0.is_empty(), "{value}: the run started");
        assert!(!out.exists());
        let plant = Command::new(bin("rig-plant"))
            .args([
                "--config",
                s(&cfg),
                "--namespace",
                &ns,
                "--peer-timeout",
                value,
            ])
            .output()
            .unwrap();
        assert_bad_input(&format!("rig-plant {value}"), &plant, &["--peer-timeout"]);
    }
}

/// An output the recorder cannot create (its folder is missing) is bad input: `rig run` exits
/// with 2 and the recorder's reason, and sends nobody to `rig recover`.
#[test]
fn an_output_the_recorder_refuses_is_bad_input_of_rig_run() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = scenario(dir.path());
    let out = dir.path().join("missing/deeper/x.mcap");
    for quiet in [true, false] {
        let ns = namespace("refused");
        let mut args = vec!["run", s(&cfg), "--namespace", &ns, "-o", s(&out)];
        if quiet {
            args.push("--quiet");
        }
        let result = rig(&args);
        let (stdout, stderr) = text(&result);
        assert_eq!(result.status.code(), Some(2), "{stdout}{stderr}");
        assert!(!stderr.contains("rig recover"), "{stderr}");
        let last = stderr.trim().lines().last().unwrap_or_default();
        assert!(
            last.starts_with("rig: rig-recorder refused to run (exit status: 2)"),
            "{stderr}"
        );
        if quiet {
            // The recorder's own line, passed on.
            assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
            assert!(
                last.contains("x.mcap: cannot create") && last.contains("No such file"),
                "{stderr}"
            );
        }
        assert!(!dir.path().join("missing").exists());
    }
}

/// A process that gives up waiting names only the peers that did not come.
#[test]
fn a_start_timeout_names_only_the_missing_peer() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = scenario(dir.path());
    let ns = namespace("missing");
    let mut recorder = Command::new(bin("rig-recorder"))
        .args([
            "--config",
            s(&cfg),
            "--namespace",
            &ns,
            "--start-timeout",
            "600",
        ])
        .args(["--output", s(&dir.path().join("r.mcap"))])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The recorder says it waits once it has been on the bus for a second.
    let (lines_tx, lines) = mpsc::channel();
    let stderr = BufReader::new(recorder.stderr.take().unwrap());
    let reader = std::thread::spawn(move || {
        for line in stderr.lines().map_while(Result::ok) {
            let _ = lines_tx.send(line);
        }
    });
    let waiting = lines.recv().expect("the recorder's first line");
    assert!(
        waiting.contains("waiting for rig-plant and rig-controller"),
        "{waiting}"
    );
    let plant = Command::new(bin("rig-plant"))
        .args([
            "--config",
            s(&cfg),
            "--namespace",
            &ns,
            "--start-timeout",
            "1.5",
        ])
        .output()
        .unwrap();
    let (_, stderr) = text(&plant);
    assert_eq!(plant.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "rig-plant: rig-controller did not appear on namespace `{ns}` within 1.5 s"
        )),
        "{stderr}"
    );
    assert!(!stderr.contains("rig-recorder"), "{stderr}");
    kill(Pid::from_raw(recorder.id() as i32), Signal::SIGTERM).unwrap();
    let status = recorder.wait().unwrap();
    assert_eq!(status.code(), Some(143));
    reader.join().unwrap();
}

/// A nominal trajectory of absurd size or frequency (finite, but no motion the ticks can
/// follow) is refused by validation, naming the key.
#[test]
fn an_absurd_trajectory_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.mcap");
    for (sine, key) in [
        (
            "{ amplitude = [3e200, 0.2], omega = [0.5, 1.0] }",
            "trajectory.sines[0].amplitude[0]",
        ),
        (
            "{ amplitude = [1.0, 0.2], omega = [0.5, 2.5e4] }",
            "trajectory.sines[0].omega[1]",
        ),
    ] {
        let cfg = dir.path().join("absurd.toml");
        std::fs::write(&cfg, format!("[trajectory]\nsines = [{sine}]\n")).unwrap();
        let ns = namespace("absurd");
        let result = rig(&["run", s(&cfg), "--namespace", &ns, "-o", s(&out)]);
        assert_bad_input(sine, &result, &[key]);
        assert!(!out.exists());
    }
}

/// Where the first chunk of an MCAP file starts, and how long its body is.
fn first_chunk(bytes: &[u8]) -> (usize, usize) {
    let mut at = mcap::MAGIC.len();
    loop {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == 0x06 {
            return (at, len);
        }
        at += 9 + len;
    }
}

/// A file cut inside its first chunk holds no message: `rig recover` recovers nothing, which
/// is exit code 2, and writes nothing.
#[test]
fn recovering_nothing_is_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(golden("rfpt-undisturbed")).unwrap();
    let (chunk, len) = first_chunk(&bytes);
    for cut in [chunk + 9 + len / 3, chunk + 5] {
        let damaged = dir.path().join(format!("cut-{cut}.mcap"));
        std::fs::write(&damaged, &bytes[..cut]).unwrap();
        let fixed = dir.path().join(format!("fixed-{cut}.mcap"));
        let result = rig(&["recover", s(&damaged), "-o", s(&fixed)]);
        assert_bad_input(
            "recover",
            &result,
            &[s(&damaged), "nothing could be recovered"],
        );
        assert!(
            !fixed.exists(),
            "cut at {cut}: an empty recovery was written"
        );
    }
}

/// `rig compare` says what it compared: two empty recordings are the same and it says so; an
/// empty one against a full one has nothing in common to compare (exit code 2).
#[test]
fn compare_says_what_it_compared() {
    let dir = tempfile::tempdir().unwrap();
    let g = golden("pd-undisturbed");
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    for empty in [&a, &b] {
        copy_recording(&g, empty, mcap::WriteOptions::new(), false, |_, _, t| t);
    }
    let result = rig(&["compare", s(&a), s(&b)]);
    let (stdout, stderr) = text(&result);
    assert_eq!(result.status.code(), Some(0), "{stdout}{stderr}");
    assert!(
        stdout.contains("neither declares a channel, so there was nothing to compare"),
        "{stdout}"
    );
    let result = rig(&["compare", s(&a), s(&g)]);
    assert_bad_input(
        "empty vs full",
        &result,
        &["nothing to compare", "no channel in common"],
    );
    let result = rig(&["compare", s(&g), s(&g)]);
    let (stdout, _) = text(&result);
    assert!(result.status.success(), "{stdout}");
    let last = stdout.trim().lines().last().unwrap_or_default();
    assert!(
        last.starts_with(&format!("compared A = {} (", g.display()))
            && last.contains("each message's data and log time"),
        "{stdout}"
    );
}

/// `rig compare` compares each message's MCAP log time, not only its data.
#[test]
fn compare_finds_a_message_moved_in_time() {
    let dir = tempfile::tempdir().unwrap();
    let g = golden("pd-disturbed");
    let (same, moved) = (dir.path().join("same.mcap"), dir.path().join("moved.mcap"));
    copy_recording(&g, &same, mcap::WriteOptions::new(), true, |_, _, t| t);
    copy_recording(&g, &moved, mcap::WriteOptions::new(), true, |c, i, t| {
        if c == recording::channels::DIAGNOSTICS && i == 321 {
            t + 7_000_000_000
        } else {
            t
        }
    });
    let result = rig(&["compare", s(&g), s(&same)]);
    assert!(result.status.success(), "{}", text(&result).0);
    for args in [
        vec![s(&g), s(&moved)],
        vec![s(&g), s(&moved), "--tolerance", "0.5"],
    ] {
        let result = rig(&[&["compare"][..], &args].concat());
        let (stdout, stderr) = text(&result);
        assert_eq!(result.status.code(), Some(1), "{stdout}{stderr}");
        assert!(
            stdout.contains(&format!(
                "{}: DIFFERS from tick 321, `log_time`: A 321000000 vs B 7321000000; 1 of",
                recording::channels::DIAGNOSTICS
            )),
            "{stdout}"
        );
    }
}

/// A recording whose writer stored its data-section CRC as 0 is refused, naming the CRC and
/// the flag that reads it anyway; with the flag it reads, and compares identical.
#[test]
fn a_missing_crc_is_refused_unless_accepted_on_purpose() {
    let dir = tempfile::tempdir().unwrap();
    let g = golden("slotine-li-disturbed");
    let copy = dir.path().join("no-crc.mcap");
    let options = mcap::WriteOptions::new().calculate_data_section_crc(false);
    copy_recording(&g, &copy, options, true, |_, _, t| t);
    for args in [vec!["compare", s(&g), s(&copy)], vec!["report", s(&copy)]] {
        let result = rig(&args);
        assert_bad_input(
            &format!("{args:?}"),
            &result,
            &[s(&copy), "no data section CRC", "--accept-missing-crc"],
        );
        let accepted = rig(&[&args[..], &["--accept-missing-crc"]].concat());
        let (stdout, stderr) = text(&accepted);
        assert!(accepted.status.success(), "{args:?}: {stdout}{stderr}");
    }
}
