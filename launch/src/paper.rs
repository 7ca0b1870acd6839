//! `rig paper`: runs the paper's scenarios (`configs/paper/`) one after the other through the
//! real three-process rig in lockstep, each on its own namespace, then reports them like
//! `rig report --out`: the table on stdout, `report.md` and the figures in the output folder.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use bus::Namespace;
use scenario::{LawName, Mode, Scenario};

use report::{Metrics, Run};
use runtime::RuntimeError::BadInput;

use crate::{self as run, LaunchError, Result, RunOptions};

/// What `rig paper` was asked for.
#[derive(Debug, Clone)]
pub struct Request {
    /// Output folder for the recordings, `report.md` and the figures.
    pub out: PathBuf,
    /// Folder with the paper's scenarios.
    pub configs: PathBuf,
    /// Namespace prefix for the runs (each run gets its own namespace).
    pub namespace: String,
    /// Replace recordings of an earlier `rig paper` in the output folder.
    pub force: bool,
}

/// `rig paper`: every scenario through the rig, then the report.
pub fn run(args: Request) -> Result<ExitCode> {
    let started = Instant::now();
    let scenarios = load_all(&args.configs)?;
    std::fs::create_dir_all(&args.out)
        .map_err(|cause| LaunchError::file(format!("creating {}", args.out.display()), cause))?;
    if !args.force {
        // Refuse before the first run, not after some of them.
        for (stem, _) in &scenarios {
            let recording = args.out.join(format!("{stem}.mcap"));
            if recording.exists() {
                return Err(BadInput(format!(
                    "{}: a recording of an earlier run is there; rig paper never replaces one: pick another --out, or pass --force",
                    recording.display()
                ))
                .into());
            }
        }
    }
    say!(
        "paper: {} scenarios from {} -> {}",
        scenarios.len(),
        args.configs.display(),
        args.out.display()
    );
    let total = scenarios.len();
    let mut runs = Vec::with_capacity(total);
    for (n, (stem, mut scenario)) in scenarios.into_iter().enumerate() {
        // The paper's comparison is a pure function of the configs: always lockstep.
        scenario.mode = Mode::Lockstep;
        let namespace =
            Namespace::new(&format!("{}-{}-{stem}", args.namespace, std::process::id()))?;
        let options = RunOptions {
            force: args.force,
            ..RunOptions::quiet(namespace, args.out.join(format!("{stem}.mcap")))
        };
        let outcome = run::run_scenario(&scenario, &options)?;
        if let Some(signal) = outcome.interrupted {
            eprintln!("paper: interrupted during {stem}");
            return Ok(runtime::signals::exit_code(signal));
        }
        if let Some(failed) = outcome.failed {
            if outcome.refused {
                return Err(BadInput(format!("{stem}: {failed}")).into());
            }
            return Err(LaunchError::Failed(format!("{stem}: {failed}")));
        }
        let run = Run::load(&options.output)?;
        // A run cut short (Ctrl-C reaches the children directly) must not enter the table.
        let expected = scenario.ticks() as usize + 1;
        if run.t.len() != expected {
            return Err(LaunchError::Incomplete {
                path: options.output.clone(),
                recorded: run.t.len(),
                expected,
            });
        }
        say!(
            "paper: [{}/{}] {stem}: {} ticks in {:.2} s wall -> {}",
            n + 1,
            total,
            run.t.len(),
            outcome.wall.as_secs_f64(),
            options.output.display()
        );
        runs.push(run);
    }
    let metrics: Vec<Metrics> = runs.iter().map(Metrics::of).collect();
    say!();
    print!("{}", report::table(&metrics));
    say!();
    let written = report::write(&runs, &metrics, &args.out)?;
    say!(
        "paper: wrote {} and {} figures in {}; {:.1} s in all",
        written.report.display(),
        written.figures.len(),
        args.out.join("figures").display(),
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

/// Every `*.toml` in `dir`, validated, in the paper's order: by law (PD, VS/SM, Slotine-Li,
/// RFPT), undisturbed before disturbed, then by file name.
fn load_all(dir: &Path) -> Result<Vec<(String, Scenario)>> {
    let unreadable = |cause| {
        LaunchError::file(
            format!("{}: cannot read the scenario folder", dir.display()),
            cause,
        )
    };
    let entries = std::fs::read_dir(dir).map_err(unreadable)?;
    let mut files: Vec<PathBuf> = Vec::new();
    for entry in entries {
        let path = entry.map_err(unreadable)?.path();
        if path.extension().is_some_and(|e| e == "toml") {
            files.push(path);
        }
    }
    if files.is_empty() {
        return Err(LaunchError::NoScenario {
            path: dir.to_path_buf(),
        });
    }
    let mut scenarios = Vec::with_capacity(files.len());
    for path in files {
        let scenario = Scenario::load(&path)?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        if Namespace::new(&stem).is_err() {
            return Err(LaunchError::BadFileName { path });
        }
        scenarios.push((stem, scenario));
    }
    let law_order = |l: LawName| LawName::ALL.iter().position(|x| *x == l);
    scenarios.sort_by(|(a_stem, a), (b_stem, b)| {
        (
            law_order(a.controller.law),
            !a.disturbance.is_none(),
            a_stem,
        )
            .cmp(&(
                law_order(b.controller.law),
                !b.disturbance.is_none(),
                b_stem,
            ))
    });
    Ok(scenarios)
}
