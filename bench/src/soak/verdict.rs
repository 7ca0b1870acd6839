//! The verdict over the rows: memory, drift, misses.

use serde::Serialize;

use super::*;

#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    /// Per process: RSS growth from the first row to the last [kB], and what is allowed.
    pub memory: Vec<(&'static str, i64, i64)>,
    /// The largest deadline drift of the run [ns], and what is allowed.
    pub deadline_drift_ns: (i64, i64),
    /// Misses and ticks in the first and the second half of the rows.
    pub misses_halves: [(u64, u64); 2],
    /// The margin of the misses' criterion (a fraction of the ticks).
    pub miss_slack: f64,
    pub holds: bool,
}

/// RSS growth allowed in a run: a fixed [`GROWTH_SLACK_KB`] (allocator arenas, pages touched
/// once) and [`GROWTH_PER_HOUR_KB`] per hour. The recorder's summary keeps a chunk index per
/// second of recording, about 1 MB an hour (see `recording::writer`); a recorder that kept 1
/// byte per tick would grow 3.6 MB an hour.
pub const GROWTH_SLACK_KB: i64 = 1024;
pub const GROWTH_PER_HOUR_KB: i64 = 2048;
/// Deadlines are `start + k × period` in whole ns: no drift at all is allowed.
pub const DRIFT_ALLOWED_NS: i64 = 0;
/// The second half's miss fraction may be at most twice the first half's plus this, by
/// default (`--miss-slack`).
pub const MISS_FRACTION_SLACK: f64 = 1e-3;

impl Verdict {
    pub fn of(rows: &[Row], miss_slack: f64) -> Self {
        let (first, last) = match (rows.first(), rows.last()) {
            (Some(a), Some(b)) => (a, b),
            _ => {
                return Self {
                    memory: Vec::new(),
                    deadline_drift_ns: (0, DRIFT_ALLOWED_NS),
                    misses_halves: [(0, 0); 2],
                    miss_slack,
                    holds: false,
                };
            }
        };
        let hours = (last.sample.wall_s - first.sample.wall_s).max(0.0) / 3600.0;
        let allowed = GROWTH_SLACK_KB + (GROWTH_PER_HOUR_KB as f64 * hours).ceil() as i64;
        let memory: Vec<_> = PROCESSES
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let growth = last.sample.rss_kb[i] as i64 - first.sample.rss_kb[i] as i64;
                (*name, growth, allowed)
            })
            .collect();
        let drift = rows
            .iter()
            .map(|r| r.window.deadline_drift_ns)
            .max()
            .unwrap_or(0);
        let half = rows.len().div_ceil(2);
        let sum = |rs: &[Row]| {
            rs.iter().fold((0, 0), |(m, t), r| {
                (m + r.window.misses, t + r.window.states)
            })
        };
        let halves = [sum(&rows[..half]), sum(&rows[half..])];
        let fraction = |(m, t): (u64, u64)| m as f64 / t.max(1) as f64;
        let misses_hold =
            rows.len() < 2 || fraction(halves[1]) <= 2.0 * fraction(halves[0]) + miss_slack;
        let holds =
            memory.iter().all(|(_, g, a)| g <= a) && drift <= DRIFT_ALLOWED_NS && misses_hold;
        Self {
            memory,
            deadline_drift_ns: (drift, DRIFT_ALLOWED_NS),
            misses_halves: halves,
            miss_slack,
            holds,
        }
    }

    /// One line per criterion.
    pub fn lines(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .memory
            .iter()
            .map(|(name, growth, allowed)| {
                format!(
                    "{} memory: {name} grew {growth} kB from the first row to the last (allowed {allowed})",
                    ok(growth <= allowed)
                )
            })
            .collect();
        let (drift, allowed) = self.deadline_drift_ns;
        out.push(format!(
            "{} deadlines: at most {drift} ns from start + k x period on CLOCK_MONOTONIC (allowed {allowed})",
            ok(drift <= allowed)
        ));
        let [(m0, t0), (m1, t1)] = self.misses_halves;
        let f = |m: u64, t: u64| 100.0 * m as f64 / t.max(1) as f64;
        out.push(format!(
            "{} misses: {m0} in the first half ({:.3} % of {t0} ticks), {m1} in the second ({:.3} % of {t1}; allowed 2 x the first + {:.1} %)",
            ok(t1 == 0 || f(m1, t1) <= 2.0 * f(m0, t0) + 100.0 * self.miss_slack),
            f(m0, t0),
            f(m1, t1),
            100.0 * self.miss_slack,
        ));
        out.push(format!(
            "verdict: {}",
            if self.holds {
                "no growth in memory, no drift of the deadlines, misses that do not grow"
            } else {
                "FAILED"
            }
        ));
        out
    }
}

fn ok(holds: bool) -> &'static str {
    if holds { "ok  " } else { "FAIL" }
}

/// The table's header (Markdown).
pub fn header() -> String {
    "| t [s] | RSS plant / controller / recorder [MiB] | misses | late | period error p50 / p99 [µs] | latency p99 [µs] | drift [ns] | recording [MB] | load 1 min |\n\
     |---|---|---|---|---|---|---|---|---|"
        .to_string()
}

impl Row {
    /// The row (Markdown).
    pub fn line(&self) -> String {
        let w = &self.window;
        let s = &self.sample;
        let mb = |kb: u64| kb as f64 / 1024.0;
        format!(
            "| {:.0} | {:.1} / {:.1} / {:.1} | {} | {} | {:.1} / {:.0} | {:.0} | {} | {:.0} | {:.2} |",
            w.t_end_s,
            mb(s.rss_kb[0]),
            mb(s.rss_kb[1]),
            mb(s.rss_kb[2]),
            w.misses,
            w.late,
            w.period_error.p50_us,
            w.period_error.p99_us,
            w.state_to_command.p99_us,
            w.deadline_drift_ns,
            s.recording_bytes as f64 / 1e6,
            s.load[0],
        )
    }
}
