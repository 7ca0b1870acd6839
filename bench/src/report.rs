//! What `rig bench` found: the JSON it writes and the tables it prints, with the issue's
//! targets beside the measurements.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;

use crate::across::Across;
use crate::external::ExternalRow;
use crate::loops::LoopAllocations;
use crate::machine::Machine;
use crate::realtime::Realtime;
use crate::roundtrip::{RoundTrip, Transport, Wait};
use crate::throughput::Throughput;

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub machine: Machine,
    pub quick: bool,
    pub scenario: String,
    pub round_trips: Vec<RoundTrip>,
    pub throughput: Vec<Throughput>,
    /// One realtime run per wait strategy.
    pub realtime: Vec<Realtime>,
    pub allocations: Vec<LoopAllocations>,
    /// Your own controllers through libhilrig beside the built-in one (the first row).
    pub external: Vec<ExternalRow>,
    /// Lockstep and realtime with the controller on another host (`--across`), or why not.
    pub across: Option<Across>,
    /// Peak RSS per process of the full lockstep run with recording [kB].
    pub peak_rss_kb: BTreeMap<&'static str, u64>,
    pub recording_bytes: u64,
    pub recording_simulated_s: f64,
    pub recording_bytes_per_simulated_s: f64,
    /// The same run's recording in format 3 (the samples as on the bus).
    pub recording_bytes_raw: u64,
    pub recording_bytes_raw_per_simulated_s: f64,
    /// How long the bench took [s].
    pub seconds: f64,
    pub load_at_end: [f64; 3],
}

/// The targets as a Markdown table.
fn targets_table(targets: &[Target]) -> String {
    let mut s = String::from("| what | target | measured | met |\n|---|---|---|---|\n");
    for t in targets {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            t.what,
            t.target,
            t.measured,
            if t.met { "yes" } else { "**no**" }
        );
    }
    s
}

fn realtime_what(wait: &str, what: &str) -> String {
    format!("realtime `{wait}`: {what}")
}

/// One of the issue's targets and what was measured.
#[derive(Debug, Clone, Serialize)]
pub struct Target {
    pub what: String,
    pub target: &'static str,
    pub measured: String,
    pub met: bool,
}

impl Report {
    pub fn round_trip(&self, t: Transport) -> Option<&RoundTrip> {
        self.round_trips.iter().find(|r| r.transport == t.key())
    }

    fn throughput_of(&self, what: &str) -> Option<&Throughput> {
        self.throughput.iter().find(|t| t.what.starts_with(what))
    }

    /// The issue's targets, each met or not on this run.
    pub fn targets(&self) -> Vec<Target> {
        let mut out = Vec::new();
        self.throughput_targets(&mut out);
        self.allocation_targets(&mut out);
        self.resource_targets(&mut out);
        self.realtime_targets(&mut out);
        self.external_targets(&mut out);
        self.round_trip_targets(&mut out);
        self.across_targets(&mut out);
        out
    }

    /// The local realtime row of the same wait as `r`.
    fn local_realtime(&self, r: &Realtime) -> Option<&Realtime> {
        self.realtime.iter().find(|l| l.wait == r.wait)
    }

    /// The issue-19 targets across two hosts.
    fn across_targets(&self, out: &mut Vec<Target>) {
        let Some(across) = &self.across else { return };
        if let Some(l) = &across.lockstep {
            out.push(Target {
                what: "across two hosts, lockstep recording".to_string(),
                target: "identical to the local one on every deterministic channel",
                measured: match (&l.failed, l.identical) {
                    (Some(f), _) => format!("the run failed: {f}"),
                    (None, true) => format!("identical on {} channels", l.channels_compared),
                    (None, false) => format!("{} channels differ", l.differing.len()),
                },
                met: l.failed.is_none() && l.identical,
            });
        }
        let Some(rt) = &across.realtime else { return };
        let Some(r) = &rt.run else {
            out.push(Target {
                what: "across two hosts, realtime 1 kHz".to_string(),
                target: "the run completes",
                measured: format!("failed: {}", rt.failed.as_deref().unwrap_or("")),
                met: false,
            });
            return;
        };
        out.push(Target {
            what: realtime_what(r.wait, "across two hosts, state-to-command p99"),
            target: "<= 500 µs",
            measured: format!("{:.1} µs", r.state_to_command.p99_us),
            met: r.state_to_command.p99_us <= 500.0,
        });
        if let Some(local) = self.local_realtime(r) {
            out.push(Target {
                what: realtime_what(r.wait, "across two hosts, deadline misses"),
                target: "<= 2x the local rig's in the same run",
                measured: format!("{} vs {} locally", r.misses, local.misses),
                met: r.misses <= 2 * local.misses,
            });
        }
    }

    /// Lockstep ticks per second of the full rig and of `rig replay --in-process`.
    fn throughput_targets(&self, out: &mut Vec<Target>) {
        if let Some(t) = self.throughput_of("full rig with recording, format 3") {
            out.push(Target {
                what: "full rig, lockstep, recording on (format 3)".to_string(),
                target: ">= 100 000 ticks/s",
                measured: format!("{:.0} ticks/s", t.ticks_per_s),
                met: t.ticks_per_s >= 100_000.0,
            });
            if let Some(bare) = self.throughput_of("plant + controller, no recorder") {
                let ratio = t.ticks_per_s / bare.ticks_per_s;
                out.push(Target {
                    what: "full rig (format 3) against plant + controller, no recorder".to_string(),
                    target: ">= 0.5x",
                    measured: format!("{ratio:.2}x"),
                    met: ratio >= 0.5,
                });
            }
        }
        if let Some(t) = self.throughput_of("rig replay --in-process, end to end, format 3") {
            out.push(Target {
                what: "rig replay --in-process, end to end (format 3)".to_string(),
                target: ">= 1 000 000 ticks/s",
                measured: format!("{:.0} ticks/s", t.ticks_per_s),
                met: t.ticks_per_s >= 1_000_000.0,
            });
        }
    }

    /// No heap allocation per tick in any process loop.
    fn allocation_targets(&self, out: &mut Vec<Target>) {
        for a in &self.allocations {
            let total = a.rig_per_tick
                + a.writer_per_tick
                + a.iceoryx2_per_publish * a.publishes as f64 / a.ticks.max(1) as f64;
            out.push(Target {
                what: a.process.to_string(),
                target: "0 heap allocations per tick",
                measured: format!(
                    "{total:.3} per tick: rig {:.3}, iceoryx2 {:.3} per publish, MCAP writer {:.3}",
                    a.rig_per_tick, a.iceoryx2_per_publish, a.writer_per_tick
                ),
                met: total == 0.0,
            });
        }
    }

    /// Peak RSS of each process and the recording's size per simulated second.
    fn resource_targets(&self, out: &mut Vec<Target>) {
        for (process, kb) in &self.peak_rss_kb {
            out.push(Target {
                what: process.to_string(),
                target: "RSS < 20 MB",
                measured: format!("{:.1} MB", *kb as f64 / 1024.0),
                met: (*kb as f64) < 20.0 * 1024.0,
            });
        }
        out.push(Target {
            what: "recording size (format 3)".to_string(),
            target: "<= 250 KB per simulated second",
            measured: format!(
                "{:.0} KB (format 2: {:.0} KB)",
                self.recording_bytes_raw_per_simulated_s / 1000.0,
                self.recording_bytes_per_simulated_s / 1000.0
            ),
            met: self.recording_bytes_raw_per_simulated_s <= 250_000.0,
        });
    }

    /// Misses, period error and latency of each realtime run, against cyclictest's.
    fn realtime_targets(&self, out: &mut Vec<Target>) {
        for r in &self.realtime {
            let Some(v) = r.verdicts() else { continue };
            let c = r.cyclictest.as_ref().map_or(0.0, |c| c.late_fraction);
            out.push(Target {
                what: realtime_what(r.wait, "deadline misses"),
                target: "miss fraction <= cyclictest's wake-ups later than T/2",
                measured: format!(
                    "{:.2e} vs {c:.2e} ({:.2}x the target)",
                    r.miss_fraction, v.misses_of_target
                ),
                met: v.misses_of_target <= 1.0,
            });
            out.push(Target {
                what: realtime_what(r.wait, "period error p99"),
                target: "<= 1.5x cyclictest's p99",
                measured: format!(
                    "{:.1} µs, {:.2}x cyclictest's",
                    r.period_error.p99_us, v.period_p99_of_cyclictest
                ),
                met: v.period_p99_of_cyclictest <= 1.5,
            });
            out.push(Target {
                what: realtime_what(r.wait, "state-to-command p50"),
                target: "<= 10 µs",
                measured: format!("{:.1} µs", v.latency_p50_us),
                met: v.latency_p50_us <= 10.0,
            });
        }
    }

    /// The iceoryx2 spin round trip, and UDP's against it.
    fn round_trip_targets(&self, out: &mut Vec<Target>) {
        let spin = self.round_trip(Transport::Iceoryx(Wait::Spin));
        if let Some(s) = spin {
            out.push(Target {
                what: "iceoryx2 spin round trip".to_string(),
                target: "p50 <= 2 µs",
                measured: format!("{:.2} µs", s.latency.p50_us),
                met: s.latency.p50_us <= 2.0,
            });
            for (udp, name) in [
                (Transport::Udp { poll: false }, "UDP loopback (blocking)"),
                (Transport::Udp { poll: true }, "UDP loopback (busy-poll)"),
            ] {
                if let Some(u) = self.round_trip(udp) {
                    let p50 = u.latency.p50_us / s.latency.p50_us;
                    let p99 = u.latency.p99_us / s.latency.p99_us;
                    out.push(Target {
                        what: name.to_string(),
                        target: ">= 3x iceoryx2 spin at p50, >= 10x at p99",
                        measured: format!("{p50:.1}x at p50, {p99:.1}x at p99"),
                        met: p50 >= 3.0 && p99 >= 10.0,
                    });
                }
            }
        }
    }

    fn external_row(&self, name: &str) -> Option<&ExternalRow> {
        self.external.iter().find(|r| r.controller == name)
    }

    /// The issue-18 targets of the controllers through libhilrig.
    fn external_targets(&self, out: &mut Vec<Target>) {
        let builtin = self.external.first();
        let python = self.external_row("examples/python/pd.py");
        let c = self.external_row("examples/c/pd.c");
        if let Some(p) = python {
            out.push(Target {
                what: "Python PD, lockstep, full rig".to_string(),
                target: ">= 20 000 ticks/s",
                measured: format!("{:.0} ticks/s", p.lockstep_ticks_per_s),
                met: p.lockstep_ticks_per_s >= 20_000.0,
            });
        }
        if let (Some(c), Some(b)) = (c, builtin) {
            let slower = b.lockstep_ticks_per_s / c.lockstep_ticks_per_s.max(1e-9);
            out.push(Target {
                what: "C PD, lockstep, full rig".to_string(),
                target: "within 1.5x of the built-in controller",
                measured: format!(
                    "{:.0} vs {:.0} ticks/s: {slower:.2}x the built-in's time per tick",
                    c.lockstep_ticks_per_s, b.lockstep_ticks_per_s
                ),
                met: slower <= 1.5,
            });
        }
        if let (Some(p), Some(b)) = (
            python.and_then(|p| p.realtime.as_ref()),
            builtin.and_then(|b| b.realtime.as_ref()),
        ) {
            out.push(Target {
                what: "Python PD, realtime, state-to-command".to_string(),
                target: "p50 <= 30 µs, p99 <= 200 µs",
                measured: format!(
                    "p50 {:.1} µs, p99 {:.1} µs",
                    p.state_to_command.p50_us, p.state_to_command.p99_us
                ),
                met: p.state_to_command.p50_us <= 30.0 && p.state_to_command.p99_us <= 200.0,
            });
            out.push(Target {
                what: "Python PD, realtime, deadline misses".to_string(),
                target: "<= 2x the built-in controller's",
                measured: format!("{} vs {}", p.misses, b.misses),
                met: p.misses <= 2 * b.misses,
            });
        }
    }

    /// The tables `rig bench` prints (Markdown).
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "rig bench{} on {}",
            if self.quick { " --quick" } else { "" },
            self.machine.line()
        );
        self.external_table(&mut s);
        if self.round_trips.is_empty() {
            // `--controllers-only`: nothing else was measured.
            let mut targets = Vec::new();
            self.external_targets(&mut targets);
            s += "\nTargets (issue 18)\n\n";
            s += &targets_table(&targets);
            return s;
        }
        self.round_trip_table(&mut s);
        self.throughput_table(&mut s);
        self.realtime_table(&mut s);
        self.allocation_table(&mut s);
        self.memory_table(&mut s);
        self.across_table(&mut s);
        s += "\nTargets (issue 11)\n\n";
        s += &targets_table(&self.targets());
        let [a, b, c] = self.load_at_end;
        let _ = write!(
            s,
            "\n{:.1} s in all; load average {a:.2} / {b:.2} / {c:.2} at the end",
            self.seconds
        );
        s
    }

    /// Controllers through libhilrig beside the built-in one.
    fn external_table(&self, s: &mut String) {
        if !self.external.is_empty() {
            *s += "\nYour controller through libhilrig, beside the built-in one (configs/paper/pd.toml; lockstep: full rig with recording; realtime: 1 kHz, the scenario's wait)\n\n";
            *s += "| controller | lockstep ticks | lockstep ticks/s | realtime ticks | missed | late | state-to-command p50 / p99 / max [µs] |\n|---|---:|---:|---:|---:|---:|---:|\n";
            for r in &self.external {
                let rt = match &r.realtime {
                    Some(t) => format!(
                        "{} | {} | {} | {:.1} / {:.1} / {:.0}",
                        t.ticks,
                        t.misses,
                        t.late,
                        t.state_to_command.p50_us,
                        t.state_to_command.p99_us,
                        t.state_to_command.max_us
                    ),
                    None => "- | - | - | -".into(),
                };
                let _ = writeln!(
                    s,
                    "| {} | {} | {:.0} | {rt} |",
                    r.controller, r.lockstep_ticks, r.lockstep_ticks_per_s
                );
            }
        }
    }

    /// Round trips per transport, against iceoryx2 spin.
    fn round_trip_table(&self, s: &mut String) {
        let spin = self.round_trip(Transport::Iceoryx(Wait::Spin));
        let _ = writeln!(
            s,
            "\nRound trips state -> command -> back ({} B state, {} B command; {} each, two processes)\n",
            size_of::<crate::State>(),
            size_of::<crate::Command>(),
            self.round_trips.first().map_or(0, |r| r.latency.samples)
        );
        *s += "| transport | p50 µs | p99 µs | p99.9 µs | max µs | p50 / iceoryx2 spin | p99 / iceoryx2 spin | load |\n";
        *s += "|---|---:|---:|---:|---:|---:|---:|---:|\n";
        for r in &self.round_trips {
            let l = &r.latency;
            let ratio = |x: f64, base: Option<f64>| match base {
                Some(b) if b > 0.0 => format!("{:.1}x", x / b),
                _ => "-".into(),
            };
            let _ = writeln!(
                s,
                "| {} | {:.2} | {:.2} | {:.1} | {:.0} | {} | {} | {:.2} |",
                r.description,
                l.p50_us,
                l.p99_us,
                l.p999_us,
                l.max_us,
                ratio(l.p50_us, spin.map(|b| b.latency.p50_us)),
                ratio(l.p99_us, spin.map(|b| b.latency.p99_us)),
                r.load
            );
        }
    }

    /// Lockstep throughput.
    fn throughput_table(&self, s: &mut String) {
        let _ = writeln!(
            s,
            "\nLockstep throughput ({}, {} s of logical time)\n",
            self.scenario, self.recording_simulated_s
        );
        *s +=
            "| what | ticks | ticks/s | / limit | wall s | how |\n|---|---:|---:|---:|---:|---|\n";
        for t in &self.throughput {
            let _ = writeln!(
                s,
                "| {} | {} | {:.0} | {:.3} | {:.3} | {} |",
                t.what, t.ticks, t.ticks_per_s, t.ratio_to_limit, t.wall_s, t.measured
            );
        }
    }

    /// Each realtime run with cyclictest beside it.
    fn realtime_table(&self, s: &mut String) {
        if let Some(first) = self.realtime.first() {
            let _ = writeln!(
                s,
                "\nRealtime, 1 kHz, {} s per wait strategy, cyclictest beside each run{}\n",
                first.duration_s,
                first
                    .cyclictest
                    .as_ref()
                    .map_or(" (not run: not installed or --no-cyclictest)".into(), |c| {
                        format!(" (`{}`)", c.command)
                    })
            );
            *s += "| wait | load (1/5/15 min) | ticks | missed | miss fraction | cyclictest late > T/2 | period error p50 / p99 / max [µs] | cyclictest p50 / p99 / max [µs] | state-to-command p50 / p99 [µs] |\n|---|---|---:|---:|---:|---:|---:|---:|---:|\n";
            for r in &self.realtime {
                let [a, b, c] = r.load;
                let (ct_late, ct_p) = match &r.cyclictest {
                    Some(c) => (
                        format!("{:.2e} ({} wake-ups)", c.late_fraction, c.latency.samples),
                        format!(
                            "{:.0} / {:.0} / {:.0}",
                            c.latency.p50_us, c.latency.p99_us, c.latency.max_us
                        ),
                    ),
                    None => ("-".into(), "-".into()),
                };
                let _ = writeln!(
                    s,
                    "| `{}` | {a:.2} / {b:.2} / {c:.2} | {} | {} | {:.2e} | {ct_late} | {:.1} / {:.1} / {:.0} | {ct_p} | {:.1} / {:.1} |",
                    r.wait,
                    r.ticks,
                    r.misses,
                    r.miss_fraction,
                    r.period_error.p50_us,
                    r.period_error.p99_us,
                    r.period_error.max_us,
                    r.state_to_command.p50_us,
                    r.state_to_command.p99_us,
                );
            }
        }
    }

    /// Lockstep and realtime across two hosts beside the local rows of the same run.
    fn across_table(&self, s: &mut String) {
        *s += "\nAcross two hosts (network namespaces with private /dev/shm joined by a veth pair; rig-bridge over zenoh; the controller on B)";
        let across = match &self.across {
            None => {
                *s += ": not measured (`rig bench --across`, as root)\n";
                return;
            }
            Some(Across {
                skipped: Some(why), ..
            }) => {
                let _ = writeln!(s, ": skipped: {why}");
                return;
            }
            Some(a) => a,
        };
        *s += "\n\n| lockstep | ticks | ticks/s | recording |\n|---|---:|---:|---|\n";
        if let Some(l) = &across.lockstep {
            if let Some(local) = self.throughput_of("full rig") {
                let _ = writeln!(
                    s,
                    "| local | {} | {:.0} | - |",
                    local.ticks, local.ticks_per_s
                );
            }
            let recording = match (&l.failed, l.identical) {
                (Some(f), _) => format!("run failed: {f}"),
                (None, true) => format!(
                    "identical to local on {} channels (`rig compare`)",
                    l.channels_compared
                ),
                (None, false) => format!("DIFFERS: {}", l.differing.join("; ")),
            };
            let _ = writeln!(
                s,
                "| across | {} | {:.0} | {recording} |",
                l.ticks, l.ticks_per_s
            );
        }
        let Some(rt) = &across.realtime else { return };
        *s += "\n| realtime 1 kHz | wait | ticks | missed | late | state-to-command p50 / p99 / max [µs] |\n|---|---|---:|---:|---:|---:|\n";
        let row = |s: &mut String, at: &str, r: &Realtime| {
            let l = &r.state_to_command;
            let _ = writeln!(
                s,
                "| {at} | `{}` | {} | {} | {} | {:.1} / {:.1} / {:.0} |",
                r.wait, r.ticks, r.misses, r.late, l.p50_us, l.p99_us, l.max_us
            );
        };
        match &rt.run {
            Some(r) => {
                if let Some(local) = self.local_realtime(r) {
                    row(s, "local", local);
                }
                row(s, "across", r);
            }
            None => {
                let _ = writeln!(
                    s,
                    "| across | - | - | - | - | run failed: {} |",
                    rt.failed.as_deref().unwrap_or("")
                );
            }
        }
    }

    /// Heap allocations per process loop.
    fn allocation_table(&self, s: &mut String) {
        *s += "\nHeap allocations in the steady state of each process loop (in threads over iceoryx2)\n\n";
        *s += "| loop | ticks | rig's own code per tick | publishes | iceoryx2 per publish | bytes per publish | MCAP writer per tick | heartbeats per s |\n|---|---:|---:|---:|---:|---:|---:|---:|\n";
        for a in &self.allocations {
            let _ = writeln!(
                s,
                "| {} | {} | {:.3} ({}) | {} | {:.3} ({}) | {:.0} | {:.3} ({}) | {:.1} ({}) |",
                a.process,
                a.ticks,
                a.rig_per_tick,
                a.rig,
                a.publishes,
                a.iceoryx2_per_publish,
                a.iceoryx2,
                a.iceoryx2_bytes_per_publish,
                a.writer_per_tick,
                a.writer,
                a.heartbeat_per_s,
                a.heartbeat
            );
        }
    }

    /// Peak RSS per process and the recording's size.
    fn memory_table(&self, s: &mut String) {
        *s += "\nMemory and recording size (the full lockstep run with recording)\n\n";
        *s += "| process | peak RSS MB |\n|---|---:|\n";
        for (p, kb) in &self.peak_rss_kb {
            let _ = writeln!(s, "| {p} | {:.1} |", *kb as f64 / 1024.0);
        }
        let _ = writeln!(
            s,
            "\nrecording: {} bytes for {} s simulated = {:.0} bytes per simulated second (format 2); {} bytes = {:.0} per simulated second (format 3)",
            self.recording_bytes,
            self.recording_simulated_s,
            self.recording_bytes_per_simulated_s,
            self.recording_bytes_raw,
            self.recording_bytes_raw_per_simulated_s
        );
    }

    /// The report as JSON, with the targets.
    pub fn json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(self).unwrap_or_default();
        if let Some(o) = v.as_object_mut() {
            o.insert(
                "targets".into(),
                serde_json::to_value(self.targets()).unwrap_or_default(),
            );
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::across::{LockstepAcross, RealtimeAcross};
    use crate::stats::Percentiles;

    fn realtime(misses: u64, p99_us: f64) -> Realtime {
        let p = Percentiles {
            samples: 1001,
            p50_us: 80.0,
            p99_us,
            p999_us: p99_us,
            max_us: 900.0,
        };
        Realtime {
            wait: "hybrid",
            duration_s: 1.0,
            ticks: 1001,
            misses,
            miss_fraction: misses as f64 / 1000.0,
            late: misses,
            period_error: p,
            state_to_command: p,
            load: [0.0; 3],
            peak_rss_kb: BTreeMap::new(),
            cyclictest: None,
        }
    }

    fn report(across: Option<Across>) -> Report {
        Report {
            machine: Machine::describe(),
            quick: true,
            scenario: "s".into(),
            round_trips: Vec::new(),
            throughput: Vec::new(),
            realtime: vec![realtime(2, 9.0)],
            allocations: Vec::new(),
            external: Vec::new(),
            across,
            peak_rss_kb: BTreeMap::new(),
            recording_bytes: 0,
            recording_bytes_raw: 0,
            recording_bytes_raw_per_simulated_s: 0.0,
            recording_simulated_s: 0.0,
            recording_bytes_per_simulated_s: 0.0,
            seconds: 0.0,
            load_at_end: [0.0; 3],
        }
    }

    fn lockstep(identical: bool) -> LockstepAcross {
        LockstepAcross {
            ticks: 5001,
            ticks_per_s: 4000.0,
            wall_s: 1.5,
            local_ticks_per_s: 35000.0,
            identical,
            channels_compared: 8,
            differing: if identical {
                Vec::new()
            } else {
                vec!["/rig/state: DIFFERS from tick 7".into()]
            },
            failed: None,
        }
    }

    fn table_of(r: &Report) -> String {
        let mut s = String::new();
        r.across_table(&mut s);
        s
    }

    #[test]
    fn across_rows_not_asked_for_or_skipped_are_one_line() {
        let none = table_of(&report(None));
        assert!(
            none.trim_end()
                .ends_with("not measured (`rig bench --across`, as root)")
        );
        assert_eq!(none.trim().lines().count(), 1);
        let skipped = report(Some(Across {
            skipped: Some("not root".into()),
            ..Default::default()
        }));
        assert!(
            table_of(&skipped)
                .trim_end()
                .ends_with(": skipped: not root")
        );
        assert!(skipped.targets().iter().all(|t| !t.what.contains("across")));
    }

    #[test]
    fn across_rows_stand_beside_the_local_ones_with_the_issue_19_targets() {
        let measured = report(Some(Across {
            skipped: None,
            lockstep: Some(lockstep(true)),
            realtime: Some(RealtimeAcross {
                run: Some(realtime(5, 600.0)),
                failed: None,
            }),
        }));
        let table = table_of(&measured);
        assert!(
            table.contains("| across | 5001 | 4000 | identical to local on 8 channels"),
            "{table}"
        );
        assert!(
            table.contains("| local | `hybrid` | 1001 | 2 | 2 | 80.0 / 9.0 / 900 |"),
            "{table}"
        );
        assert!(
            table.contains("| across | `hybrid` | 1001 | 5 | 5 | 80.0 / 600.0 / 900 |"),
            "{table}"
        );
        let targets = measured.targets();
        let met = |what: &str| {
            targets
                .iter()
                .find(|t| t.what.contains(what))
                .map(|t| t.met)
                .unwrap_or_else(|| panic!("no target {what}"))
        };
        assert!(met("lockstep recording"));
        assert!(!met("state-to-command p99"), "600 µs > 500 µs");
        assert!(!met("across two hosts, deadline misses"), "5 > 2 x 2");

        let differs = report(Some(Across {
            lockstep: Some(lockstep(false)),
            ..Default::default()
        }));
        assert!(table_of(&differs).contains("DIFFERS: /rig/state: DIFFERS from tick 7"));
        assert!(
            !differs
                .targets()
                .iter()
                .any(|t| t.what.contains("lockstep") && t.met)
        );
    }
}
