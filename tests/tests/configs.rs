//! Every scenario in `configs/` parses, is named after its file, and every key of the schema
//! is documented in `configs/README.md`; the same for the sweeps in `configs/sweeps/`. Both
//! READMEs are generated from the schemas' doc comments: after changing a schema, regenerate
//! them with `HILRIG_BLESS=1 cargo test -p hilrig-tests --test configs`.

use std::path::{Path, PathBuf};

use rig_tests::workspace;
use scenario::{Disturbance, Integrator, LawName, Mode, Scenario};

/// The folder of sweep files, which are not scenarios.
const SWEEPS: &str = "sweeps";

fn scenario_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            if path.file_name().is_some_and(|n| n == SWEEPS) {
                continue;
            }
            scenario_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "toml") {
            out.push(path);
        }
    }
}

fn all_scenarios() -> Vec<(String, Scenario)> {
    let mut files = Vec::new();
    scenario_files(&workspace().join("configs"), &mut files);
    files.sort();
    files
        .iter()
        .map(|path| {
            let scenario = Scenario::load(path).unwrap_or_else(|e| panic!("{e}"));
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            (stem, scenario)
        })
        .collect()
}

#[test]
fn every_scenario_parses_and_is_named_after_its_file() {
    let scenarios = all_scenarios();
    assert!(scenarios.len() >= 9, "{} scenarios", scenarios.len());
    for (stem, s) in &scenarios {
        assert_eq!(&s.name, stem, "the name in {stem}.toml");
        assert!(!s.description.is_empty(), "{stem}.toml has no description");
    }
}

#[test]
fn paper_scenarios_are_the_papers_settings() {
    let dir = workspace().join("configs/paper");
    let load = |stem: &str| Scenario::load(&dir.join(format!("{stem}.toml"))).unwrap();
    let laws = [
        ("pd", LawName::Pd),
        ("sliding-mode", LawName::SlidingMode),
        ("slotine-li", LawName::SlotineLi),
        ("rfpt", LawName::Rfpt),
    ];
    let mut stems = Vec::new();
    for (base, law) in laws {
        for disturbed in [false, true] {
            let stem = if disturbed {
                format!("{base}-disturbed")
            } else {
                base.to_string()
            };
            let s = load(&stem);
            assert_eq!(s.controller.law, law, "{stem}");
            assert_eq!(s.disturbance.is_none(), !disturbed, "{stem}");
            if disturbed {
                assert_eq!(s.disturbance, Disturbance::default(), "{stem}");
            }
            stems.push(stem);
        }
    }
    stems.push("rfpt-disturbed-robust".into());
    let robust = load("rfpt-disturbed-robust");
    assert_eq!(robust.controller.law, LawName::Rfpt);
    assert_eq!(robust.disturbance, Disturbance::default());
    let r = robust.controller.rfpt;
    assert_eq!((r.a, r.b, r.k), (2e-3, 0.4, -1000.0));
    for stem in &stems {
        let s = load(stem);
        // Bit-exact: these are the literals of the files.
        assert_eq!(
            (s.period, s.duration, s.mode),
            (1e-3, 10.0, Mode::Lockstep),
            "{stem}"
        );
        assert_eq!(s.plant.integrator, Integrator::Euler, "{stem}");
        let c = &s.controller;
        assert_eq!(c.lambda, 30.0, "{stem}");
        assert_eq!(
            (c.sliding_mode.width, c.sliding_mode.gain),
            (0.1, 800.0),
            "{stem}"
        );
        assert_eq!(
            (c.slotine_li.kd, c.slotine_li.gamma),
            (200.0, 0.05),
            "{stem}"
        );
        if stem != "rfpt-disturbed-robust" {
            assert_eq!(
                (c.rfpt.a, c.rfpt.b, c.rfpt.k),
                (1e-3, 0.8, -2000.0),
                "{stem}"
            );
        }
    }
    let mut files = Vec::new();
    scenario_files(&dir, &mut files);
    assert_eq!(
        files.len(),
        stems.len(),
        "configs/paper holds exactly the nine scenarios"
    );
}

/// Dotted key paths of a TOML table, arrays of tables as `key[n].field`.
fn keys(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
    for (k, v) in table {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => keys(&path, t, out),
            toml::Value::Array(items)
                if items.iter().all(|i| i.is_table()) && !items.is_empty() =>
            {
                out.push(path.clone());
                for item in items {
                    keys(&format!("{path}[n]"), item.as_table().unwrap(), out);
                }
            }
            _ => out.push(path),
        }
    }
}

#[test]
fn every_key_and_paper_scenario_is_documented() {
    let readme = std::fs::read_to_string(workspace().join("configs/README.md")).unwrap();
    let mut s = Scenario::default();
    s.plant.force_limit = Some([1.0, 1.0]); // skipped when absent
    let table: toml::Table = toml::from_str(&s.to_toml()).unwrap();
    let mut all = Vec::new();
    keys("", &table, &mut all);
    all.sort();
    all.dedup();
    assert!(all.len() > 40, "{all:?}");
    for key in &all {
        assert!(
            readme.contains(&format!("`{key}`")),
            "configs/README.md does not document `{key}`"
        );
    }
    let mut files = Vec::new();
    scenario_files(&workspace().join("configs/paper"), &mut files);
    for f in files {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            readme.contains(&format!("`paper/{name}`")),
            "configs/README.md does not list {name}"
        );
    }
}

/// `HILRIG_BLESS=1` rewrites a generated file; otherwise it must be what the code generates.
fn check_generated(path: &Path, generated: &str) {
    if std::env::var_os("HILRIG_BLESS").is_some() {
        std::fs::write(path, generated).unwrap();
        return;
    }
    let on_disk = std::fs::read_to_string(path).unwrap_or_default();
    if on_disk != generated {
        let line = on_disk
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .map_or(
                on_disk.lines().count().min(generated.lines().count()),
                |n| n,
            )
            + 1;
        panic!(
            "{} is not what the schema generates (first difference at line {line}); \
             regenerate it with `HILRIG_BLESS=1 cargo test -p hilrig-tests --test configs`",
            path.display()
        );
    }
}

#[test]
fn configs_readme_is_generated_from_the_schema() {
    let root = workspace().join("configs");
    let mut files = Vec::new();
    scenario_files(&root, &mut files);
    files.sort();
    let listed: Vec<scenario::docs::Listed> = files
        .iter()
        .map(|f| scenario::docs::Listed {
            path: f
                .strip_prefix(&root)
                .unwrap()
                .to_string_lossy()
                .into_owned(),
            description: Scenario::load(f).unwrap().description,
        })
        .collect();
    check_generated(&root.join("README.md"), &scenario::docs::markdown(&listed));
}

fn sweep_files() -> Vec<PathBuf> {
    let dir = workspace().join("configs").join(SWEEPS);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

#[test]
fn every_sweep_loads_and_is_named_after_its_file() {
    let files = sweep_files();
    assert!(files.len() >= 3, "{files:?}");
    for f in &files {
        let s = sweep::Sweep::load(f).unwrap_or_else(|e| panic!("{e}"));
        let stem = f.file_stem().unwrap().to_string_lossy();
        assert_eq!(s.file.name, stem, "the name in {stem}.toml");
        assert!(
            !s.file.description.is_empty(),
            "{stem}.toml has no description"
        );
    }
}

#[test]
fn sweeps_readme_is_generated_from_the_schema() {
    let listed: Vec<sweep::docs::Listed> = sweep_files()
        .iter()
        .map(|f| sweep::docs::Listed {
            path: f.file_name().unwrap().to_string_lossy().into_owned(),
            description: sweep::Sweep::load(f).unwrap().file.description,
        })
        .collect();
    let md = sweep::docs::markdown(&listed);
    // Every key of the sweep file and every axis key has a row.
    for key in [
        "base",
        "laws",
        "axes[n].key",
        "converged.rms-error",
        "diverged.error",
    ] {
        assert!(md.contains(&format!("| `{key}` |")), "no row for `{key}`");
    }
    for key in sweep::keys::AXIS_KEYS {
        assert!(md.contains(&format!("| `{}` |", key.name)), "{}", key.name);
    }
    check_generated(
        &workspace().join("configs").join(SWEEPS).join("README.md"),
        &md,
    );
}
