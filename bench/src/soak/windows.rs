//! The rows of a soak: what the recording says about each window of ticks.

use std::collections::BTreeMap;

use recording::TimingRecord;
use recording::stream::Item;
use serde::{Deserialize, Serialize};

use crate::stats::Percentiles;

/// What the recording says about one window of ticks.
#[derive(Debug, Clone, Serialize)]
pub struct Window {
    pub index: u64,
    pub first_tick: u64,
    pub last_tick: u64,
    /// Logical time at the window's end [s].
    pub t_end_s: f64,
    pub states: u64,
    /// Deadline misses and late commands in the window (the plant's counters).
    pub misses: u64,
    pub late: u64,
    /// State publication minus its deadline.
    pub period_error: Percentiles,
    /// State publication to command publication.
    pub state_to_command: Percentiles,
    /// The largest |deadline(k) - deadline(k0) - (k - k0) × period| of the window, k0 the
    /// first tick with a command [ns]: the plant's deadlines against `CLOCK_MONOTONIC`.
    pub deadline_drift_ns: i64,
}

/// What was sampled when a window's row was made (for the windows read after the run, the
/// last sample taken while the three processes ran).
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    /// Since the run started [s].
    pub wall_s: f64,
    /// VmRSS of each of [`PROCESSES`] [kB]; 0 for one that has gone.
    pub rss_kb: [u64; 3],
    pub recording_bytes: u64,
    pub load: [f64; 3],
}

#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub window: Window,
    pub sample: Sample,
}

/// Windows of a tick stream: fed the plant's states and the timing records in file order,
/// hands out each window once a state [`LAG_TICKS`] past its end was seen (the commands of its
/// last ticks are in the file by then), or at the end.
#[derive(Debug)]
pub struct Windows {
    ticks: u64,
    period_ns: i64,
    open: BTreeMap<u64, Acc>,
    /// The first timing record's deadline minus its tick's share of the schedule [ns].
    origin: Option<i64>,
    /// The plant's counters at the end of the last window handed out.
    counted: (u64, u64),
}

/// States past a window's end before it is handed out.
pub const LAG_TICKS: u64 = 1000;

#[derive(Debug, Default)]
struct Acc {
    first_tick: u64,
    last_tick: u64,
    states: u64,
    counters: (u64, u64),
    period: Vec<i64>,
    latency: Vec<i64>,
    drift: i64,
}

/// The plant's counters of a recorded state.
#[derive(Debug, Deserialize)]
struct Counters {
    tick: u64,
    missed_commands: u64,
    late_commands: u64,
}

impl Windows {
    /// Windows of `ticks` ticks of `period_ns`.
    pub fn new(ticks: u64, period_ns: u64) -> Self {
        Self {
            ticks: ticks.max(1),
            period_ns: period_ns as i64,
            open: BTreeMap::new(),
            origin: None,
            counted: (0, 0),
        }
    }

    /// Window m holds ticks m×n+1 to (m+1)×n (window 0 also tick 0), so that the final state
    /// of a run whose duration is a multiple of the window's closes the last window.
    fn index(&self, tick: u64) -> u64 {
        tick.saturating_sub(1) / self.ticks
    }

    fn acc(&mut self, tick: u64) -> &mut Acc {
        let index = self.index(tick);
        self.open.entry(index).or_insert_with(|| Acc {
            first_tick: tick,
            last_tick: tick,
            ..Acc::default()
        })
    }

    /// A state with the plant's miss and late counters so far; the windows it completes.
    pub fn state(&mut self, tick: u64, missed: u64, late: u64) -> Vec<Window> {
        let acc = self.acc(tick);
        acc.first_tick = acc.first_tick.min(tick);
        acc.last_tick = acc.last_tick.max(tick);
        acc.states += 1;
        acc.counters = (acc.counters.0.max(missed), acc.counters.1.max(late));
        let done = self.index(tick.saturating_sub(LAG_TICKS));
        let mut out = Vec::new();
        while let Some((&index, _)) = self.open.first_key_value() {
            if index >= done {
                break;
            }
            out.push(self.close(index));
        }
        out
    }

    /// A timing record (one per command). One of a window already handed out is dropped.
    pub fn timing(&mut self, t: &TimingRecord) {
        let scheduled = t.state_published_ns - t.period_error_ns;
        let share = self.period_ns.saturating_mul(t.tick as i64);
        let origin = *self.origin.get_or_insert(scheduled - share);
        let drift = (scheduled - share - origin).abs();
        if self
            .open
            .first_key_value()
            .is_some_and(|(&i, _)| self.index(t.tick) < i)
        {
            return;
        }
        let acc = self.acc(t.tick);
        acc.period.push(t.period_error_ns);
        acc.latency.push(t.state_to_command_ns);
        acc.drift = acc.drift.max(drift);
    }

    /// Every window still open, at the end of the recording.
    pub fn finish(&mut self) -> Vec<Window> {
        let open: Vec<u64> = self.open.keys().copied().collect();
        open.into_iter().map(|i| self.close(i)).collect()
    }

    fn close(&mut self, index: u64) -> Window {
        let mut acc = self.open.remove(&index).unwrap_or_default();
        let counters = (
            acc.counters.0.max(self.counted.0),
            acc.counters.1.max(self.counted.1),
        );
        let window = Window {
            index,
            first_tick: acc.first_tick,
            last_tick: acc.last_tick,
            t_end_s: (acc.last_tick as i64 * self.period_ns) as f64 * 1e-9,
            states: acc.states,
            misses: counters.0 - self.counted.0,
            late: counters.1 - self.counted.1,
            period_error: Percentiles::of_ns(&mut acc.period),
            state_to_command: Percentiles::of_ns(&mut acc.latency),
            deadline_drift_ns: acc.drift,
        };
        self.counted = counters;
        window
    }

    /// Feeds one record of the recording.
    pub(super) fn item(&mut self, item: Item<'_>) -> Result<Vec<Window>, serde_json::Error> {
        match item {
            Item::Message { topic, data, .. } if topic == recording::channels::STATE => {
                let c: Counters = serde_json::from_slice(data)?;
                Ok(self.state(c.tick, c.missed_commands, c.late_commands))
            }
            Item::Message { topic, data, .. } if topic == recording::channels::TIMING => {
                self.timing(&serde_json::from_slice(data)?);
                Ok(Vec::new())
            }
            _ => Ok(Vec::new()),
        }
    }
}
