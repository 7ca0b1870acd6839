//! `rig migrate` in this process: every golden migrates to format 3 and is proved the same,
//! the migrated file's raw samples are the golden's, and what is no format-2 recording, or an
//! output that exists, is refused as bad input.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2, from_bytes};
use recording::channels::{self, CHANNELS, Format};
use recording::compare::{self, Tolerance};
use recording::records::DiagnosticsJson;
use recording::stream::{Item, ReadOptions, Reader, Visitor};
use recording::{CommandRecord, Recording, RecordingWriter, StateRecord};
use replay::ReplayError;
use replay::migrate::{Request, migrate};

/// The format-2 goldens the shipped (format-3) goldens were migrated from.
fn goldens() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/golden-format-2");
    let mut all: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    all.sort();
    all
}

/// Every message of `path` as stored (a raw sample's bytes as they are), per topic.
fn stored(path: &Path) -> BTreeMap<String, Vec<Vec<u8>>> {
    struct Keep(BTreeMap<String, Vec<Vec<u8>>>);
    impl Visitor for Keep {
        fn item(&mut self, item: Item<'_>) -> ControlFlow<()> {
            if let Item::Message { topic, data, .. } = item {
                self.0
                    .entry(topic.to_string())
                    .or_default()
                    .push(data.to_vec());
            }
            ControlFlow::Continue(())
        }
    }
    let mut keep = Keep(BTreeMap::new());
    Reader::open(path, &ReadOptions::default())
        .unwrap()
        .read_until(&mut keep)
        .unwrap();
    keep.0
}

fn request(old: &Path, output: &Path) -> Request {
    Request {
        old: old.to_path_buf(),
        output: output.to_path_buf(),
        force: false,
    }
}

#[test]
fn every_golden_migrates_to_format_3_and_is_the_same_recording() {
    let dir = tempfile::tempdir().unwrap();
    let goldens = goldens();
    assert!(goldens.len() >= 10, "{goldens:?}");
    for golden in &goldens {
        let new = dir.path().join(golden.file_name().unwrap());
        let migration = migrate(&request(golden, &new)).unwrap_or_else(|e| panic!("{e:#}"));
        assert!(migration.replays_pass, "{}", golden.display());
        let (a, b) = (
            Recording::open(golden).unwrap(),
            Recording::open(&new).unwrap(),
        );
        assert_eq!(
            a.metadata["format"],
            recording::FORMAT,
            "{}",
            golden.display()
        );
        let mut expected = a.metadata.clone();
        expected.insert("format".into(), recording::FORMAT_RAW.into());
        assert_eq!(b.metadata, expected);
        assert_eq!(b.config, a.config);
        assert_eq!(b.declared, a.declared);
        let names: Vec<String> = a.declared.keys().cloned().collect();
        for r in compare::compare_recordings(&a, &b, &names, Tolerance::EXACT).unwrap() {
            assert!(
                r.is_identical(),
                "{}: {}",
                golden.display(),
                r.summary("A", "B")
            );
        }
        // The replay `rig replay --in-process` makes of the new file is the recorded one.
        let replayed = replay::replay(&replay::Request {
            recording: new.clone(),
            in_process: true,
            ..replay::Request::default()
        });
        assert!(replayed.unwrap(), "{}", new.display());
        assert_eq!(
            migration.sizes,
            (
                std::fs::metadata(golden).unwrap().len(),
                std::fs::metadata(&new).unwrap().len()
            )
        );
        // The shipped golden of the same name is the same run (`rig compare`'s channels).
        let shipped = golden
            .parent()
            .unwrap()
            .join("../golden")
            .join(golden.file_name().unwrap());
        let shipped = Recording::open(&shipped).unwrap();
        assert_eq!(shipped.metadata["format"], recording::FORMAT_RAW);
        let names = compare::default_channels(&shipped, &b);
        for r in compare::compare_recordings(&shipped, &b, &names, Tolerance::EXACT).unwrap() {
            assert!(
                r.is_identical(),
                "{}: the shipped golden differs: {}",
                golden.display(),
                r.summary("shipped", "migrated")
            );
        }
    }
}

/// The migrated file holds the wire samples themselves, which are the golden's records, with
/// the clock fields restored from `/rig/timing` (offsets from the first state's publication).
#[test]
fn the_migrated_samples_are_the_goldens_records_as_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let golden = &goldens()[0];
    let new = dir.path().join("new.mcap");
    migrate(&request(golden, &new)).unwrap();
    let old = Recording::open(golden).unwrap();
    let period = old.scenario().unwrap().period;
    let raw = stored(&new);
    let states: Vec<PlantStateV2> = raw[channels::STATE]
        .iter()
        .map(|b| from_bytes(b).expect("a PlantStateV2"))
        .collect();
    let records: Vec<StateRecord> = states
        .iter()
        .map(|s| StateRecord::from_wire(s, period).unwrap())
        .collect();
    assert_eq!(records, old.states().unwrap());
    let commands: Vec<CommandV3> = raw[channels::COMMAND]
        .iter()
        .map(|b| from_bytes(b).expect("a CommandV3"))
        .collect();
    let records: Vec<CommandRecord> = commands
        .iter()
        .map(|c| CommandRecord::from_wire(c, period).unwrap())
        .collect();
    assert_eq!(records, old.commands().unwrap());
    for (d, recorded) in raw[channels::DIAGNOSTICS]
        .iter()
        .zip(old.messages(channels::DIAGNOSTICS))
    {
        let d: DiagnosticsV2 = from_bytes(d).expect("a DiagnosticsV2");
        let json = serde_json::to_vec(&DiagnosticsJson::new(&d, period).unwrap()).unwrap();
        assert_eq!(json, recorded.data);
    }
    // The clocks: the restored readings differ as the offsets of /rig/timing do.
    let timing = old.timing().unwrap();
    let (t0, s0) = (&timing[0], states[0].published_ns);
    let diff = |a: u64, b: u64| a as i64 - b as i64;
    for (t, (s, c)) in timing.iter().zip(states.iter().zip(&commands)) {
        assert_eq!((t.tick, c.tick), (s.tick, s.tick));
        assert_eq!(
            diff(s.published_ns, s0),
            t.state_published_ns - t0.state_published_ns
        );
        assert_eq!(diff(s.published_ns, s.scheduled_ns), t.period_error_ns);
        assert_eq!(c.state_published_ns, s.published_ns);
        assert_eq!(c.state_scheduled_ns, s.scheduled_ns);
        assert_eq!(
            diff(c.published_ns, s0),
            t.command_published_ns - t0.state_published_ns
        );
        assert_eq!(diff(c.published_ns, c.state_received_ns), t.controller_ns);
    }
}

fn is_bad_input(e: &ReplayError) -> bool {
    e.is_bad_input()
}

#[test]
fn a_format_3_file_an_existing_output_and_a_non_recording_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let golden = &goldens()[0];
    let new = dir.path().join("new.mcap");
    migrate(&request(golden, &new)).unwrap();

    let again = migrate(&request(&new, &dir.path().join("again.mcap"))).unwrap_err();
    assert!(is_bad_input(&again), "{again:#}");
    assert!(format!("{again}").contains("nothing to migrate"), "{again}");
    assert!(!dir.path().join("again.mcap").exists());

    std::fs::write(dir.path().join("taken.mcap"), "mine").unwrap();
    let taken = migrate(&request(golden, &dir.path().join("taken.mcap"))).unwrap_err();
    assert!(is_bad_input(&taken), "{taken:#}");
    assert!(format!("{taken}").contains("--force"), "{taken}");
    assert_eq!(
        std::fs::read(dir.path().join("taken.mcap")).unwrap(),
        b"mine"
    );
    let forced = Request {
        force: true,
        ..request(golden, &dir.path().join("taken.mcap"))
    };
    migrate(&forced).unwrap();
    assert_eq!(
        Recording::open(&dir.path().join("taken.mcap"))
            .unwrap()
            .metadata["format"],
        recording::FORMAT_RAW
    );

    let text = dir.path().join("text.mcap");
    std::fs::write(&text, "not a recording").unwrap();
    let e = migrate(&request(&text, &dir.path().join("out.mcap"))).unwrap_err();
    assert!(is_bad_input(&e), "{e:#}");
    assert!(format!("{e}").contains("not an MCAP file"), "{e}");
    assert!(!dir.path().join("out.mcap").exists());
}

/// A format-2 file whose diagnostics hold a field the law does not declare cannot come back
/// from the wire samples: the proof finds it, names the channel, and the output is removed.
#[test]
fn a_migration_that_would_change_a_channel_leaves_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let golden = Recording::open(&goldens()[0]).unwrap();
    let odd = dir.path().join("odd.mcap");
    let mut writer = RecordingWriter::copying(
        BufWriter::new(File::create_new(&odd).unwrap()),
        &odd,
        &golden.scenario().unwrap(),
        golden.config.clone(),
        golden.metadata.clone(),
        Format::Json,
    )
    .unwrap();
    for (c, channel) in CHANNELS.iter().enumerate() {
        for (i, m) in golden.messages(channel.name).iter().enumerate() {
            let mut data = m.data.clone();
            if channel.name == channels::DIAGNOSTICS && i == 7 {
                data.pop();
                data.extend_from_slice(b",\"extra\":1}");
            }
            writer.copy(c, m.log_time, &data).unwrap();
        }
    }
    writer.finish().unwrap();
    let new = dir.path().join("new.mcap");
    let e = migrate(&request(&odd, &new)).unwrap_err();
    assert!(matches!(e, ReplayError::Migration { .. }), "{e:#}");
    assert!(!is_bad_input(&e));
    assert!(format!("{e}").contains(channels::DIAGNOSTICS), "{e}");
    assert!(!new.exists());
}
