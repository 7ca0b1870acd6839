//! Replay-based regression tests: every golden recording in `tests/golden/` replays bit for bit
//! through the real controller process, the controller library and the plant model, and a fresh
//! closed-loop run of its scenario compares identical to it. Bad recordings are refused with
//! one line and exit code 2, never a panic. See `tests/README.md` for when goldens may change.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::Output;

use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2, status};
use recording::channels::{self, CHANNELS, Sample};
use recording::{CONFIG_ATTACHMENT, FORMAT, METADATA_NAME, Recording, RecordingWriter};
use rig_tests::{namespace, rig, rig_ok, run_lockstep, workspace};
use scenario::Scenario;

fn golden_dir() -> PathBuf {
    workspace().join("tests/golden")
}

fn golden(name: &str) -> PathBuf {
    golden_dir().join(format!("{name}.mcap"))
}

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The per-channel result lines of `rig replay` / `rig compare`.
fn channel_lines(stdout: &str) -> Vec<&str> {
    stdout.lines().filter(|l| l.starts_with('/')).collect()
}

/// Asserts a replay or comparison succeeded with every listed channel identical, `n` messages each.
fn assert_identical(out: &Output, what: &str, expected_channels: &[&str], n: usize) {
    let (stdout, stderr) = text(out);
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
    let lines = channel_lines(&stdout);
    assert_eq!(lines.len(), expected_channels.len(), "{what}:\n{stdout}");
    for (line, channel) in lines.iter().zip(expected_channels) {
        assert_eq!(
            *line,
            format!("{channel}: identical ({n} messages)"),
            "{what}:\n{stdout}"
        );
    }
}

/// Asserts a replay succeeded with every listed channel identical, `n` messages each, and the
/// channels the recorder makes of them identical too: the events and the log, and the 3D scene
/// of the states (`/tf`, `/scene`) or of the diagnostics (`/scene/nominal`).
fn assert_replayed(out: &Output, what: &str, expected_channels: &[&str], n: usize) {
    let (stdout, stderr) = text(out);
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
    let mut also = vec![channels::EVENTS, channels::LOG];
    if expected_channels.contains(&channels::STATE) {
        also.extend([channels::TRANSFORMS, channels::SCENE]);
    }
    if expected_channels.contains(&channels::DIAGNOSTICS) {
        also.push(channels::SCENE_NOMINAL);
    }
    let mut lines = channel_lines(&stdout);
    for channel in expected_channels {
        let line = format!("{channel}: identical ({n} messages)");
        assert!(
            lines.contains(&line.as_str()),
            "{what}: no `{line}`:\n{stdout}"
        );
        lines.retain(|l| *l != line);
    }
    let mut named: Vec<&str> = lines
        .iter()
        .map(|l| {
            assert!(l.contains(": identical ("), "{what}:\n{stdout}");
            l.split(':').next().unwrap_or_default()
        })
        .collect();
    named.sort();
    also.sort();
    assert_eq!(named, also, "{what}:\n{stdout}");
}

fn states_in(path: &Path) -> usize {
    Recording::open(path)
        .unwrap()
        .messages(channels::STATE)
        .len()
}

#[derive(Debug, Clone, Copy)]
enum Replay {
    Process,
    InProcess,
    Plant,
}

fn check_replay(name: &str, how: Replay) {
    let path = golden(name);
    let n = states_in(&path);
    let ns = namespace("replay");
    let p = path.to_str().unwrap();
    let (args, expected): (Vec<&str>, &[&str]) = match how {
        Replay::Process => (
            vec!["replay", p, "--namespace", &ns],
            &[channels::COMMAND, channels::DIAGNOSTICS],
        ),
        Replay::InProcess => (
            vec!["replay", p, "--in-process"],
            &[channels::COMMAND, channels::DIAGNOSTICS],
        ),
        Replay::Plant => (vec!["replay", p, "--plant"], &[channels::STATE]),
    };
    let out = rig(&args);
    assert_replayed(&out, &format!("{how:?} replay of {name}"), expected, n);
    if let Replay::InProcess = how {
        let (stdout, _) = text(&out);
        assert!(
            stdout.contains("speed: control law") && stdout.contains("speed: decoding"),
            "{stdout}"
        );
    }
}

fn check_rerun(name: &str) {
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join(format!("{name}.mcap"));
    let scenario = golden_dir().join(format!("{name}.toml"));
    run_lockstep(Some(&scenario), None, &fresh);
    let out = rig(&[
        "compare",
        golden(name).to_str().unwrap(),
        fresh.to_str().unwrap(),
    ]);
    // Every channel but the wall clock's, in the order `rig compare` prints them (by name): the
    // 3D scene and the log too, which are as deterministic as the rest.
    let mut compared: Vec<&str> = CHANNELS
        .iter()
        .map(|c| c.name)
        .filter(|c| !channels::wall_clock().any(|w| w == *c))
        .collect();
    compared.sort();
    let rec = Recording::open(&fresh).unwrap();
    let (stdout, _) = text(&out);
    assert!(!stdout.contains("scenarios differ"), "{stdout}");
    let lines = channel_lines(&stdout);
    assert!(
        out.status.success(),
        "closed-loop rerun of {name} differs from its golden:\n{stdout}"
    );
    assert_eq!(lines.len(), compared.len(), "{stdout}");
    for (line, channel) in lines.iter().zip(compared) {
        let n = rec.messages(channel).len();
        assert!(n > 0, "{channel} is empty");
        assert_eq!(
            *line,
            format!("{channel}: identical ({n} messages)"),
            "{stdout}"
        );
    }
}

macro_rules! goldens {
    ($($module:ident => $name:literal),* $(,)?) => {
        /// Every golden recording, by its file stem.
        const GOLDENS: &[&str] = &[$($name),*];
        $(
            mod $module {
                #[test]
                fn replay_through_controller_process() {
                    super::check_replay($name, super::Replay::Process);
                }
                #[test]
                fn replay_in_process() {
                    super::check_replay($name, super::Replay::InProcess);
                }
                #[test]
                fn replay_plant() {
                    super::check_replay($name, super::Replay::Plant);
                }
                #[test]
                fn closed_loop_rerun_matches_the_golden() {
                    super::check_rerun($name);
                }
            }
        )*
    };
}

// One module of four tests per `tests/golden/*.toml`, found by build.rs.
include!(concat!(env!("OUT_DIR"), "/goldens.rs"));

/// Every scenario in `tests/golden/` has its recording, every law has a golden with and
/// without disturbance, the configurations users run beyond the paper's defaults have one each
/// (RK4, a force limit that saturates, a second trajectory, other RFPT start-up cycles, the
/// robustness set), each recording was made from its scenario as it is now, and the goldens
/// stay small enough to live in the repository.
#[test]
fn goldens_are_complete_current_and_small() {
    let mut on_disk: Vec<String> = std::fs::read_dir(golden_dir())
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "toml")
                .then(|| p.file_stem().unwrap().to_string_lossy().into_owned())
        })
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = GOLDENS.iter().map(|s| s.to_string()).collect();
    listed.sort();
    assert_eq!(on_disk, listed, "build.rs did not find every golden");
    let mut covered = Vec::new();
    let mut total = 0;
    let (mut rk4, mut saturated, mut trajectory, mut startup, mut robust) =
        (false, false, false, false, false);
    for name in GOLDENS {
        let path = golden(name);
        total += std::fs::metadata(&path)
            .unwrap_or_else(|e| panic!("{}: {e}: run tests/golden/regenerate.sh", path.display()))
            .len();
        let rec = Recording::open(&path).unwrap();
        let embedded = rec.scenario().unwrap();
        let mut scenario = Scenario::load(&golden_dir().join(format!("{name}.toml"))).unwrap();
        scenario.mode = scenario::Mode::Lockstep;
        assert_eq!(
            embedded, scenario,
            "{name}: the recording was not made from the scenario beside it"
        );
        assert_eq!(rec.metadata["mode"], "lockstep", "{name}");
        covered.push((embedded.controller.law, embedded.disturbance.is_none()));
        let rfpt = matches!(
            embedded.controller.law,
            scenario::LawName::Rfpt | scenario::LawName::RfptNorm
        );
        rk4 |= embedded.plant.integrator == scenario::Integrator::Rk4;
        saturated |= rec
            .states()
            .unwrap()
            .iter()
            .any(|s| s.status & status::SATURATED != 0);
        trajectory |= embedded.trajectory != scenario::Trajectory::default();
        startup |= rfpt && embedded.controller.rfpt.startup_cycles != 10;
        let p = &embedded.controller.rfpt;
        robust |= rfpt && (p.a, p.b, p.k) == (2e-3, 0.4, -1000.0);
    }
    assert!(GOLDENS.len() >= 15, "{} goldens", GOLDENS.len());
    for law in scenario::LawName::ALL {
        for disturbed in [false, true] {
            assert!(
                covered.contains(&(law, !disturbed)),
                "no golden for {} {}: `tests/golden/regenerate.sh --new-law {0}` writes and records both",
                law.as_str(),
                if disturbed {
                    "disturbed"
                } else {
                    "undisturbed"
                }
            );
        }
    }
    assert!(rk4, "no golden on the RK4 integrator");
    assert!(saturated, "no golden saturates a force limit");
    assert!(trajectory, "no golden on another trajectory");
    assert!(startup, "no golden with other RFPT start-up cycles");
    assert!(robust, "no golden with the RFPT robustness set");
    // Goldens of 1 s at about 0.45 MB each (15 of them: 6.8 MB). The limit keeps the
    // repository from growing by accident (zstd data does not delta-compress in git), per
    // golden so that a new law's two goldens are no accident: it was 5 MB for the first ten,
    // 6.5 MB since the five configurations above were added, and is 7 MB for 15 (0.467 MB
    // each) since format hilrig-recording/2: each file repeats the Foxglove schemas
    // uncompressed in its summary (25 KB, compact) and holds the 3D scene. A higher zstd level
    // would fit 6.5 MB but halves the recorder's lockstep throughput.
    let limit = 7_000_000 * GOLDENS.len() as u64 / 15;
    assert!(
        total < limit,
        "{} golden recordings take {total} bytes; keep them under {limit} (7 MB per 15)",
        GOLDENS.len()
    );
}

fn set_key(toml: &str, key: &str, value: &str) -> String {
    let mut found = false;
    let out: Vec<String> = toml
        .lines()
        .map(|l| {
            if l.split('=').next().is_some_and(|k| k.trim() == key) {
                found = true;
                format!("{key} = {value}")
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(found, "no key `{key}` in the scenario");
    out.join("\n") + "\n"
}

/// A realtime run that met every deadline is the lockstep run of the same scenario, on every
/// channel but the wall clock's and the events. Deadlines are missed on a loaded machine, so
/// that branch may not be reached; every realtime run must still replay exactly: the plant
/// from the recorded applied commands, and the controller from the recorded states.
#[test]
fn realtime_run_is_lockstep_when_no_deadline_is_missed_and_always_replays() {
    let dir = tempfile::tempdir().unwrap();
    // A 10 ms period leaves 5 ms per command, so that runs on a loaded machine can meet every
    // deadline; the property does not depend on the period.
    let base = std::fs::read_to_string(golden_dir().join("rfpt-disturbed.toml")).unwrap();
    let scenario = set_key(&set_key(&base, "period", "0.01"), "duration", "0.5");
    let config = dir.path().join("realtime.toml");
    std::fs::write(&config, scenario).unwrap();
    let config = config.to_str().unwrap();
    let lockstep = dir.path().join("lockstep.mcap");
    run_lockstep(Some(Path::new(config)), None, &lockstep);
    let deterministic = [channels::STATE, channels::COMMAND, channels::DIAGNOSTICS];
    let mut compared_with_lockstep = false;
    for attempt in 0..4 {
        let realtime = dir.path().join(format!("realtime-{attempt}.mcap"));
        let rt = realtime.to_str().unwrap();
        let ns = namespace("realtime");
        rig_ok(&[
            "run",
            config,
            "--mode",
            "realtime",
            "--namespace",
            &ns,
            "--quiet",
            "--output",
            rt,
        ]);
        let rec = Recording::open(&realtime).unwrap();
        let states = rec.states().unwrap();
        let last = states.last().unwrap();
        let gaps = rec
            .events()
            .unwrap()
            .iter()
            .filter(|e| e.kind == "gap")
            .count();
        let n = states.len();
        eprintln!(
            "realtime attempt {attempt}: {} misses, {} late, {gaps} gaps",
            last.missed_commands, last.late_commands
        );
        assert_ne!(
            last.status & status::FINAL,
            0,
            "the realtime run did not end with a final state"
        );

        // The plant: the recording says which command was applied at each tick.
        assert_replayed(
            &rig(&["replay", rt, "--plant"]),
            "plant replay of a realtime run",
            &[channels::STATE],
            n,
        );
        // The controller answers states, whatever their timing: unless it lost some (a gap).
        let controller = rig(&["replay", rt, "--in-process"]);
        if gaps == 0 {
            assert_replayed(
                &controller,
                "controller replay of a realtime run",
                &[channels::COMMAND, channels::DIAGNOSTICS],
                n,
            );
        } else {
            let (_, stderr) = text(&controller);
            assert_eq!(controller.status.code(), Some(2), "{stderr}");
            assert!(stderr.contains("has a gap"), "{stderr}");
        }

        if last.missed_commands == 0 && last.late_commands == 0 && gaps == 0 {
            let list = deterministic.join(",");
            let out = rig(&[
                "compare",
                rt,
                lockstep.to_str().unwrap(),
                "--channels",
                &list,
            ]);
            assert_identical(&out, "realtime vs lockstep", &deterministic, n);
            let (stdout, _) = text(&out);
            assert!(
                stdout.contains("note: the embedded scenarios differ, first at `mode`"),
                "{stdout}"
            );
            compared_with_lockstep = true;
            break;
        }
    }
    if !compared_with_lockstep {
        eprintln!(
            "every realtime run missed a deadline: realtime == lockstep was not checked this time"
        );
    }
}

/// Changing one law parameter is found at the first tick it matters, with both scenarios named.
#[test]
fn a_changed_law_parameter_is_reported_at_its_first_tick() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(golden_dir().join("rfpt-disturbed.toml")).unwrap();
    let config = dir.path().join("lambda.toml");
    std::fs::write(&config, set_key(&base, "lambda", "25.0")).unwrap();
    let changed = dir.path().join("lambda.mcap");
    run_lockstep(Some(&config), None, &changed);
    let out = rig(&[
        "compare",
        golden("rfpt-disturbed").to_str().unwrap(),
        changed.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{stdout}{stderr}");
    assert!(
        stdout.contains(
            "note: the embedded scenarios differ, first at `controller.lambda`: 30.0 vs 25.0"
        ),
        "{stdout}"
    );
    let command = stdout
        .lines()
        .find(|l| l.starts_with(channels::COMMAND))
        .unwrap();
    // State 0 has zero error, but a nonzero velocity error: the force differs from tick 0.
    assert!(
        command.starts_with("/controller/command: DIFFERS from tick 0, `force[0]`: A "),
        "{command}"
    );
    assert!(
        command.contains("largest abs deviation") && command.contains("largest rel deviation"),
        "{command}"
    );
    // A tolerance does not hide a real change, and a tolerance of the same channel against
    // itself passes.
    let out = rig(&[
        "compare",
        golden("rfpt-disturbed").to_str().unwrap(),
        changed.to_str().unwrap(),
        "--tolerance",
        "1e-3",
    ]);
    assert_eq!(out.status.code(), Some(1));
}

/// A channel only one recording declares (a build with another channel table made the other)
/// is noted, not compared; a declared channel with fewer messages is a difference.
#[test]
fn a_channel_of_another_build_is_noted_and_a_short_channel_differs() {
    let dir = tempfile::tempdir().unwrap();
    let g = golden("pd-disturbed");
    let newer = dir.path().join("newer.mcap");
    let extra: &[&str] = &[r#"{"tick":0}"#, r#"{"tick":1}"#];
    rewrite_filtered(
        &g,
        &newer,
        true,
        FORMAT,
        |_, d| Some(d.to_vec()),
        &[("/future/channel", extra)],
    );
    let out = rig(&["compare", g.to_str().unwrap(), newer.to_str().unwrap()]);
    let (stdout, _) = text(&out);
    assert!(out.status.success(), "{stdout}");
    assert!(
        stdout.contains("note: /future/channel is only in B (2 messages; a channel of another build), not compared"),
        "{stdout}"
    );
    assert!(
        !channel_lines(&stdout)
            .iter()
            .any(|l| l.starts_with("/future")),
        "{stdout}"
    );
    let shorter = dir.path().join("shorter.mcap");
    rewrite_filtered(
        &g,
        &shorter,
        true,
        FORMAT,
        |c, d| (c != channels::EVENTS).then(|| d.to_vec()),
        &[],
    );
    let out = rig(&["compare", g.to_str().unwrap(), shorter.to_str().unwrap()]);
    let (stdout, _) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains("/rig/events: DIFFERS A has 2 messages, B has 0"),
        "{stdout}"
    );
}

/// A copy of a golden with every commanded force one ulp off: bit-exact comparison finds it,
/// a relative tolerance of 1e-12 accepts it and says so, and nothing else changed.
#[test]
fn a_tolerance_accepts_rounding_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let nudged = dir.path().join("nudged.mcap");
    rewrite_with(
        &golden("rfpt-disturbed"),
        &nudged,
        true,
        FORMAT,
        |channel, data| {
            if channel != channels::COMMAND {
                return data.to_vec();
            }
            let mut v: serde_json::Value = serde_json::from_slice(data).unwrap();
            for f in v["force"].as_array_mut().unwrap() {
                let x = f.as_f64().unwrap();
                *f = serde_json::json!(f64::from_bits(x.to_bits() + 1));
            }
            serde_json::to_vec(&v).unwrap()
        },
    );
    let (g, n) = (
        golden("rfpt-disturbed"),
        nudged.to_str().unwrap().to_string(),
    );
    let exact = rig(&["compare", g.to_str().unwrap(), &n]);
    let (stdout, _) = text(&exact);
    assert_eq!(exact.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains("/controller/command: DIFFERS from tick 0, `force[0]`"),
        "{stdout}"
    );
    let tolerant = rig(&["compare", g.to_str().unwrap(), &n, "--tolerance", "1e-12"]);
    let (stdout, _) = text(&tolerant);
    assert!(tolerant.status.success(), "{stdout}");
    let command = stdout
        .lines()
        .find(|l| l.starts_with(channels::COMMAND))
        .unwrap();
    assert!(
        command.starts_with(
            "/controller/command: within tolerance 1e-12 (1001 messages, 1001 not bit-identical)"
        ),
        "{command}"
    );
    assert!(
        stdout.contains("/plant/state: identical (1001 messages)"),
        "{stdout}"
    );
}

/// With a force limit, the plant replay saturates the recorded command again: the applied force
/// and the saturation bit are checked, not copied.
#[test]
fn plant_replay_saturates_the_recorded_commands_again() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(golden_dir().join("sliding-mode-disturbed.toml")).unwrap();
    let scenario = base.replace(
        "[plant]\nintegrator = \"euler\"\n",
        "[plant]\nintegrator = \"rk4\"\nforce-limit = [300.0, 40.0]\n",
    );
    assert_ne!(scenario, base);
    let config = dir.path().join("limited.toml");
    std::fs::write(&config, scenario).unwrap();
    let out = dir.path().join("limited.mcap");
    run_lockstep(Some(&config), None, &out);
    let rec = Recording::open(&out).unwrap();
    let states = rec.states().unwrap();
    let saturated = states
        .iter()
        .filter(|s| s.status & status::SATURATED != 0)
        .count();
    assert!(saturated > 0, "the test must saturate the plant");
    let p = out.to_str().unwrap();
    assert_replayed(
        &rig(&["replay", p, "--plant"]),
        "plant replay with saturation",
        &[channels::STATE],
        states.len(),
    );
    assert_replayed(
        &rig(&["replay", p, "--in-process"]),
        "controller replay",
        &[channels::COMMAND, channels::DIAGNOSTICS],
        states.len(),
    );
}

// ---- Bad input ------------------------------------------------------------------------------

/// Every way `rig replay` and `rig compare` read `bad`: each must refuse it with exit code 2 and
/// one line naming the file and containing `needle`.
fn assert_refused(bad: &Path, needle: &str) {
    let good = golden("pd-disturbed");
    let (b, g) = (bad.to_str().unwrap(), good.to_str().unwrap());
    let ns = namespace("bad");
    let runs: [Vec<&str>; 5] = [
        vec!["replay", b, "--namespace", &ns],
        vec!["replay", b, "--in-process"],
        vec!["replay", b, "--plant"],
        vec!["compare", b, g],
        vec!["compare", g, b],
    ];
    for args in runs {
        let out = rig(&args);
        let (stdout, stderr) = text(&out);
        assert_eq!(out.status.code(), Some(2), "rig {args:?}: {stdout}{stderr}");
        assert!(!stderr.contains("panicked"), "rig {args:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "rig {args:?}: {stderr}");
        assert!(
            stderr.contains(b) && stderr.contains(needle),
            "rig {args:?}: expected `{needle}`: {stderr}"
        );
        assert!(channel_lines(&stdout).is_empty(), "rig {args:?}: {stdout}");
    }
}

#[test]
fn a_file_that_is_not_mcap_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.mcap");
    std::fs::write(&path, "name = \"a scenario, not a recording\"\n").unwrap();
    assert_refused(&path, "not an MCAP file");
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, "").unwrap();
    assert_refused(&empty, "not an MCAP file");
    assert_refused(&dir.path().join("missing.mcap"), "cannot read");
}

#[test]
fn a_truncated_recording_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(golden("pd-disturbed")).unwrap();
    for (i, cut) in [bytes.len() - 1, bytes.len() / 2, bytes.len() / 5, 40]
        .into_iter()
        .enumerate()
    {
        let path = dir.path().join(format!("cut-{i}.mcap"));
        std::fs::write(&path, &bytes[..cut]).unwrap();
        assert_refused(&path, "it was cut off");
    }
}

/// Copies a recording message for message with the mcap crate itself, optionally without the
/// embedded scenario or with another format in the `rig` metadata: what another tool might write.
fn rewrite(from: &Path, to: &Path, attach_config: bool, format: &str) {
    rewrite_with(from, to, attach_config, format, |_, data| data.to_vec());
}

/// [`rewrite`], with each message's data passed through `edit(channel, data)`, which may
/// drop it (`None`).
fn rewrite_with(
    from: &Path,
    to: &Path,
    attach_config: bool,
    format: &str,
    edit: impl Fn(&str, &[u8]) -> Vec<u8>,
) {
    rewrite_filtered(
        from,
        to,
        attach_config,
        format,
        |c, d| Some(edit(c, d)),
        &[],
    );
}

/// The most general copy: `edit` may drop messages; `extra` channels are declared with their
/// messages (one JSON message per entry).
fn rewrite_filtered(
    from: &Path,
    to: &Path,
    attach_config: bool,
    format: &str,
    edit: impl Fn(&str, &[u8]) -> Option<Vec<u8>>,
    extra: &[(&str, &[&str])],
) {
    let rec = Recording::open(from).unwrap();
    let mut w = mcap::Writer::new(BufWriter::new(File::create(to).unwrap())).unwrap();
    let scenario = rec.scenario().unwrap();
    for c in &CHANNELS {
        let schema = w
            .add_schema(c.schema_name, "jsonschema", &(c.schema)(&scenario))
            .unwrap();
        let id = w
            .add_channel(schema, c.name, "json", &BTreeMap::new())
            .unwrap();
        for (i, m) in rec.messages(c.name).iter().enumerate() {
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: i as u32,
                log_time: m.log_time,
                publish_time: m.log_time,
            };
            if let Some(data) = edit(c.name, &m.data) {
                w.write_to_known_channel(&header, &data).unwrap();
            }
        }
    }
    for (name, messages) in extra {
        let schema = w
            .add_schema("test.Extra", "jsonschema", br#"{"type":"object"}"#)
            .unwrap();
        let id = w
            .add_channel(schema, name, "json", &BTreeMap::new())
            .unwrap();
        for (i, m) in messages.iter().enumerate() {
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: i as u32,
                log_time: i as u64,
                publish_time: i as u64,
            };
            w.write_to_known_channel(&header, m.as_bytes()).unwrap();
        }
    }
    if attach_config {
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: CONFIG_ATTACHMENT.to_string(),
            media_type: "application/toml".to_string(),
            data: rec.config.as_bytes().into(),
        })
        .unwrap();
    }
    let mut metadata = rec.metadata.clone();
    metadata.insert("format".into(), format.into());
    w.write_metadata(&mcap::records::Metadata {
        name: METADATA_NAME.to_string(),
        metadata,
    })
    .unwrap();
    w.finish().unwrap();
}

#[test]
fn a_faithful_copy_by_another_writer_replays_identically() {
    // The control for the two tests below: the copy itself changes nothing that matters.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy.mcap");
    rewrite(&golden("pd-disturbed"), &copy, true, FORMAT);
    let n = states_in(&copy);
    let c = copy.to_str().unwrap();
    assert_replayed(
        &rig(&["replay", c, "--in-process"]),
        "replay of a copy",
        &[channels::COMMAND, channels::DIAGNOSTICS],
        n,
    );
    let out = rig(&["compare", golden("pd-disturbed").to_str().unwrap(), c]);
    assert!(out.status.success(), "{}", text(&out).0);
}

/// The channels the recorder makes of the replayed samples are compared, not only the
/// samples: a copy whose 3D ghost and start event were changed replays as different, on those
/// two channels and the log of the event, through the library and through the process.
#[test]
fn a_changed_scene_or_event_is_a_difference_of_that_channel() {
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("changed.mcap");
    rewrite_with(
        &golden("pd-disturbed"),
        &copy,
        true,
        FORMAT,
        |channel, data| {
            let text = String::from_utf8_lossy(data);
            match channel {
                channels::SCENE_NOMINAL => text.replace("\"id\":\"nominal\"", "\"id\":\"ghost\""),
                channels::EVENTS => text.replace("first state received", "first state seen"),
                _ => text.into_owned(),
            }
            .into_bytes()
        },
    );
    let c = copy.to_str().unwrap();
    let ns = namespace("changed");
    for args in [
        vec!["replay", c, "--in-process"],
        vec!["replay", c, "--namespace", &ns],
    ] {
        let out = rig(&args);
        let (stdout, stderr) = text(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}:\n{stdout}{stderr}");
        let differing: Vec<&str> = channel_lines(&stdout)
            .into_iter()
            .filter(|l| !l.contains(": identical ("))
            .map(|l| l.split(':').next().unwrap_or_default())
            .collect();
        assert_eq!(
            differing,
            [channels::EVENTS, channels::SCENE_NOMINAL],
            "{args:?}:\n{stdout}"
        );
    }
}

#[test]
fn a_recording_without_its_scenario_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no-config.mcap");
    rewrite(&golden("pd-disturbed"), &path, false, FORMAT);
    assert_refused(&path, "no `config.toml` attachment");
}

#[test]
fn a_recording_of_an_unknown_format_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("future.mcap");
    rewrite(&golden("pd-disturbed"), &path, true, "hilrig-recording/99");
    assert_refused(
        &path,
        "recording format `hilrig-recording/99` is not one this build reads",
    );
}

/// A recording of the first format (`Option` fields as type lists, clock readings beyond 2^53 on
/// `/rig/timing`) is refused with the advice to record it again, not misread.
#[test]
fn a_recording_of_the_old_format_is_refused_with_advice() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("old.mcap");
    rewrite(&golden("pd-disturbed"), &path, true, "hilrig-recording/1");
    assert_refused(
        &path,
        "recording format `hilrig-recording/1` is too old for this build (it reads hilrig-recording/2, hilrig-recording/3): record it again",
    );
}

#[test]
fn a_recording_with_a_gap_in_its_ticks_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gap.mcap");
    let scenario = Scenario {
        duration: 0.03,
        ..Scenario::default()
    };
    let mut w = RecordingWriter::create(&path, &scenario, &BTreeMap::new()).unwrap();
    for tick in (0..=30).filter(|&t| t != 12) {
        let state = PlantStateV2 {
            tick,
            q: [0.01 * tick as f64, 1.0],
            applied_command: tick.saturating_sub(1),
            ..PlantStateV2::ZERO
        };
        w.write_sample(&Sample::State(state)).unwrap();
        w.write_sample(&Sample::Command(CommandV3::at(tick, [1.0, 2.0])))
            .unwrap();
        let diagnostics = DiagnosticsV2 {
            tick,
            law: scenario.controller.law as u32,
            ..DiagnosticsV2::ZERO
        };
        w.write_sample(&Sample::Diagnostics(diagnostics)).unwrap();
    }
    w.finish().unwrap();
    assert_refused(&path, "has a gap: tick 11 is followed by tick 13");
}

#[test]
fn bad_arguments_are_refused() {
    let g = golden("pd-disturbed");
    let g = g.to_str().unwrap();
    for args in [
        vec!["replay", g, "--in-process", "--tolerance=-1"],
        vec!["compare", g, g, "--tolerance", "nan"],
        vec!["compare", g, g, "--channels", "/plant/stat"],
    ] {
        let out = rig(&args);
        let (_, stderr) = text(&out);
        assert_eq!(out.status.code(), Some(2), "rig {args:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "rig {args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

/// `rig report` handles any finite value: a golden whose state at one tick has `q1` at
/// -1.2e308 and `qd2` at the largest float (its CRCs and schema still good) gets its table
/// and its figure.
#[test]
fn report_draws_a_recording_with_values_near_the_largest_float() {
    let dir = tempfile::tempdir().unwrap();
    let huge = dir.path().join("huge.mcap");
    rewrite_with(&golden("pd-disturbed"), &huge, true, FORMAT, |c, data| {
        if c != channels::STATE {
            return data.to_vec();
        }
        let mut v: serde_json::Value = serde_json::from_slice(data).unwrap();
        if v["tick"] == 700 {
            v["q"][0] = serde_json::json!(-1.2e308);
            v["qd"][1] = serde_json::json!(f64::MAX);
        }
        serde_json::to_vec(&v).unwrap()
    });
    Recording::open(&huge).unwrap();
    let out_dir = dir.path().join("report");
    let out = rig(&[
        "report",
        huge.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stdout}{stderr}");
    let figures: Vec<PathBuf> = std::fs::read_dir(out_dir.join("figures"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(figures.len(), 1, "{figures:?}");
    assert!(std::fs::metadata(&figures[0]).unwrap().len() > 10_000);
}
