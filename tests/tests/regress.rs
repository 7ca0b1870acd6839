//! `rig regress` on a folder of goldens: a deliberately changed gain in one copy is one failed
//! testcase naming its field and tick, with a diff recording that shows the change from there
//! on; a damaged file beside them is exit 2 with every other file still reported.
//!
//! With `HILRIG_JUNIT_XSD` set (CI sets it to Jenkins' `junit-10.xsd`), the JUnit reports are
//! also validated against that schema by `tests/validate_junit.py` (Python `lxml`).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use recording::{CONFIG_ATTACHMENT, METADATA_NAME, Recording, channels};
use rig_tests::{namespace, rig, workspace};

fn goldens() -> Vec<PathBuf> {
    let mut all: Vec<PathBuf> = std::fs::read_dir(workspace().join("tests/golden"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    all.sort();
    all
}

fn text(out: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Copies `from` to `to` message for message with the mcap crate, the embedded scenario's RFPT
/// gain `K` set to `k`: a recording of the same run by a build whose law has another gain.
fn copy_with_gain(from: &Path, to: &Path, k: f64) {
    copy_with(from, to, k, None);
}

/// [`copy_with_gain`], and with the embedded scenario's `mode` set to `mode`.
fn copy_with(from: &Path, to: &Path, k: f64, mode: Option<&str>) {
    // Raw samples kept raw: the copy is in the format of `from`.
    let rec = Recording::open_raw(from).unwrap();
    let format = rec.kept_format();
    let mut config: toml::Table = toml::from_str(&rec.config).unwrap();
    if let Some(mode) = mode {
        config.insert("mode".into(), toml::Value::String(mode.into()));
    }
    let rfpt = config["controller"]["rfpt"].as_table().unwrap().clone();
    let mut rfpt = rfpt;
    assert_ne!(rfpt["k"].as_float(), Some(k));
    rfpt.insert("k".into(), toml::Value::Float(k));
    config["controller"]
        .as_table_mut()
        .unwrap()
        .insert("rfpt".into(), toml::Value::Table(rfpt));
    let scenario = rec.scenario().unwrap();
    let mut w = mcap::Writer::new(BufWriter::new(File::create(to).unwrap())).unwrap();
    w.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: CONFIG_ATTACHMENT.to_string(),
        media_type: "application/toml".to_string(),
        data: toml::to_string(&config).unwrap().into_bytes().into(),
    })
    .unwrap();
    w.write_metadata(&mcap::records::Metadata {
        name: METADATA_NAME.to_string(),
        metadata: rec.metadata.clone(),
    })
    .unwrap();
    for c in &channels::CHANNELS {
        let declared = c.declared(format);
        let schema = w
            .add_schema(
                declared.schema_name,
                declared.schema_encoding,
                &c.schema_in(format, &scenario),
            )
            .unwrap();
        let id = w
            .add_channel(schema, c.name, declared.message_encoding, &BTreeMap::new())
            .unwrap();
        for (i, m) in rec.messages(c.name).iter().enumerate() {
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: i as u32,
                log_time: m.log_time,
                publish_time: m.log_time,
            };
            w.write_to_known_channel(&header, &m.data).unwrap();
        }
    }
    w.finish().unwrap();
}

/// Validates a JUnit report against the schema in `HILRIG_JUNIT_XSD`, if set.
fn validate_junit(report: &Path, tests: usize, failures: usize, errors: usize) {
    let Some(xsd) = std::env::var_os("HILRIG_JUNIT_XSD") else {
        eprintln!(
            "note: HILRIG_JUNIT_XSD is not set: {} not checked against the JUnit schema",
            report.display()
        );
        return;
    };
    let out = Command::new("python3")
        .arg(workspace().join("tests/validate_junit.py"))
        .arg("--xsd")
        .arg(xsd)
        .args(["--tests", &tests.to_string()])
        .args(["--failures", &failures.to_string()])
        .args(["--errors", &errors.to_string()])
        .arg(report)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
}

/// The `/diff/plant/state` messages of a diff recording: (tick, any nonzero difference).
fn state_differences(diff: &Path) -> Vec<(u64, bool)> {
    let rec = recording::ChannelMessages::open(diff, "/diff/plant/state").unwrap();
    rec.map(|m| {
        let v: serde_json::Value = serde_json::from_slice(&m.unwrap().data).unwrap();
        let tick = v["tick"].as_u64().unwrap();
        let nonzero = v
            .as_object()
            .unwrap()
            .iter()
            .filter(|(k, _)| *k != "tick" && *k != "t")
            .flat_map(|(_, x)| match x {
                serde_json::Value::Array(xs) => xs.clone(),
                x => vec![x.clone()],
            })
            .any(|x| x.as_f64().is_some_and(|x| x != 0.0));
        (tick, nonzero)
    })
    .collect()
}

#[test]
fn a_changed_gain_fails_one_testcase_with_a_diff_and_a_damaged_file_is_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let suite = dir.path().join("goldens");
    std::fs::create_dir(&suite).unwrap();
    let all = goldens();
    assert!(all.len() >= 15, "{} goldens", all.len());
    let changed = "rfpt-startup-50-disturbed.mcap";
    for g in &all {
        let name = g.file_name().unwrap();
        if name == changed {
            copy_with_gain(g, &suite.join(name), -2100.0);
        } else {
            std::fs::copy(g, suite.join(name)).unwrap();
        }
    }
    let junit = dir.path().join("report.xml");
    let diffs = dir.path().join("diffs");
    let s = suite.to_str().unwrap();
    let args = [
        "regress",
        s,
        "--in-process",
        "--junit",
        junit.to_str().unwrap(),
        "--diff-out",
        diffs.to_str().unwrap(),
    ];
    let out = rig(&args);
    let all_text = text(&out);
    assert_eq!(out.status.code(), Some(1), "{all_text}");
    // K enters the diagnostics' contraction from tick 2; the start-up cycles command without
    // it, so the first 50 commands (and the first 51 states) are the recorded ones.
    let rows: Vec<&str> = all_text.lines().filter(|l| l.starts_with('|')).collect();
    let row = rows
        .iter()
        .find(|l| l.contains(changed))
        .unwrap_or_else(|| panic!("no row for {changed}:\n{all_text}"));
    let expected = "/controller/diagnostics `contraction[0]` at tick 2: recorded ";
    assert!(row.contains("DIFFERS") && row.contains(expected), "{row}");
    assert_eq!(rows.len(), all.len() + 2, "{all_text}");
    assert_eq!(
        rows.iter().filter(|l| l.contains("| DIFFERS ")).count(),
        1,
        "{all_text}"
    );
    assert_eq!(
        rows.iter().filter(|l| l.contains("| identical ")).count(),
        all.len() - 1,
        "{all_text}"
    );
    let report = std::fs::read_to_string(&junit).unwrap();
    assert_eq!(report.matches("<testcase ").count(), all.len(), "{report}");
    assert_eq!(report.matches("<failure ").count(), 1, "{report}");
    assert!(
        report.contains(&format!("message=\"{expected}")),
        "the failure names field and tick:\n{report}"
    );
    assert!(
        report.contains("/controller/command: DIFFERS from tick 50, `force[0]`: recorded "),
        "{report}"
    );
    validate_junit(&junit, all.len(), 1, 0);

    // The diff recording: the state is the recorded one up to the tick of the first changed
    // command and differs from the next tick on; the event is at the first difference.
    let diff = diffs.join("rfpt-startup-50-disturbed.diff.mcap");
    let states = state_differences(&diff);
    assert!(!states.is_empty());
    assert_eq!(states.first().unwrap().0, 0);
    for (tick, nonzero) in &states {
        assert_eq!(*nonzero, *tick > 50, "tick {tick}");
    }
    let events: Vec<serde_json::Value> = recording::ChannelMessages::open(&diff, "/diff/events")
        .unwrap()
        .map(|m| serde_json::from_slice(&m.unwrap().data).unwrap())
        .collect();
    assert_eq!(events.len(), 1);
    assert_eq!(events[0]["tick"], 2);
    assert!(
        events[0]["detail"].as_str().unwrap().starts_with(expected),
        "{events:?}"
    );
    for side in ["/recorded", "/replayed"] {
        for c in [channels::STATE, channels::COMMAND, channels::DIAGNOSTICS] {
            let n = recording::ChannelMessages::open(&diff, &format!("{side}{c}"))
                .unwrap()
                .count();
            assert_eq!(n, states.len(), "{side}{c}");
        }
    }
    assert_eq!(std::fs::read_dir(&diffs).unwrap().count(), 1);

    // Through the bus (the rig's three processes), the changed file alone gives the same row.
    let ns = namespace("regress");
    let alone = rig(&[
        "regress",
        suite.join(changed).to_str().unwrap(),
        "--namespace",
        &ns,
    ]);
    assert_eq!(alone.status.code(), Some(1), "{}", text(&alone));
    assert!(text(&alone).contains(expected), "{}", text(&alone));

    // A damaged file in the folder: exit 2, and every other file still has its row.
    let bytes = std::fs::read(&all[0]).unwrap();
    std::fs::write(suite.join("damaged.mcap"), &bytes[..bytes.len() / 2]).unwrap();
    let out = rig(&args);
    let all_text = text(&out);
    assert_eq!(out.status.code(), Some(2), "{all_text}");
    let damaged = all_text
        .lines()
        .find(|l| l.starts_with('|') && l.contains("damaged.mcap"))
        .unwrap();
    assert!(
        damaged.contains("ERROR") && damaged.contains("cut off"),
        "{damaged}"
    );
    for g in &all {
        let name = g.file_name().unwrap().to_str().unwrap();
        assert!(
            all_text
                .lines()
                .any(|l| l.starts_with('|') && l.contains(name)),
            "{name} not reported:\n{all_text}"
        );
    }
    validate_junit(&junit, all.len() + 1, 1, 1);
}

/// A suite file skips a file with its reason and gives a channel's field a tolerance; a bad
/// key is refused with exit 2 naming it.
#[test]
fn a_suite_file_skips_with_reasons_and_sets_tolerances() {
    let dir = tempfile::tempdir().unwrap();
    let all = goldens();
    let (a, b) = (&all[0], &all[1]);
    for g in [a, b] {
        std::fs::copy(g, dir.path().join(g.file_name().unwrap())).unwrap();
    }
    let suite = dir.path().join("suite.toml");
    std::fs::write(
        &suite,
        format!(
            "[tolerance]\n\"/plant/state.qdd\" = 1e-9\n\n[[skip]]\nfile = \"{}\"\nreason = \"kept for its history\"\n",
            b.file_name().unwrap().to_str().unwrap()
        ),
    )
    .unwrap();
    let junit = dir.path().join("report.xml");
    let out = rig(&[
        "regress",
        dir.path().to_str().unwrap(),
        "--in-process",
        "--suite",
        suite.to_str().unwrap(),
        "--junit",
        junit.to_str().unwrap(),
    ]);
    let t = text(&out);
    assert_eq!(out.status.code(), Some(0), "{t}");
    assert!(t.contains("skipped: kept for its history"), "{t}");
    let report = std::fs::read_to_string(&junit).unwrap();
    assert!(
        report.contains("<skipped message=\"kept for its history\"/>"),
        "{report}"
    );
    validate_junit(&junit, 2, 0, 0);

    std::fs::write(&suite, "[tolerance]\n\"/plant/stat\" = 1e-9\n").unwrap();
    let out = rig(&[
        "regress",
        dir.path().to_str().unwrap(),
        "--in-process",
        "--suite",
        suite.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        text(&out).contains("tolerance `/plant/stat`"),
        "{}",
        text(&out)
    );
}

/// `rig compare A B --output`: the diff recording of a golden and a run of its scenario with
/// another gain, which differs from tick 50 on, as `rig compare` says.
#[test]
fn compare_writes_a_diff_recording() {
    let dir = tempfile::tempdir().unwrap();
    let golden = workspace().join("tests/golden/rfpt-startup-50-disturbed.mcap");
    let base =
        std::fs::read_to_string(workspace().join("tests/golden/rfpt-startup-50-disturbed.toml"))
            .unwrap();
    let config = dir.path().join("k.toml");
    let edited = base.replace("k = -2000.0\n", "k = -2100.0\n");
    assert_ne!(edited, base);
    std::fs::write(&config, edited).unwrap();
    let other = dir.path().join("k.mcap");
    rig_tests::run_lockstep(Some(&config), None, &other);
    let diff = dir.path().join("diff.mcap");
    let out = rig(&[
        "compare",
        golden.to_str().unwrap(),
        other.to_str().unwrap(),
        "--output",
        diff.to_str().unwrap(),
    ]);
    let t = text(&out);
    assert_eq!(out.status.code(), Some(1), "{t}");
    assert!(
        t.contains("/controller/command: DIFFERS from tick 50, `force[0]`"),
        "{t}"
    );
    assert!(
        t.contains(&format!("diff recording: {}", diff.display())),
        "{t}"
    );
    for (tick, nonzero) in state_differences(&diff) {
        assert_eq!(nonzero, tick > 50, "tick {tick}");
    }
    // An output that exists is not replaced.
    let again = rig(&[
        "compare",
        golden.to_str().unwrap(),
        other.to_str().unwrap(),
        "--output",
        diff.to_str().unwrap(),
    ]);
    assert_eq!(again.status.code(), Some(2), "{}", text(&again));
}

/// A recording that is not a lockstep run's (here: said to be realtime) is replayed through the
/// controller on its recorded states: its commands and diagnostics are compared, not its states.
#[test]
fn a_realtime_recording_is_replayed_through_the_controller() {
    let dir = tempfile::tempdir().unwrap();
    let golden = workspace().join("tests/golden/rfpt-startup-50-disturbed.mcap");
    let copy = dir.path().join("realtime.mcap");
    copy_with(&golden, &copy, -2100.0, Some("realtime"));
    let junit = dir.path().join("report.xml");
    let out = rig(&[
        "regress",
        copy.to_str().unwrap(),
        "--in-process",
        "--junit",
        junit.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let report = std::fs::read_to_string(&junit).unwrap();
    assert!(
        report.contains("replayed: controller in-process"),
        "{report}"
    );
    assert!(
        report.contains("/controller/command: DIFFERS from tick 50, `force[0]`"),
        "{report}"
    );
    assert!(!report.contains("/plant/state"), "{report}");
    validate_junit(&junit, 1, 1, 0);
}
