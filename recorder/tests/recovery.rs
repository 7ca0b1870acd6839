//! Recovery of recordings whose writer stopped early, and the recorder on a full disk.
//!
//! * A golden cut at seeded offsets: every recovered file reads through the checked reader,
//!   holds no chunk without messages, and its messages are an exact prefix of the golden's on
//!   every channel.
//! * The recorder's own loop and writer on a disk that fills up (an injected `Write + Seek`
//!   that fails with `StorageFull`, as a full disk does): the recording stops with an error in
//!   plain words, and the bytes that reached the disk recover to a prefix of what was recorded.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::io::{self, BufWriter, Cursor, Seek, SeekFrom, Write};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2, status};
use recorder::RecorderError;
use recorder::assemble::Assembler;
use recorder::process::{self, Options};
use recording::channels::{self, Sample};
use recording::recover;
use recording::stream::{self, Item, ReadOptions};
use recording::{Recording, RecordingError, RecordingWriter};
use runtime::SimulatedClock;
use scenario::Scenario;

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../tests/golden/{name}.mcap"))
}

type Messages = BTreeMap<String, Vec<(u32, u64, Vec<u8>)>>;

/// Every message per topic, and the read's summary, of a file the checked reader accepts.
fn messages(path: &Path) -> (Messages, stream::ReadSummary) {
    let mut m = Messages::new();
    let s = stream::read_stream(path, &ReadOptions::default(), |item| {
        if let Item::Message {
            topic,
            sequence,
            log_time,
            data,
            ..
        } = item
        {
            m.entry(topic.to_string())
                .or_default()
                .push((sequence, log_time, data.to_vec()));
        }
        ControlFlow::Continue(())
    })
    .unwrap_or_else(|e| panic!("{e}"));
    (m, s)
}

/// The offset of the last chunk record (opcode 0x06) of an MCAP file: a cut there leaves every
/// chunk before it whole.
fn last_chunk(bytes: &[u8]) -> usize {
    let (mut at, mut last) = (8, 0);
    while at + 9 <= bytes.len() - 8 {
        if bytes[at] == 0x06 {
            last = at;
        }
        at += 9 + u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
    }
    last
}

#[test]
fn every_cut_of_a_golden_recovers_to_an_exact_prefix() {
    // A golden in format 3 (a chunk per second) and one in format 2 (of smaller chunks).
    let format_2 = golden("slotine-li-undisturbed")
        .parent()
        .unwrap()
        .join("../golden-format-2/slotine-li-undisturbed.mcap");
    for path in [golden("slotine-li-undisturbed"), format_2] {
        cuts_recover_to_an_exact_prefix(&path);
    }
}

fn cuts_recover_to_an_exact_prefix(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    let (want, _) = messages(path);
    let dir = tempfile::tempdir().unwrap();
    let mut saved = Vec::new();
    for i in 0..13u64 {
        // Seeded offsets over the whole file, the start of its last chunk, the complete file.
        let cut = match i {
            11 => bytes.len(),
            12 => last_chunk(&bytes),
            _ => (i.wrapping_mul(0x9E37_79B9_7F4A_7C15) % bytes.len() as u64) as usize,
        };
        let damaged = dir.path().join(format!("cut-{i}.mcap"));
        let fixed = dir.path().join(format!("cut-{i}.fixed.mcap"));
        std::fs::write(&damaged, &bytes[..cut]).unwrap();
        let report = match recover::recover(&damaged, &fixed) {
            Ok(r) => r,
            Err(RecordingError::Nothing { .. }) => {
                assert!(!fixed.exists());
                continue;
            }
            Err(e) => panic!("cut at {cut}: {e}"),
        };
        let (got, summary) = messages(&fixed);
        assert_eq!(summary.chunks_without_messages, 0, "cut at {cut}");
        for (topic, msgs) in &got {
            let w = &want[topic];
            assert!(
                msgs.len() <= w.len() && msgs[..] == w[..msgs.len()],
                "cut at {cut}: {topic} is not a prefix"
            );
        }
        assert_eq!(
            report.total_messages(),
            summary.messages.values().sum::<u64>()
        );
        if cut == bytes.len() {
            assert!(report.stopped_by.is_none(), "{:?}", report.stopped_by);
            assert_eq!(got, want);
        }
        let ticks = report.complete_ticks(&channels::cyclic().collect::<Vec<_>>());
        saved.push((cut, ticks));
        // A recovered file is a recording the rig's tools read.
        if report.messages.contains_key(channels::STATE) {
            Recording::open(&fixed).unwrap();
        }
    }
    eprintln!("{}: (cut, complete ticks saved): {saved:?}", path.display());
    assert!(saved.iter().any(|(_, t)| *t > 0 && *t < 1001));
    // The output is never overwritten.
    let damaged = dir.path().join("cut-11.mcap");
    let e = recover::recover(&damaged, &dir.path().join("cut-11.fixed.mcap")).unwrap_err();
    assert!(matches!(e, RecordingError::CreateRecovered { .. }), "{e}");
}

/// A disk of `capacity` bytes: writes beyond it fail with `StorageFull` after filling it, as
/// `write(2)` does with ENOSPC.
#[derive(Clone)]
struct Disk {
    data: Rc<RefCell<Cursor<Vec<u8>>>>,
    capacity: u64,
}

impl Write for Disk {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let mut c = self.data.borrow_mut();
        let end = c.get_ref().len() as u64;
        let pos = c.position();
        // Overwriting what is there never needs space; growing the file does.
        let room = self.capacity.saturating_sub(pos.max(end)) + end.saturating_sub(pos);
        if room == 0 {
            return Err(io::Error::new(
                io::ErrorKind::StorageFull,
                "No space left on device",
            ));
        }
        let n = buf.len().min(room as usize);
        c.write(&buf[..n])
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Seek for Disk {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        self.data.borrow_mut().seek(to)
    }
}

/// The samples of a lockstep run of `ticks` ticks in the order a recorder gets them (state k,
/// then its command and diagnostics), with values that compress like real ones.
struct Lockstep {
    ticks: u64,
    next: u64,
}

impl recorder::sources::SampleSource for Lockstep {
    fn take(&mut self) -> Result<Option<Sample>, bus::BusError> {
        let (k, part) = (self.next / 3, self.next % 3);
        if k > self.ticks {
            return Ok(None);
        }
        self.next += 1;
        let x = k as f64 * 1e-3;
        let wave = |f: f64| (x * f).sin() * (1.0 + x);
        Ok(Some(match part {
            0 => Sample::State(PlantStateV2 {
                tick: k,
                q: [wave(1.0), 1.0 + 0.2 * wave(2.0)],
                qd: [wave(3.0), wave(5.0)],
                qdd: [wave(7.0), wave(11.0)],
                force: [100.0 * wave(13.0), 30.0 * wave(17.0)],
                disturbance: [100.0 * (2.0 * x).sin(), 30.0 * (3.0 * x).cos()],
                applied_command: k.checked_sub(1).unwrap_or(bus::wire::NO_COMMAND),
                status: if k == self.ticks { status::FINAL } else { 0 },
                ..PlantStateV2::ZERO
            }),
            1 => Sample::Command(CommandV3::at(k, [100.0 * wave(19.0), 30.0 * wave(23.0)])),
            _ => Sample::Diagnostics(DiagnosticsV2 {
                tick: k,
                law: 1,
                q_nominal: [wave(29.0), wave(31.0)],
                qdd_desired: [wave(43.0), wave(47.0)],
                error: [1e-3 * wave(37.0), 1e-4 * wave(41.0)],
                ..DiagnosticsV2::ZERO
            }),
        }))
    }

    fn publishers(&self) -> usize {
        1
    }
}

#[test]
fn a_full_disk_stops_the_recording_in_plain_words_and_leaves_a_recoverable_file() {
    let mut scenario = Scenario::default();
    scenario.controller.law = scenario::LawName::Pd;
    scenario.duration = 5.0;
    let ticks = scenario.ticks();
    let disk = Disk {
        data: Rc::new(RefCell::new(Cursor::new(Vec::new()))),
        capacity: 700_000,
    };
    let path = Path::new("/mnt/small/run.mcap");
    let mut writer = RecordingWriter::new(
        BufWriter::new(disk.clone()),
        path,
        &scenario,
        &BTreeMap::new(),
    )
    .unwrap();
    let mut sources: Vec<Box<dyn recorder::sources::SampleSource>> =
        vec![Box::new(Lockstep { ticks, next: 0 })];
    let mut assembler = Assembler::new();
    let e = process::run(
        &mut sources,
        &mut assembler,
        &mut writer,
        &mut runtime::Alone,
        &mut SimulatedClock::default(),
        Options::default(),
        &|| false,
        &mut |_| {},
    )
    .unwrap_err();
    let msg = e.to_string();
    eprintln!("{msg}");
    assert!(
        matches!(e, RecorderError::Recording(RecordingError::Full { .. })),
        "{msg}"
    );
    assert!(
        msg.starts_with(
            "/mnt/small/run.mcap: no space left on the device: recording stopped at tick "
        ),
        "{msg}"
    );
    assert!(
        msg.contains("rig recover /mnt/small/run.mcap -o FIXED.mcap"),
        "{msg}"
    );
    // Every later write is refused, and so is finishing the file.
    assert!(writer.write_event(0, "stop", "x").is_err());
    assert!(writer.finish().is_err());

    let on_disk = disk.data.borrow().get_ref().clone();
    assert_eq!(on_disk.len(), 700_000);
    let dir = tempfile::tempdir().unwrap();
    let damaged = dir.path().join("full.mcap");
    std::fs::write(&damaged, &on_disk).unwrap();
    assert!(Recording::open(&damaged).is_err());
    let fixed = dir.path().join("fixed.mcap");
    let report = recover::recover(&damaged, &fixed).unwrap();
    let saved = report.complete_ticks(&channels::cyclic().collect::<Vec<_>>());
    let last_state = assembler.last_state().unwrap().tick;
    eprintln!(
        "disk full at tick {last_state}: {saved} complete ticks recovered, {} chunks; {:?}",
        report.chunks, report.stopped_by
    );
    let rec = Recording::open(&fixed).unwrap();
    let states = rec.states().unwrap();
    rec.check_contiguous(channels::STATE, states.iter().map(|s| s.tick))
        .unwrap();
    assert!(saved > 0, "nothing recovered");
    // The open chunk is what a full disk costs: at most one second of logical time (nothing
    // when the disk fills up just as a chunk was completed). Ticks 0..=last_state were sent.
    assert!(
        last_state + 1 - saved <= 1000,
        "recorded up to tick {last_state}, recovered {saved} complete ticks"
    );
    assert_eq!(rec.scenario().unwrap(), scenario);
}
