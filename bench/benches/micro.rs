//! Microbenchmarks of the rig's pure parts: each law, the plant step, the JSON encoding of each
//! channel, decoding, and the recorder's writer per tick. `cargo bench -p hilrig-bench`.

use std::hint::black_box;
use std::io::Cursor;
use std::path::Path;

use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2};
use controller::Controller;
use criterion::{Criterion, criterion_group, criterion_main};
use plant::Machine;
use recording::channels::{CHANNELS, Context, Input, Sample, Source};
use recording::records::{CommandRecord, DiagnosticsRecord, StateRecord};
use recording::{Recording, RecordingWriter};
use scenario::{LawName, Scenario};
use sweep::closed_loop::{self, Trace};

fn scenario(law: LawName) -> Scenario {
    let mut s = Scenario::from_toml(bench::SCENARIO, "rfpt-disturbed.toml").unwrap();
    s.controller.law = law;
    s.duration = 1.0;
    s
}

/// A second of the closed loop: realistic states, commands and diagnostics.
fn trace(law: LawName) -> Trace {
    let mut t = Trace::default();
    closed_loop::run(&scenario(law), &mut t);
    t
}

fn laws(c: &mut Criterion) {
    let mut g = c.benchmark_group("law step");
    for law in LawName::ALL {
        let states = trace(law).states;
        let s = scenario(law);
        let mut controller = Controller::new(&s);
        let mut k = 0;
        g.bench_function(law.as_str(), |b| {
            b.iter(|| {
                let state = &states[k % states.len()];
                k += 1;
                black_box(controller.step(black_box(state)))
            })
        });
    }
    g.finish();
}

fn plant_step(c: &mut Criterion) {
    let t = trace(LawName::Rfpt);
    let mut machine = Machine::new(&scenario(LawName::Rfpt));
    black_box(machine.initial_state());
    let mut k = 0;
    c.bench_function("plant cycle (drives, mechanics, sensors)", |b| {
        b.iter(|| {
            let command = &t.commands[k % t.commands.len()];
            k += 1;
            black_box(machine.cycle(Some(black_box(command)), None))
        })
    });
}

fn samples(t: &Trace) -> Vec<Sample> {
    (0..t.states.len())
        .flat_map(|k| {
            [
                Sample::State(t.states[k]),
                Sample::Command(t.commands[k]),
                Sample::Diagnostics(t.diagnostics[k]),
            ]
        })
        .collect()
}

fn encode(c: &mut Criterion) {
    let t = trace(LawName::Rfpt);
    let all = samples(&t);
    let cx = Context {
        period: 1e-3,
        viewer_every: 20,
        origin_ns: Some(0),
        format: recording::channels::Format::Json,
    };
    let mut g = c.benchmark_group("encode JSON");
    for channel in CHANNELS.iter() {
        let Source::Topic(topic) = channel.source else {
            continue;
        };
        let mine: Vec<&Sample> = all.iter().filter(|s| s.topic() == topic).collect();
        let mut buf = Vec::with_capacity(2048);
        let mut k = 0;
        g.bench_function(channel.name, |b| {
            b.iter(|| {
                let s = mine[k % mine.len()];
                k += 1;
                black_box((channel.encode)(Input::Sample(black_box(s)), &cx, &mut buf).unwrap())
            })
        });
    }
    g.finish();
}

fn encoded(channel: &str, t: &Trace) -> Vec<Vec<u8>> {
    let c = recording::channels::channel(channel).unwrap();
    let cx = Context {
        period: 1e-3,
        viewer_every: 20,
        origin_ns: Some(0),
        format: recording::channels::Format::Json,
    };
    samples(t)
        .iter()
        .filter_map(|s| {
            let mut buf = Vec::new();
            (c.encode)(Input::Sample(s), &cx, &mut buf)
                .unwrap()
                .then_some(buf)
        })
        .collect()
}

fn decode(c: &mut Criterion) {
    let t = trace(LawName::Rfpt);
    let mut g = c.benchmark_group("decode JSON");
    let states = encoded(recording::channels::STATE, &t);
    let commands = encoded(recording::channels::COMMAND, &t);
    let diagnostics = encoded(recording::channels::DIAGNOSTICS, &t);
    let mut k = 0;
    g.bench_function(recording::channels::STATE, |b| {
        b.iter(|| {
            k += 1;
            black_box(serde_json::from_slice::<StateRecord>(&states[k % states.len()]).unwrap())
        })
    });
    g.bench_function(recording::channels::COMMAND, |b| {
        b.iter(|| {
            k += 1;
            black_box(
                serde_json::from_slice::<CommandRecord>(&commands[k % commands.len()]).unwrap(),
            )
        })
    });
    g.bench_function(recording::channels::DIAGNOSTICS, |b| {
        b.iter(|| {
            k += 1;
            black_box(
                serde_json::from_slice::<DiagnosticsRecord>(&diagnostics[k % diagnostics.len()])
                    .unwrap(),
            )
        })
    });
    g.finish();
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/golden/rfpt-disturbed.mcap");
    let mut g = c.benchmark_group("read a recording (1001 ticks)");
    g.sample_size(20);
    g.bench_function("open_only state, command, diagnostics", |b| {
        b.iter(|| {
            black_box(
                Recording::open_only(
                    &golden,
                    &[
                        recording::channels::STATE,
                        recording::channels::COMMAND,
                        recording::channels::DIAGNOSTICS,
                    ],
                )
                .unwrap(),
            )
        })
    });
    g.bench_function("open_only + decode states", |b| {
        b.iter(|| {
            let r = Recording::open_only(&golden, &[recording::channels::STATE]).unwrap();
            black_box(r.states().unwrap())
        })
    });
    g.finish();
}

fn write(c: &mut Criterion) {
    let t = trace(LawName::Rfpt);
    let s = scenario(LawName::Rfpt);
    let mut g = c.benchmark_group("recorder writer");
    g.sample_size(20);
    g.bench_function("1001 ticks: every channel, zstd, into memory", |b| {
        b.iter(|| {
            let mut w = RecordingWriter::new(
                Cursor::new(Vec::with_capacity(1 << 20)),
                Path::new("bench.mcap"),
                &s,
                &Default::default(),
            )
            .unwrap();
            for k in 0..t.states.len() {
                w.write_sample(&Sample::State(t.states[k])).unwrap();
                w.write_sample(&Sample::Command(t.commands[k])).unwrap();
                w.write_sample(&Sample::Diagnostics(t.diagnostics[k]))
                    .unwrap();
            }
            black_box(w.finish().unwrap())
        })
    });
    g.finish();
}

// Keep the wire types named here, so a change of them shows in this file.
const _: fn(PlantStateV2, CommandV3, DiagnosticsV2) = |_, _, _| {};

criterion_group!(benches, laws, plant_step, encode, decode, write);
criterion_main!(benches);
