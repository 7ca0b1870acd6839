//! `rig sweep`: runs a sweep file's cells on all cores with [`sweep`], shows progress, and
//! writes `results.csv`, the heatmaps and `report.md`; `rig sweep merge` combines shards;
//! `rig sweep --cell K --record FILE` reruns one cell through the real rig and checks that the
//! recording is what the cell computed.

mod heatmap;

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use bus::Namespace;
use recording::compare::{self, ChannelComparison, Tolerance};
use recording::{CommandRecord, Recording, StateRecord, channels};
use scenario::{LawName, Scenario};
use sha2::{Digest, Sha256};
use sweep::closed_loop::{self, End, Trace};
use sweep::execute;
use sweep::request::{CellRequest, Runs};
use sweep::results::{self, MANIFEST, REPORT, RESULTS};
use sweep::{Grid, Manifest, Progress, Results, Shard, Sweep, SweepError};

use crate::cli::{MergeArgs, SweepArgs, SweepCommand};
use launch::{self as run, RunOptions};

pub fn run(args: SweepArgs) -> anyhow::Result<ExitCode> {
    if let Some(SweepCommand::Merge(m)) = args.command {
        return merge(m);
    }
    let Some(path) = &args.sweep else {
        bail!("no sweep file given");
    };
    let sweep = Sweep::load(path)?;
    if let Some(k) = args.cell {
        return cell(&sweep, k, args.law, args.record.as_deref(), args.namespace);
    }
    let shard = args.shard.unwrap_or(Shard::ALL);
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let out = args
        .out
        .unwrap_or_else(|| default_out(&sweep.file.name, shard));
    let grid = Grid::of(&sweep);
    let Runs { cells, total } = Runs::of(&sweep, shard)?;
    let build = build_id()?;
    say!(
        "sweep {}: {} cells{} x {} laws, {} s each, on {jobs} threads -> {}",
        sweep.file.name,
        cells,
        if shard == Shard::ALL {
            String::new()
        } else {
            format!(" (shard {shard} of {})", grid.cells())
        },
        sweep.file.laws.len(),
        sweep.duration(),
        out.display()
    );
    let progress = Progress::default();
    let stop = runtime::signals::stop_flag();
    let started = Instant::now();
    let finished = AtomicBool::new(false);
    let rows = std::thread::scope(|scope| {
        scope.spawn(|| show_progress(&progress, total, &finished, started));
        // Raised however the sweep ends, so the progress thread never outlives it.
        let _done = Raise(&finished);
        execute::run(&sweep, shard, jobs, &progress, &stop)
    });
    let wall = started.elapsed();
    let rows = match rows {
        Ok(rows) => rows,
        Err(SweepError::Interrupted { done, total }) => {
            eprintln!("sweep: interrupted after {done} of {total} runs; nothing written");
            // Only a stop signal interrupts a sweep: its code (130 SIGINT, 143 SIGTERM).
            let signal = runtime::signals::received();
            return Ok(ExitCode::from(runtime::exit::classify(
                signal,
                false,
                runtime::exit::FAILURE,
            )));
        }
        Err(e) => return Err(e.into()),
    };
    let ticks: u64 = rows
        .iter()
        .filter_map(|r| r.stats.as_ref().map(|s| s.last_tick + 1))
        .sum();
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    if shard == Shard::ALL {
        let results = Results::of(&sweep, &rows, &build);
        write(&out.join(RESULTS), &results::csv(&sweep.file, &rows))?;
        write_whole(&results, &out)?;
        say!();
        print!("{}", results.basin_table());
        say!();
    } else {
        write(
            &out.join(MANIFEST),
            &Manifest::new(&sweep, shard, &build).to_toml(),
        )?;
        write(&out.join(RESULTS), &results::csv(&sweep.file, &rows))?;
        say!(
            "sweep: shard {shard} written; combine all {} with `rig sweep merge DIR...`",
            shard.count
        );
    }
    let secs = wall.as_secs_f64().max(1e-9);
    say!(
        "sweep: {} runs, {:.1} M ticks in {:.2} s wall on {jobs} threads: {:.2} M ticks/s ({:.2} M per thread) -> {}",
        rows.len(),
        ticks as f64 * 1e-6,
        secs,
        ticks as f64 * 1e-6 / secs,
        ticks as f64 * 1e-6 / secs / jobs.min(total.max(1)) as f64,
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Raises its flag when dropped.
struct Raise<'a>(&'a AtomicBool);

impl Drop for Raise<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// `sweep-out/<name>`, or `sweep-out/<name>/shard-I-of-N` for a shard.
fn default_out(name: &str, shard: Shard) -> PathBuf {
    let base = Path::new("sweep-out").join(name);
    if shard == Shard::ALL {
        base
    } else {
        base.join(format!("shard-{}-of-{}", shard.index, shard.count))
    }
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// This build's identity in the manifests: the version and the SHA-256 of the running binary,
/// so a merge refuses shards that another build computed.
fn build_id() -> anyhow::Result<String> {
    let exe = std::env::current_exe().context("locating the rig binary")?;
    let mut file =
        std::fs::File::open(&exe).with_context(|| format!("reading {}", exe.display()))?;
    let mut hash = Sha256::new();
    std::io::copy(&mut file, &mut hash).with_context(|| format!("reading {}", exe.display()))?;
    Ok(format!(
        "rig {} sha256:{:x}",
        env!("CARGO_PKG_VERSION"),
        hash.finalize()
    ))
}

/// What a whole sweep leaves in `out` besides `results.csv`: the same for a single run and a
/// merge.
fn write_whole(results: &Results, out: &Path) -> anyhow::Result<()> {
    write(
        &out.join(MANIFEST),
        &Manifest::new(&results.sweep, Shard::ALL, &results.build).to_toml(),
    )?;
    let mut figures = Vec::new();
    for law in &results.sweep.file.laws {
        let name = format!("heatmap-{}.png", law.as_str());
        heatmap::draw_law(results, *law, &out.join(&name))?;
        figures.push((*law, name));
    }
    let overview = "heatmaps.png";
    heatmap::draw_overview(results, &out.join(overview))?;
    write(&out.join(REPORT), &results.report(&figures, Some(overview)))?;
    Ok(())
}

/// `rig sweep merge`: streams the shards' rows into `results.csv` (written under another name
/// until every row is checked), then draws the figures and the report.
fn merge(args: MergeArgs) -> anyhow::Result<ExitCode> {
    let out = match args.out {
        Some(out) => out,
        None => {
            let first = args.dirs.first().context("no folder to merge")?;
            default_out(&Manifest::load(first)?.0.sweep.name, Shard::ALL)
        }
    };
    let created = !out.exists();
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let partial = out.join(format!("{RESULTS}.partial"));
    let file = std::fs::File::create(&partial)
        .with_context(|| format!("writing {}", partial.display()))?;
    let mut csv = std::io::BufWriter::with_capacity(1 << 20, file);
    let results = match results::merge(&args.dirs, &mut csv) {
        Ok(results) => results,
        Err(e) => {
            drop(csv);
            let _ = std::fs::remove_file(&partial);
            if created {
                let _ = std::fs::remove_dir(&out);
            }
            return Err(match e {
                SweepError::Config(c) => anyhow::Error::new(c),
                other => anyhow::Error::new(other),
            });
        }
    };
    drop(csv);
    let whole = out.join(RESULTS);
    std::fs::rename(&partial, &whole)
        .with_context(|| format!("renaming {} to {}", partial.display(), whole.display()))?;
    write_whole(&results, &out)?;
    print!("{}", results.basin_table());
    say!(
        "sweep merge: {} folders, {} rows -> {}",
        args.dirs.len(),
        results.runs.len(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// A progress bar on a terminal, else a status line every 10 s.
fn show_progress(progress: &Progress, total: usize, finished: &AtomicBool, started: Instant) {
    let tty = std::io::stderr().is_terminal();
    let mut next_line = Duration::from_secs(10);
    loop {
        let done = finished.load(Ordering::Relaxed);
        let runs = progress.runs.load(Ordering::Relaxed);
        let ticks = progress.ticks.load(Ordering::Relaxed);
        let secs = started.elapsed().as_secs_f64();
        let rate = ticks as f64 / secs.max(1e-9) * 1e-6;
        let eta = if runs > 0 {
            secs / runs as f64 * total.saturating_sub(runs) as f64
        } else {
            0.0
        };
        if tty {
            const WIDTH: usize = 32;
            let filled = WIDTH * runs / total.max(1);
            eprint!(
                "\r[{}{}] {runs}/{total} runs, {rate:.1} M ticks/s, {secs:.0} s, about {eta:.0} s left  ",
                "#".repeat(filled),
                "-".repeat(WIDTH - filled)
            );
            if done {
                eprintln!();
            }
        } else if done || started.elapsed() >= next_line {
            eprintln!("sweep: {runs}/{total} runs, {rate:.1} M ticks/s, {secs:.0} s");
            next_line += Duration::from_secs(10);
        }
        if done {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// `--cell K`: the rows of one cell, and with `--record` its rerun through the real rig.
fn cell(
    sweep: &Sweep,
    k: usize,
    law: Option<LawName>,
    record: Option<&Path>,
    namespace: Option<String>,
) -> anyhow::Result<ExitCode> {
    let request = CellRequest::new(sweep, k, law)?;
    say!("{}", results::header(&sweep.file));
    let mut all_identical = true;
    for law in &request.laws {
        let row = sweep::cell::run(sweep, k, &request.values, *law);
        say!("{}", results::line(&row));
        let Some(path) = record else { continue };
        let scenario = match request.scenario(sweep, *law) {
            Ok(s) => s,
            Err(reason) => {
                eprintln!(
                    "sweep: cell {k} is invalid for `{}`, nothing to record: {reason}",
                    law.as_str()
                );
                all_identical = false;
                continue;
            }
        };
        let output = request.output(path, *law);
        let options = RunOptions::quiet(
            Namespace::new(&request.namespace(namespace.as_deref(), *law))?,
            output.clone(),
        );
        let mut trace = Trace::default();
        let end = closed_loop::run(&scenario, &mut trace);
        let outcome = run::run_scenario(&scenario, &options)?;
        if let Some(signal) = outcome.interrupted {
            return Ok(runtime::signals::exit_code(signal));
        }
        match outcome.failed {
            None => say!(
                "sweep: cell {k} {} through the rig in {:.2} s -> {}",
                law.as_str(),
                outcome.wall.as_secs_f64(),
                output.display()
            ),
            // rig-plant ends a run whose state became non-finite with an error, after the
            // recording is complete: the cell said it would.
            Some(e) if matches!(end, End::Fault { .. }) && output.exists() => say!(
                "sweep: cell {k} {}: the plant became non-finite at tick {}, as in the cell ({e}) -> {}",
                law.as_str(),
                end.last_tick(),
                output.display()
            ),
            Some(e) => anyhow::bail!("cell {k} {}: {e}", law.as_str()),
        }
        let comparisons = against_recording(&scenario, &trace, &output)?;
        for c in &comparisons {
            say!("  {}", c.summary("recorded", "cell"));
            all_identical &= c.is_identical();
        }
    }
    Ok(if all_identical {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Compares a recording's `/plant/state` and `/controller/command` with the in-process closed
/// loop of the same scenario (`trace`, run to the rig's end: the duration, or a fault), message
/// by message and bit for bit; the samples become records as the recorder makes them.
fn against_recording(
    scenario: &Scenario,
    trace: &Trace,
    path: &Path,
) -> anyhow::Result<Vec<ChannelComparison>> {
    let period = scenario.period;
    // The recorder turns a sample it cannot hold into a `fault` event and records the others.
    let mut states = Vec::new();
    for r in trace
        .states
        .iter()
        .filter_map(|s| StateRecord::from_wire(s, period).ok())
    {
        states.push(serde_json::to_vec(&r)?);
    }
    let mut commands = Vec::new();
    for r in trace
        .commands
        .iter()
        .filter_map(|c| CommandRecord::from_wire(c, period).ok())
    {
        commands.push(serde_json::to_vec(&r)?);
    }
    let recording = Recording::open(path)?;
    let mut out = Vec::new();
    for (channel, ours) in [(channels::STATE, &states), (channels::COMMAND, &commands)] {
        out.push(compare::compare_messages(
            channel,
            ("recorded", "cell"),
            recording
                .messages(channel)
                .iter()
                .map(|m| m.data.as_slice()),
            ours.iter().map(Vec::as_slice),
            Tolerance::EXACT,
        )?);
    }
    Ok(out)
}
