//! The checked reader on real recordings (the goldens) and on crafted files: every flipped bit
//! in a message chunk is refused as damage, crafted lengths allocate nothing, and a recording
//! streams a channel at a time with the same messages as a whole read.
//!
//! The crafted files come from the prototype behind `notes/mcap-0.26-findings.md` (`exp craft`);
//! each has valid CRCs wherever a CRC applies, and each made the mcap crate's own readers
//! allocate terabytes or panic.

use std::path::{Path, PathBuf};

use recording::{ChannelMessages, Recording, channels};

fn golden(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../tests/golden/{name}.mcap"))
}

fn crafted(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/crafted/{name}.mcap"))
}

#[test]
fn crafted_files_are_refused_without_allocating_their_claims() {
    let cases = [
        (
            "huge-inner-record",
            "too-large",
            "exceeds the reader's limit",
        ),
        ("huge-string", "corrupt", "claims 4294967280 bytes"),
        ("short-attachment", "corrupt", "too short"),
        (
            "uncompressed-overrun",
            "corrupt",
            "runs past the chunk's end",
        ),
    ];
    for (name, kind, needle) in cases {
        let path = crafted(name);
        let e = Recording::open(&path).unwrap_err();
        let msg = e.to_string();
        match e.kind() {
            Some(k) => assert_eq!(k, kind, "{name}: {msg}"),
            None => panic!("{name}: not a stream error: {e}"),
        }
        assert!(msg.contains(needle) && msg.contains(name), "{name}: {msg}");
    }
}

/// Top-level records of an MCAP file: `(opcode, start, end)` byte ranges, opcode and length
/// prefix included.
fn records(bytes: &[u8]) -> Vec<(u8, usize, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((bytes[at], at, at + 9 + len));
        at += 9 + len;
    }
    out
}

/// A seeded splitmix64, so a failure names a reproducible flip.
struct Rng(u64);
impl Rng {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) % n as u64) as usize
    }
}

/// What came of a number of single-bit flips.
#[derive(Debug, Default)]
struct Flips {
    tried: usize,
    refused: usize,
    accepted_identical: usize,
    accepted_changed: Vec<(usize, u8)>,
}

fn flip_at(original: &[u8], want: &Recording, positions: &[usize], rng: &mut Rng) -> Flips {
    let mut flips = Flips::default();
    let mut bytes = original.to_vec();
    for &pos in positions {
        let bit = rng.below(8) as u8;
        bytes[pos] ^= 1 << bit;
        flips.tried += 1;
        match Recording::from_bytes(&bytes, Path::new("flipped.mcap")) {
            Err(_) => flips.refused += 1,
            Ok(got) => {
                if got.channels == want.channels
                    && got.config == want.config
                    && got.metadata == want.metadata
                {
                    flips.accepted_identical += 1;
                } else {
                    flips.accepted_changed.push((pos, bit));
                }
            }
        }
        bytes[pos] ^= 1 << bit;
    }
    flips
}

/// A flipped bit anywhere in a message chunk of a golden is refused by the library: each
/// chunk's CRC is checked before any of its records is used. Flips anywhere else in the file
/// (attachment, metadata, indexes, summary) are refused too, or change nothing.
#[test]
fn flipped_bits_in_a_golden_are_refused_as_damage() {
    // A golden in format 3 and one in format 2 (tests/golden-format-2).
    let format_2 = golden("pd-disturbed")
        .parent()
        .unwrap()
        .join("../golden-format-2/pd-disturbed.mcap");
    for path in [golden("pd-disturbed"), format_2] {
        flipped_bits_are_refused(&path);
    }
}

fn flipped_bits_are_refused(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    let want = Recording::from_bytes(&bytes, path).unwrap();
    let chunks: Vec<(usize, usize)> = records(&bytes)
        .into_iter()
        .filter(|r| r.0 == 0x06)
        .map(|r| (r.1, r.2))
        .collect();
    assert!(chunks.len() >= 2, "{chunks:?}");
    let chunk_bytes: usize = chunks.iter().map(|(a, b)| b - a).sum();
    let mut rng = Rng(20260613);
    let in_chunks: Vec<usize> = (0..2000)
        .map(|_| {
            let mut k = rng.below(chunk_bytes);
            let (a, b) = chunks
                .iter()
                .find(|(a, b)| {
                    let fits = k < b - a;
                    if !fits {
                        k -= b - a;
                    }
                    fits
                })
                .unwrap();
            assert!(a + k < *b);
            a + k
        })
        .collect();
    let flips = flip_at(&bytes, &want, &in_chunks, &mut rng);
    eprintln!(
        "message chunks ({} chunks, {chunk_bytes} bytes): {flips:?}",
        chunks.len()
    );
    assert_eq!(flips.refused, flips.tried, "{flips:?}");

    let anywhere: Vec<usize> = (0..500).map(|_| rng.below(bytes.len())).collect();
    let flips = flip_at(&bytes, &want, &anywhere, &mut rng);
    eprintln!("anywhere in the file ({} bytes): {flips:?}", bytes.len());
    assert!(flips.accepted_changed.is_empty(), "{flips:?}");
}

/// Every golden reads through the checked reader, and streams a channel at a time with the
/// same messages.
#[test]
fn goldens_read_whole_and_stream_the_same() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/golden");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "mcap") {
            continue;
        }
        let whole = Recording::open(&path).unwrap();
        for c in [channels::STATE, channels::EVENTS] {
            let streamed: Vec<_> = ChannelMessages::open(&path, c)
                .unwrap()
                .collect::<Result<_, _>>()
                .unwrap();
            assert_eq!(streamed, whole.messages(c), "{} {c}", path.display());
        }
        n += 1;
    }
    assert!(n >= 10);
}
