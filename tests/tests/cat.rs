//! `rig cat`: a recording's messages as JSON lines, in log-time order, for either format; a
//! pipe closed early is no error.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use recording::Recording;
use recording::channels::{self, Format};
use recording::writer::RecordingWriter;
use rig_tests::{bin, rig, rig_ok, workspace};
use serde_json::Value;

fn lines(out: &[u8]) -> Vec<Value> {
    String::from_utf8(out.to_vec())
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

/// The golden's state and event channels written again as format 3 (the states as bus bytes).
fn format_3_copy(golden: &Recording, path: &std::path::Path) {
    let scenario = golden.scenario().unwrap();
    let mut w = RecordingWriter::in_format(
        std::io::BufWriter::new(std::fs::File::create_new(path).unwrap()),
        path,
        &scenario,
        &Default::default(),
        Format::Raw,
    )
    .unwrap();
    for s in golden.states().unwrap() {
        w.write_sample(&channels::Sample::State(s.to_wire()))
            .unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn cat_prints_every_message_as_a_json_line_in_log_time_order() {
    let golden = workspace().join("tests/golden/pd-disturbed.mcap");
    let recording = Recording::open(&golden).unwrap();
    let all = lines(&rig_ok(&["cat", golden.to_str().unwrap()]).stdout);
    let total: u64 = recording.declared.values().sum();
    assert_eq!(all.len() as u64, total);
    let times: Vec<u64> = all
        .iter()
        .map(|l| l["log_time"].as_u64().unwrap())
        .collect();
    assert!(times.is_sorted(), "log times out of order");
    for (topic, n) in &recording.declared {
        let of: Vec<&Value> = all.iter().filter(|l| l["topic"] == *topic).collect();
        assert_eq!(of.len() as u64, *n, "{topic}");
        for (line, m) in of.iter().zip(recording.messages(topic)) {
            let record: Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(line["message"], record, "{topic}");
            assert_eq!(line["log_time"], m.log_time, "{topic}");
        }
    }

    let chosen = lines(
        &rig_ok(&[
            "cat",
            golden.to_str().unwrap(),
            "--topic",
            channels::EVENTS,
            "--topic",
            channels::COMMAND,
        ])
        .stdout,
    );
    assert_eq!(
        chosen.len(),
        recording.messages(channels::EVENTS).len() + recording.messages(channels::COMMAND).len()
    );
    assert!(
        chosen
            .iter()
            .all(|l| l["topic"] == channels::EVENTS || l["topic"] == channels::COMMAND)
    );

    let unknown = rig(&["cat", golden.to_str().unwrap(), "--topic", "/nope"]);
    assert_eq!(unknown.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&unknown.stderr).contains("/nope"));
}

/// Format 3's raw states come out as the records the reader makes: names, not bytes.
#[test]
fn cat_prints_the_records_of_format_3_samples() {
    let dir = tempfile::tempdir().unwrap();
    let golden = Recording::open(&workspace().join("tests/golden/pd-disturbed.mcap")).unwrap();
    let raw = dir.path().join("raw.mcap");
    format_3_copy(&golden, &raw);
    let states = lines(&rig_ok(&["cat", raw.to_str().unwrap(), "--topic", channels::STATE]).stdout);
    assert_eq!(states.len(), golden.messages(channels::STATE).len());
    for (line, m) in states.iter().zip(golden.messages(channels::STATE)) {
        assert_eq!(
            line["message"],
            serde_json::from_slice::<Value>(&m.data).unwrap()
        );
    }
    assert!(states[0]["message"]["drive_state"][0].is_string());
}

/// `rig cat f | head -1`: the reader closes the pipe after a line, and `rig cat` ends with 0.
#[test]
fn a_pipe_closed_early_ends_cat_with_success() {
    let golden = workspace().join("tests/golden/pd-disturbed.mcap");
    let mut child = Command::new(bin("rig"))
        .args(["cat", golden.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    // The reader is dropped here: the pipe closes with most of the lines unread (more than a
    // pipe's buffer holds).
    assert!(first.starts_with("{\"topic\":"), "{first}");
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
