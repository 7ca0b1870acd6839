//! The 1 kHz realtime loop through the three processes, once per wait strategy, read back from
//! its recording, with `cyclictest` (rt-tests) running beside it in the same seconds when it is
//! installed: the machine's own wake-up latency at the same period and priority, under the
//! same load. The issue-10 targets compare the two:
//!
//! * deadline misses: the fraction of ticks whose command missed, at most the fraction of
//!   cyclictest's wake-ups later than half a period;
//! * period error (state publication minus its deadline) p99 at most 1.5 x cyclictest's p99;
//! * state-to-command latency p50 at most 10 µs.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

use scenario::{Mode, Scenario, WaitStrategy};
use serde::Serialize;

use crate::BenchError;
use crate::roundtrip::TempDir;
use crate::stats::Percentiles;

/// What one strategy's realtime run measured.
#[derive(Debug, Clone, Serialize)]
pub struct Realtime {
    pub wait: &'static str,
    pub duration_s: f64,
    pub ticks: u64,
    /// Commands that missed their deadline (the plant held the last one).
    pub misses: u64,
    /// `misses` over the ticks that had a deadline (all but tick 0).
    pub miss_fraction: f64,
    /// Commands that came after their deadline.
    pub late: u64,
    /// State publication minus its deadline.
    pub period_error: Percentiles,
    /// State publication to command publication.
    pub state_to_command: Percentiles,
    /// Load average (1, 5, 15 min) when the run started.
    pub load: [f64; 3],
    pub peak_rss_kb: std::collections::BTreeMap<&'static str, u64>,
    pub cyclictest: Option<Cyclictest>,
}

/// cyclictest's wake-up latency over the same seconds.
#[derive(Debug, Clone, Serialize)]
pub struct Cyclictest {
    pub command: String,
    pub latency: Percentiles,
    /// Wake-ups later than half a period, and their fraction.
    pub late_half_period: u64,
    pub late_fraction: f64,
}

/// One of the issue-10 targets of one strategy.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Verdicts {
    /// Miss fraction over cyclictest's late fraction (target <= 1).
    pub misses_of_target: f64,
    /// Period error p99 over cyclictest's p99 (target <= 1.5).
    pub period_p99_of_cyclictest: f64,
    /// State-to-command p50 [µs] (target <= 10).
    pub latency_p50_us: f64,
}

impl Realtime {
    /// The issue-10 ratios, when cyclictest ran.
    pub fn verdicts(&self) -> Option<Verdicts> {
        let c = self.cyclictest.as_ref()?;
        Some(Verdicts {
            misses_of_target: if c.late_fraction > 0.0 {
                self.miss_fraction / c.late_fraction
            } else if self.misses == 0 {
                0.0
            } else {
                f64::INFINITY
            },
            period_p99_of_cyclictest: self.period_error.p99_us / c.latency.p99_us.max(1.0),
            latency_p50_us: self.state_to_command.p50_us,
        })
    }
}

/// Runs `base` in realtime for `duration` seconds with `wait`, cyclictest beside it if asked.
pub fn measure(
    base: &Scenario,
    wait: WaitStrategy,
    duration: f64,
    dir: &TempDir,
    cyclictest: bool,
) -> Result<Realtime, BenchError> {
    measure_with(base, wait, duration, dir, cyclictest, None)
}

/// [`measure`] with a controller of the user's in place of `rig-controller`
/// ([`crate::rigrun::run_with`]).
pub fn measure_with(
    base: &Scenario,
    wait: WaitStrategy,
    duration: f64,
    dir: &TempDir,
    cyclictest: bool,
    controller: Option<&[std::ffi::OsString]>,
) -> Result<Realtime, BenchError> {
    let mut scenario = base.clone();
    scenario.mode = Mode::Realtime;
    scenario.duration = duration;
    scenario.realtime.wait = wait;
    let load = crate::machine::load();
    let period_us = (scenario.period * 1e6).round() as u64;
    let ct = if cyclictest {
        start_cyclictest(duration, period_us, scenario.realtime.priority)?
    } else {
        None
    };
    let ran = crate::rigrun::run_with(&scenario, dir, true, controller);
    let ct = match ct {
        Some((child, command)) => finish_cyclictest(child, command, period_us)?,
        None => None,
    };
    let ran = ran?;
    let path = ran
        .recording
        .ok_or_else(|| BenchError::Failed("no recording".into()))?;
    let mut row = read(&path, wait, duration, load, ran.peak_rss_kb)?;
    let _ = std::fs::remove_file(&path);
    row.cyclictest = ct;
    Ok(row)
}

/// A realtime run's row from its recording (`/rig/state` and `/rig/timing`), without
/// cyclictest; `load` is the load average at its start.
pub(crate) fn read(
    path: &std::path::Path,
    wait: WaitStrategy,
    duration: f64,
    load: [f64; 3],
    peak_rss_kb: std::collections::BTreeMap<&'static str, u64>,
) -> Result<Realtime, BenchError> {
    let r = recording::Recording::open_only(
        path,
        &[recording::channels::STATE, recording::channels::TIMING],
    )?;
    let states = r.states()?;
    let timing = r.timing()?;
    let mut period: Vec<i64> = timing.iter().map(|t| t.period_error_ns).collect();
    let mut latency: Vec<i64> = timing.iter().map(|t| t.state_to_command_ns).collect();
    let last = states.last();
    let misses = last.map_or(0, |s| s.missed_commands);
    Ok(Realtime {
        wait: wait.as_str(),
        duration_s: duration,
        ticks: states.len() as u64,
        misses,
        miss_fraction: misses as f64 / states.len().saturating_sub(1).max(1) as f64,
        late: last.map_or(0, |s| s.late_commands),
        period_error: Percentiles::of_ns(&mut period),
        state_to_command: Percentiles::of_ns(&mut latency),
        load,
        peak_rss_kb,
        cyclictest: None,
    })
}

/// Where `cyclictest` is, if installed.
pub fn cyclictest_path() -> Option<PathBuf> {
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|p| p.join("cyclictest"))
            .find(|p| p.is_file())
    })
}

/// Histogram buckets [µs]: wake-ups past the last count as overflows.
const HISTOGRAM_US: u64 = 4_000;

/// Starts cyclictest for `duration` at the loop's period and priority: the same command as
/// the issue-10 figures (`cyclictest -m -q -t1 -h 4000 -pPRIO -iPERIOD -DSECONDS`).
fn start_cyclictest(
    duration: f64,
    period_us: u64,
    priority: u8,
) -> Result<Option<(Child, String)>, BenchError> {
    let Some(path) = cyclictest_path() else {
        return Ok(None);
    };
    let args = vec![
        "-m".to_string(),
        "-q".into(),
        "-t1".into(),
        format!("-h{HISTOGRAM_US}"),
        format!("-p{}", priority.max(1)),
        format!("-i{period_us}"),
        format!("-D{}", duration.ceil() as u64),
    ];
    let child = Command::new(&path)
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| BenchError::io("starting cyclictest", e))?;
    Ok(Some((child, format!("cyclictest {}", args.join(" ")))))
}

fn finish_cyclictest(
    child: Child,
    command: String,
    period_us: u64,
) -> Result<Option<Cyclictest>, BenchError> {
    let out = child
        .wait_with_output()
        .map_err(|e| BenchError::io("waiting for cyclictest", e))?;
    let text = String::from_utf8_lossy(&out.stdout);
    Ok(
        parse_histogram(&text, period_us).map(|(latency, late)| Cyclictest {
            command,
            late_fraction: late as f64 / latency.samples.max(1) as f64,
            latency,
            late_half_period: late,
        }),
    )
}

/// cyclictest's `-h` output: `BUCKET COUNT` per µs, `# Max Latencies: N`, `# Histogram
/// Overflows: N`. Percentiles at bucket resolution (1 µs); overflows count at the maximum.
fn parse_histogram(text: &str, period_us: u64) -> Option<(Percentiles, u64)> {
    let mut buckets: Vec<(u64, u64)> = Vec::new();
    let (mut overflows, mut max) = (0u64, 0u64);
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            overflows = rest.trim().parse().unwrap_or(0);
        } else if let Some(rest) = line.strip_prefix("# Max Latencies:") {
            max = rest.trim().parse().unwrap_or(0);
        } else if !line.starts_with('#') {
            let mut parts = line.split_whitespace();
            if let (Some(Ok(b)), Some(Ok(c))) = (
                parts.next().map(str::parse::<u64>),
                parts.next().map(str::parse::<u64>),
            ) {
                buckets.push((b, c));
            }
        }
    }
    let samples = buckets.iter().map(|b| b.1).sum::<u64>() + overflows;
    if samples == 0 {
        return None;
    }
    let at = |q: f64| {
        let want = ((samples as f64 * q).ceil() as u64).max(1);
        let mut seen = 0;
        for (b, c) in &buckets {
            seen += c;
            if seen >= want {
                return *b as f64;
            }
        }
        max as f64
    };
    let late = buckets
        .iter()
        .filter(|(b, _)| *b > period_us / 2)
        .map(|b| b.1)
        .sum::<u64>()
        + overflows;
    Some((
        Percentiles {
            samples: samples as usize,
            p50_us: at(0.5),
            p99_us: at(0.99),
            p999_us: at(0.999),
            max_us: max as f64,
        },
        late,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cyclictest_histograms_are_read() {
        let text = "# /dev/cpu_dma_latency set to 0us\n# Histogram\n000001 000010\n000002 000080\n000600 000009\n# Total: 000099\n# Min Latencies: 00001\n# Max Latencies: 12000\n# Histogram Overflows: 00001\n";
        let (p, late) = parse_histogram(text, 1000).unwrap();
        assert_eq!(p.samples, 100);
        assert_eq!((p.p50_us, p.p99_us, p.max_us), (2.0, 600.0, 12000.0));
        assert_eq!(late, 10);
        assert!(parse_histogram("", 1000).is_none());
    }
}
