//! `rig bench`: realtime runs of the default scenario through the three processes, one per
//! wait strategy, each with `cyclictest` (rt-tests) running beside it in the same command when
//! it is installed, and the table that compares them with the targets:
//!
//! * deadline misses: the fraction of ticks whose command missed, against the fraction of
//!   cyclictest's wake-ups later than half a period;
//! * period error (state publication minus its deadline) p99, against 1.5 × cyclictest's p99;
//! * state-to-command latency p50, against 10 µs.
//!
//! Targets are measured and reported, never asserted. The load average before each run is
//! printed with it: these machines are shared.

use std::path::PathBuf;
use std::process::{Command, ExitCode, Stdio};

use anyhow::Context;
use bus::Namespace;
use recorder::Recording;
use scenario::{Mode, Scenario};

use crate::cli::BenchArgs;
use crate::run::{DEFAULT_SCENARIO, RunOptions, run_scenario};

/// What one strategy's run measured.
#[derive(Debug, Clone)]
struct Row {
    wait: crate::cli::WaitArg,
    load: String,
    ticks: usize,
    missed: u64,
    period_error_us: [f64; 2],
    latency_us: [f64; 2],
    cyclictest: Option<Cyclictest>,
}

/// cyclictest's wake-up latencies over the same run.
#[derive(Debug, Clone, Copy)]
struct Cyclictest {
    samples: u64,
    p50_us: f64,
    p99_us: f64,
    /// Wake-ups later than half a period.
    late_fraction: f64,
}

pub fn run(args: BenchArgs) -> anyhow::Result<ExitCode> {
    let mut base = Scenario::from_toml(DEFAULT_SCENARIO, "<embedded rfpt-disturbed.toml>")?;
    base.mode = Mode::Realtime;
    base.duration = args.duration;
    base.validate("command line")?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let cyclictest = which("cyclictest");
    if cyclictest.is_none() {
        eprintln!("rig bench: cyclictest not found (apt-get install rt-tests); rig figures only");
    }
    let mut rows = Vec::new();
    for wait in &args.wait {
        let mut scenario = base.clone();
        scenario.realtime.wait = (*wait).into();
        let load = load_average();
        let namespace = Namespace::new(&format!("bench-{}-{}", wait.as_str(), std::process::id()))?;
        let output = args.out.join(format!("bench-{}.mcap", wait.as_str()));
        let period_us = (scenario.period * 1e6).round() as u64;
        let ct = match &cyclictest {
            Some(path) if !args.no_cyclictest => Some(
                Command::new(path)
                    .args(["-m", "-q", "-t1", "-h", "4000"])
                    .arg(format!("-p{}", scenario.realtime.priority.max(1)))
                    .arg(format!("-i{period_us}"))
                    .arg(format!("-D{}", args.duration.ceil() as u64))
                    .stdout(Stdio::piped())
                    .stderr(Stdio::null())
                    .spawn()
                    .context("starting cyclictest")?,
            ),
            _ => None,
        };
        eprintln!(
            "rig bench: {} s realtime, wait = {} (load average {load}){}",
            args.duration,
            wait.as_str(),
            if ct.is_some() {
                ", cyclictest beside it"
            } else {
                ""
            }
        );
        let options = RunOptions {
            namespace,
            output: output.clone(),
            quiet: true,
            peer_timeout: runtime::peers::DEFAULT_PEER_TIMEOUT,
            // The bench's own recordings, written again on every bench.
            force: true,
            live: None,
        };
        let outcome = run_scenario(&scenario, &options);
        let ct = match ct {
            Some(child) => {
                let out = child.wait_with_output().context("waiting for cyclictest")?;
                parse_cyclictest(&String::from_utf8_lossy(&out.stdout), period_us)
            }
            None => None,
        };
        if let Some(failed) = outcome?.failed {
            anyhow::bail!(failed);
        }
        rows.push(measure(*wait, load, &output, ct)?);
    }
    say!("{}", table(&rows, args.duration));
    Ok(ExitCode::SUCCESS)
}

fn measure(
    wait: crate::cli::WaitArg,
    load: String,
    path: &std::path::Path,
    cyclictest: Option<Cyclictest>,
) -> anyhow::Result<Row> {
    let rec = Recording::open(path)?;
    let states = rec.states()?;
    let timing = rec.timing()?;
    let mut period: Vec<f64> = timing
        .iter()
        .map(|t| t.period_error_ns as f64 * 1e-3)
        .collect();
    let mut latency: Vec<f64> = timing
        .iter()
        .map(|t| t.state_to_command_ns as f64 * 1e-3)
        .collect();
    Ok(Row {
        wait,
        load,
        ticks: states.len(),
        missed: states.last().map_or(0, |s| s.missed_commands),
        period_error_us: [quantile(&mut period, 0.5), quantile(&mut period, 0.99)],
        latency_us: [quantile(&mut latency, 0.5), quantile(&mut latency, 0.99)],
        cyclictest,
    })
}

fn quantile(xs: &mut [f64], q: f64) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.sort_by(f64::total_cmp);
    xs[((xs.len() - 1) as f64 * q).round() as usize]
}

/// cyclictest's histogram (`-h`): one line `BUCKET COUNT` per µs, then `# Histogram
/// Overflows: N` for the wake-ups past the last bucket.
fn parse_cyclictest(text: &str, period_us: u64) -> Option<Cyclictest> {
    let mut buckets: Vec<(u64, u64)> = Vec::new();
    let mut overflows = 0u64;
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            overflows = rest.trim().parse().unwrap_or(0);
            continue;
        }
        let mut parts = line.split_whitespace();
        if let (Some(b), Some(c)) = (parts.next(), parts.next())
            && let (Ok(b), Ok(c)) = (b.parse::<u64>(), c.parse::<u64>())
        {
            buckets.push((b, c));
        }
    }
    let samples: u64 = buckets.iter().map(|b| b.1).sum::<u64>() + overflows;
    if samples == 0 {
        return None;
    }
    let at = |q: f64| {
        let want = (samples as f64 * q).ceil() as u64;
        let mut seen = 0;
        for (b, c) in &buckets {
            seen += c;
            if seen >= want {
                return *b as f64;
            }
        }
        f64::INFINITY
    };
    let late: u64 = buckets
        .iter()
        .filter(|(b, _)| *b > period_us / 2)
        .map(|b| b.1)
        .sum::<u64>()
        + overflows;
    Some(Cyclictest {
        samples,
        p50_us: at(0.5),
        p99_us: at(0.99),
        late_fraction: late as f64 / samples as f64,
    })
}

fn table(rows: &[Row], duration: f64) -> String {
    let mut out = String::from(
        "| wait | load (1/5/15 min) | ticks | missed | miss fraction | cyclictest late > T/2 | period error p50 / p99 [µs] | cyclictest p50 / p99 [µs] | state-to-command p50 / p99 [µs] |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let miss = r.missed as f64 / (r.ticks.saturating_sub(1).max(1)) as f64;
        let (ct_late, ct_p) = match r.cyclictest {
            Some(c) => (
                format!("{:.2e} ({} wake-ups)", c.late_fraction, c.samples),
                format!("{:.0} / {:.0}", c.p50_us, c.p99_us),
            ),
            None => ("-".into(), "-".into()),
        };
        out += &format!(
            "| `{}` | {} | {} | {} | {:.2e} | {} | {:.1} / {:.1} | {} | {:.1} / {:.1} |\n",
            r.wait.as_str(),
            r.load,
            r.ticks,
            r.missed,
            miss,
            ct_late,
            r.period_error_us[0],
            r.period_error_us[1],
            ct_p,
            r.latency_us[0],
            r.latency_us[1],
        );
    }
    out += &format!(
        "\n{duration} s per strategy; targets: miss fraction <= cyclictest's late fraction, period error p99 <= 1.5 x cyclictest p99, state-to-command p50 <= 10 µs."
    );
    for r in rows {
        if let Some(c) = r.cyclictest {
            let miss = r.missed as f64 / (r.ticks.saturating_sub(1).max(1)) as f64;
            out += &format!(
                "\n`{}`: misses {} (x{:.2} of the target), period error p99 x{:.2} of cyclictest's p99 (target 1.5), latency p50 {:.1} µs (target 10)",
                r.wait.as_str(),
                if miss <= c.late_fraction {
                    "within"
                } else {
                    "over"
                },
                if c.late_fraction > 0.0 {
                    miss / c.late_fraction
                } else {
                    f64::INFINITY
                },
                r.period_error_us[1] / c.p99_us.max(1.0),
                r.latency_us[0],
            );
        }
    }
    out
}

fn which(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|p| p.join(name))
            .find(|p| p.is_file())
    })
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" / "))
        .unwrap_or_else(|_| "?".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cyclictest_histograms_are_read() {
        let text = "# Histogram\n000001 000010\n000002 000080\n000600 000009\n# Total: 000099\n# Histogram Overflows: 00001\n";
        let c = parse_cyclictest(text, 1000).unwrap();
        assert_eq!(c.samples, 100);
        assert_eq!((c.p50_us, c.p99_us), (2.0, 600.0));
        assert!((c.late_fraction - 0.10).abs() < 1e-12);
    }
}
