//! `rig sweep`: a cell is the lockstep rig bit for bit, the results do not depend on the
//! number of threads, shards merge into the single run, and bad input is one line and exit 2.
//! Every sweep here is tiny (a few cells of under a second), so the file runs in seconds.

use std::path::{Path, PathBuf};

use recording::{CommandRecord, Recording, StateRecord, channels};
use rig_tests::{namespace, rig, rig_ok, run_lockstep, workspace};
use scenario::{Integrator, LawName, Scenario};
use sweep::cell::{self, Outcome};
use sweep::closed_loop::{self, End, Trace};
use sweep::{Grid, Sweep};

/// A sweep of 5 x 3 cells, 0.4 s each, for two laws, over the initial error of the disturbed
/// paper scenario; its base is copied next to it. Big errors so that some cells diverge.
fn tiny(dir: &Path) -> PathBuf {
    std::fs::copy(
        workspace().join("configs/paper/rfpt-disturbed.toml"),
        dir.join("base.toml"),
    )
    .unwrap();
    let path = dir.join("tiny.toml");
    std::fs::write(
        &path,
        r#"
name = "tiny"
description = "A tiny sweep for the tests."
base = "base.toml"
laws = ["slotine-li", "rfpt"]
duration = 0.4
[[axes]]
key = "initial-error[0]"
from = -2.0
to = 2.0
steps = 5
[[axes]]
key = "initial-error[1]"
values = [-0.5, 0.0, 0.4]
[converged]
after = 0.2
rms-error = [2e-2, 2e-2]
[diverged]
error = [3.0, 1.0]
"#,
    )
    .unwrap();
    path
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The files a whole sweep writes, by name.
fn outputs(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|n| {
            let bytes = read(&dir.join(&n));
            (n, bytes)
        })
        .collect()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The recording's messages on `channel`, as bytes.
fn messages(rec: &Recording, channel: &str) -> Vec<Vec<u8>> {
    rec.messages(channel)
        .iter()
        .map(|m| m.data.clone())
        .collect()
}

/// Runs `scenario` through `rig run --mode lockstep` and through the cell's closed loop, and
/// asserts that `/plant/state` and `/controller/command` are the same bytes (so the same f64
/// bits: the JSON round-trips exactly). Returns the recording and the closed loop's end.
/// A plant that becomes non-finite ends the rig with exit code 1 after a complete recording.
fn assert_rig_equals_closed_loop(scenario: &Scenario, dir: &Path, tag: &str) -> (Recording, End) {
    let config = dir.join(format!("{tag}.toml"));
    std::fs::write(&config, scenario.to_toml()).unwrap();
    let output = dir.join(format!("{tag}.mcap"));
    let mut trace = Trace::default();
    let end = closed_loop::run(scenario, &mut trace);
    if let End::Fault { .. } = end {
        let ns = namespace("sweep-fault");
        let out = rig(&[
            "run",
            s(&config),
            "--mode",
            "lockstep",
            "--namespace",
            &ns,
            "--output",
            s(&output),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(err.contains("non-finite"), "{err}");
    } else {
        run_lockstep(Some(&config), None, &output);
    }
    let rec = Recording::open(&output).unwrap();
    let p = scenario.period;
    // The recorder makes one record per finite sample (a non-finite one becomes a fault event).
    let states: Vec<Vec<u8>> = trace
        .states
        .iter()
        .filter_map(|s| StateRecord::from_wire(s, p).ok())
        .map(|r| serde_json::to_vec(&r).unwrap())
        .collect();
    let commands: Vec<Vec<u8>> = trace
        .commands
        .iter()
        .filter_map(|c| CommandRecord::from_wire(c, p).ok())
        .map(|r| serde_json::to_vec(&r).unwrap())
        .collect();
    for (channel, ours) in [(channels::STATE, &states), (channels::COMMAND, &commands)] {
        let recorded = messages(&rec, channel);
        assert_eq!(recorded.len(), ours.len(), "{tag}: {channel} messages");
        for (k, (a, b)) in recorded.iter().zip(ours.iter()).enumerate() {
            assert!(
                a == b,
                "{tag}: {channel} message {k} differs:\n  rig:  {}\n  cell: {}",
                String::from_utf8_lossy(a),
                String::from_utf8_lossy(b)
            );
        }
    }
    (rec, end)
}

/// The cells of a sweep for every law, Euler and RK4, disturbed: the rig records exactly the
/// states and commands the cell computes, and the cell's statistics are those of the recording.
#[test]
fn a_cell_is_the_lockstep_rig_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = Sweep::load(&tiny(dir.path())).unwrap();
    // Off the grid, but a cell like any other: inside every law's basin (Slotine-Li's is small).
    let values = [0.2, -0.1];
    for (law, integrator) in [
        (LawName::Pd, Integrator::Euler),
        (LawName::SlidingMode, Integrator::Rk4),
        (LawName::SlotineLi, Integrator::Euler),
        (LawName::Rfpt, Integrator::Euler),
        (LawName::RfptNorm, Integrator::Rk4),
    ] {
        let mut sweep = sweep.clone();
        sweep.file.laws = vec![law];
        sweep.base.plant.integrator = integrator;
        let scenario = cell::scenario(&sweep, &values, law).unwrap();
        let tag = format!("{}-{integrator:?}", law.as_str());
        let (rec, end) = assert_rig_equals_closed_loop(&scenario, dir.path(), &tag);
        assert_eq!(end, End::Completed { last_tick: 400 }, "{tag}");
        // The cell's numbers are the recording's: the same sums in the same order.
        let row = cell::run(&sweep, 8, &values, law);
        assert_ne!(row.outcome.as_str(), "invalid", "{tag}");
        let stats = row.stats.unwrap();
        assert_eq!(stats.last_tick, 400, "{tag}");
        let states = rec.states().unwrap();
        let diagnostics = rec.diagnostics().unwrap();
        let mut max_force = [0.0f64; 2];
        let mut max_error = [0.0f64; 2];
        let mut sum = [0.0; 2];
        for (s, d) in states.iter().zip(&diagnostics) {
            for i in 0..2 {
                max_force[i] = max_force[i].max(s.force[i].abs());
                max_error[i] = max_error[i].max(d.error[i].abs());
                sum[i] += d.error[i] * d.error[i];
            }
        }
        let rms = sum.map(|x| (x / states.len() as f64).sqrt());
        assert_eq!(stats.max_force, max_force, "{tag}");
        assert_eq!(stats.max_error, max_error, "{tag}");
        assert_eq!(stats.rms_error, rms, "{tag}");
    }
}

/// A cell whose plant becomes non-finite: the rig ends on the faulted state as the closed loop
/// does, and the cell (which stops at its bound earlier) is the recording's prefix.
#[test]
fn a_diverging_cell_is_the_rig_up_to_the_fault() {
    let dir = tempfile::tempdir().unwrap();
    let mut sweep = Sweep::load(&tiny(dir.path())).unwrap();
    sweep.file.laws = vec![LawName::SlotineLi];
    // Outside Slotine-Li's small basin: its plant is non-finite within 0.1 s.
    let values = [1.0, 0.0];
    let scenario = cell::scenario(&sweep, &values, LawName::SlotineLi).unwrap();
    let (rec, end) = assert_rig_equals_closed_loop(&scenario, dir.path(), "blow-up");
    let End::Fault { last_tick } = end else {
        panic!("expected a non-finite plant, got {end:?}")
    };
    assert!(last_tick < 400, "{last_tick}");
    assert!(
        rec.events().unwrap().iter().any(|e| e.kind == "fault"),
        "the recorder saw the fault"
    );
    let row = cell::run(&sweep, 0, &values, LawName::SlotineLi);
    let Outcome::Diverged { tick, .. } = row.outcome else {
        panic!("{:?}", row.outcome)
    };
    assert!(tick <= last_tick);
}

/// The tiny sweep through `rig sweep`: some cells converge, some diverge, and the files are
/// the same bytes on 1 thread and on 3.
#[test]
fn results_do_not_depend_on_the_number_of_threads() {
    let dir = tempfile::tempdir().unwrap();
    let file = tiny(dir.path());
    let (one, three) = (dir.path().join("one"), dir.path().join("three"));
    rig_ok(&["sweep", s(&file), "--jobs", "1", "--out", s(&one)]);
    rig_ok(&["sweep", s(&file), "--jobs", "3", "--out", s(&three)]);
    let a = outputs(&one);
    let names: Vec<&str> = a.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "heatmap-rfpt.png",
            "heatmap-slotine-li.png",
            "heatmaps.png",
            "report.md",
            "results.csv",
            "sweep.toml"
        ]
    );
    let csv = String::from_utf8(read(&one.join("results.csv"))).unwrap();
    assert_eq!(csv.lines().count(), 1 + 15 * 2);
    assert!(csv.contains(",converged,"), "{csv}");
    assert!(csv.contains(",diverged,"), "{csv}");
    let report = String::from_utf8(read(&one.join("report.md"))).unwrap();
    assert!(report.contains("| rfpt |"), "{report}");
    for ((name, x), (_, y)) in a.iter().zip(&outputs(&three)) {
        assert!(x == y, "{name} differs between --jobs 1 and --jobs 3");
    }
}

/// Three shards, merged, are the single run, byte for byte; a missing or repeated shard is
/// refused with exit code 2.
#[test]
fn shards_merge_into_the_single_run() {
    let dir = tempfile::tempdir().unwrap();
    let file = tiny(dir.path());
    let whole = dir.path().join("whole");
    rig_ok(&["sweep", s(&file), "--out", s(&whole)]);
    let shards: Vec<PathBuf> = (0..3)
        .map(|i| {
            let out = dir.path().join(format!("shard-{i}"));
            rig_ok(&[
                "sweep",
                s(&file),
                "--shard",
                &format!("{i}/3"),
                "--jobs",
                "2",
                "--out",
                s(&out),
            ]);
            out
        })
        .collect();
    let merged = dir.path().join("merged");
    // Any order of the folders.
    rig_ok(&[
        "sweep",
        "merge",
        s(&shards[2]),
        s(&shards[0]),
        s(&shards[1]),
        "--out",
        s(&merged),
    ]);
    let (a, b) = (outputs(&whole), outputs(&merged));
    assert_eq!(a.len(), b.len());
    for ((name, x), (other, y)) in a.iter().zip(&b) {
        assert_eq!(name, other);
        assert!(x == y, "{name} of the merge differs from the single run");
    }
    for bad in [
        vec![s(&shards[0]), s(&shards[1])],
        vec![s(&shards[0]), s(&shards[1]), s(&shards[1])],
    ] {
        let mut args = vec!["sweep", "merge"];
        args.extend(bad);
        let out = rig(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains("shard"), "{err}");
    }
}

/// `--cell K --record`: the real rig reruns the cell and the recording is the cell.
#[test]
fn a_cell_reruns_through_the_rig() {
    let dir = tempfile::tempdir().unwrap();
    let file = tiny(dir.path());
    let mcap = dir.path().join("cell.mcap");
    let ns = namespace("sweep-cell");
    let out = rig_ok(&[
        "sweep",
        s(&file),
        "--cell",
        "7",
        "--law",
        "rfpt",
        "--record",
        s(&mcap),
        "--namespace",
        &ns,
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("7,rfpt,0,0,"), "{stdout}");
    assert!(
        stdout.contains("/plant/state: identical (401 messages)")
            && stdout.contains("/controller/command: identical (401 messages)"),
        "{stdout}"
    );
    let rec = Recording::open(&mcap).unwrap();
    assert_eq!(rec.scenario().unwrap().name, "tiny-cell-7-rfpt");
}

/// Bad input is one line naming the file and the key (or the argument), and exit code 2.
#[test]
fn bad_sweep_input_is_one_line_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let file = tiny(dir.path());
    let text = std::fs::read_to_string(&file).unwrap();
    let cases: Vec<(String, Vec<String>, &str)> = vec![
        (
            text.replace("steps = 5", "steps = 5\nstep = 1"),
            vec![],
            "step",
        ),
        (
            text.replace("initial-error[0]", "plant.mass"),
            vec![],
            "axes[0].key",
        ),
        (
            text.replace("base.toml", "missing.toml"),
            vec![],
            "missing.toml",
        ),
        (text.clone(), vec!["--shard".into(), "3/3".into()], "3/3"),
        (text.clone(), vec!["--jobs".into(), "0".into()], "--jobs"),
        (text.clone(), vec!["--cell".into(), "15".into()], "--cell"),
    ];
    for (n, (content, extra, expected)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("bad-{n}.toml"));
        std::fs::write(&path, content).unwrap();
        let mut args = vec!["sweep".to_string(), s(&path).to_string()];
        args.extend(extra.iter().cloned());
        args.extend(["--out".into(), s(&dir.path().join("out")).into()]);
        let out = rig(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expected), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        if extra.is_empty() || extra[0] == "--cell" {
            assert_eq!(err.trim().lines().count(), 1, "{err}");
        }
    }
}

/// An RFPT K that does not contract is an invalid cell with the scenario's reason, not a crash.
#[test]
fn an_invalid_cell_is_reported_not_run() {
    let dir = tempfile::tempdir().unwrap();
    let mut sweep = Sweep::load(&tiny(dir.path())).unwrap();
    sweep.base.controller.rfpt.k = 2000.0;
    sweep.file.laws = vec![LawName::Rfpt];
    let row = cell::run(&sweep, 0, &[0.0, 0.0], LawName::Rfpt);
    let Outcome::Invalid { reason } = &row.outcome else {
        panic!("{:?}", row.outcome)
    };
    assert!(
        reason.contains("controller.rfpt.k") && reason.contains("contracts"),
        "{reason}"
    );
    assert!(row.stats.is_none());
}

/// Every shipped sweep runs from a clean clone: a few of its cells, for every law.
#[test]
fn shipped_sweeps_run() {
    let dir = workspace().join("configs/sweeps");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let sweep = Sweep::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let grid = Grid::of(&sweep);
        // The first, the middle and the last cell.
        for c in [0, grid.cells() / 2, grid.cells() - 1] {
            for law in &sweep.file.laws {
                let row = cell::run(&sweep, c, &grid.values(c), *law);
                assert_eq!(row.cell, c);
                n += 1;
            }
        }
    }
    assert!(n >= 3 * 5, "{n} runs");
}
