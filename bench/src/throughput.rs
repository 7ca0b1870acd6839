//! Lockstep throughput, from the full rig down to the limit: the same plant and controller code
//! in one loop without a bus ([`sweep::closed_loop`], bit for bit the lockstep rig).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2};
use scenario::Scenario;
use serde::Serialize;
use sweep::closed_loop::{self, Flow, Observer};

use crate::BenchError;

/// One way of running the loop.
#[derive(Debug, Clone, Serialize)]
pub struct Throughput {
    pub what: &'static str,
    pub ticks: u64,
    /// Ticks per second of the loop itself.
    pub ticks_per_s: f64,
    /// Wall time of the whole command or run, process start included [s].
    pub wall_s: f64,
    /// `ticks_per_s` over the limit's.
    pub ratio_to_limit: f64,
    /// How the rate was taken.
    pub measured: &'static str,
}

/// Sees every tick and keeps nothing, so the compiler cannot drop the loop.
struct Checksum(f64);

impl Observer for Checksum {
    fn observe(&mut self, s: &PlantStateV2, c: &CommandV3, _: &DiagnosticsV2) -> Flow {
        self.0 += s.q[0] + c.force[1];
        Flow::Continue
    }
}

/// The limit: the closed loop in one thread, `repeat` times; the fastest run counts.
pub fn no_bus(scenario: &Scenario, repeat: usize) -> (u64, f64, f64) {
    let ticks = scenario.ticks() + 1;
    let mut best = f64::INFINITY;
    let mut total = 0.0;
    for _ in 0..repeat.max(1) {
        let mut sum = Checksum(0.0);
        let started = Instant::now();
        closed_loop::run(scenario, &mut sum);
        let s = started.elapsed().as_secs_f64();
        std::hint::black_box(sum.0);
        best = best.min(s);
        total += s;
    }
    (ticks, ticks as f64 / best, total)
}

/// What `rig replay` printed about its speed, and how long the whole command took.
#[derive(Debug, Clone, Copy)]
pub struct ReplaySpeed {
    pub ticks: u64,
    /// The tool's own time for the ticks [s].
    pub seconds: f64,
    pub wall_s: f64,
}

/// Runs `rig replay RECORDING` (with `--in-process` if asked) and reads its speed line.
pub fn replay(recording: &Path, in_process: bool) -> Result<ReplaySpeed, BenchError> {
    let exe = std::env::current_exe().map_err(|e| BenchError::io("locating rig", e))?;
    let mut cmd = Command::new(exe);
    cmd.arg("replay").arg(recording).stdin(Stdio::null());
    if in_process {
        cmd.arg("--in-process");
    } else {
        cmd.arg(format!("--namespace={}", crate::fresh_namespace("replay")?));
    }
    let started = Instant::now();
    let out = cmd
        .output()
        .map_err(|e| BenchError::io("running rig replay", e))?;
    let wall_s = started.elapsed().as_secs_f64();
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(BenchError::Failed(format!(
            "rig replay {} failed ({}): {}{}",
            recording.display(),
            out.status,
            stdout.trim(),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    let prefix = if in_process {
        "speed: end to end "
    } else {
        "speed: "
    };
    let line = stdout
        .lines()
        .find(|l| l.starts_with(prefix) && (in_process || l.contains("through rig-controller")))
        .ok_or_else(|| BenchError::Failed(format!("rig replay printed no speed: {stdout}")))?;
    parse_speed(line.trim_start_matches(prefix))
        .map(|(ticks, seconds)| ReplaySpeed {
            ticks,
            seconds,
            wall_s,
        })
        .ok_or_else(|| BenchError::Failed(format!("cannot read `{line}`")))
}

/// `N ticks ... in X ms|s = ...` -> (N, seconds).
fn parse_speed(s: &str) -> Option<(u64, f64)> {
    let mut words = s.split_whitespace();
    let ticks = words.next()?.parse().ok()?;
    let mut words = words.skip_while(|w| *w != "in");
    words.next()?;
    let value: f64 = words.next()?.parse().ok()?;
    let seconds = match words.next()? {
        "ms" => value * 1e-3,
        "s" => value,
        _ => return None,
    };
    Some((ticks, seconds))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replay_speed_lines_are_read() {
        assert_eq!(
            parse_speed("30001 ticks through rig-controller in 0.250 s = 1.2e5 ticks/s"),
            Some((30001, 0.25))
        );
        assert_eq!(
            parse_speed(
                "30001 ticks in 25.000 ms = 1.2e6 ticks/s (read, decode, law, encode, compare)"
            ),
            Some((30001, 0.025))
        );
        assert_eq!(parse_speed("nonsense"), None);
    }

    #[test]
    fn the_limit_runs_every_tick() {
        let s = Scenario {
            duration: 0.1,
            ..Scenario::default()
        };
        let (ticks, rate, _) = no_bus(&s, 2);
        assert_eq!(ticks, 101);
        assert!(rate > 0.0);
    }
}
