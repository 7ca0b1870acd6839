//! The README's Layout section and the code's size limits, held by the tests so that neither
//! goes stale silently: every workspace crate has a row, each row's "depends on" column is what
//! `cargo metadata` says, and `tests/limits.py` finds no function over 100 lines, no file
//! over 700 and no library crate with more than one public error type.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// A row of the Layout table: folder (without its slash) -> (crate, rig crates, externals if
/// the row says "(only ...)").
type Rows = BTreeMap<String, (String, BTreeSet<String>, Option<BTreeSet<String>>)>;

fn readme_rows() -> Rows {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let section = readme
        .split("\n## Layout")
        .nth(1)
        .expect("the README has a Layout section");
    let section = section.split("\n## ").next().unwrap();
    let mut rows = Rows::new();
    for line in section.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let folder = cells[0].trim_matches('`').trim_end_matches('/').to_string();
        let krate = cells[1].trim_matches('`').to_string();
        if krate.is_empty() {
            continue; // configs/, examples/, docs/: folders, not crates
        }
        let depends = cells.get(3).copied().unwrap_or("");
        let mut only = None;
        let mut text = depends.to_string();
        if let Some(rest) = depends.strip_prefix("(only ") {
            let (list, after) = rest.split_once(')').expect("an (only ...) closes");
            only = Some(list.split(", ").map(|s| s.trim().to_string()).collect());
            text = after.to_string();
        }
        // Annotations in parentheses say why; the names are outside them.
        let mut names = String::new();
        let mut depth = 0;
        for c in text.chars() {
            match c {
                '(' => depth += 1,
                ')' => depth -= 1,
                _ if depth == 0 => names.push(c),
                _ => {}
            }
        }
        let rig: BTreeSet<String> = names
            .split(',')
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
            .collect();
        rows.insert(folder, (krate, rig, only));
    }
    rows
}

/// folder -> (crate, normal dependencies inside the workspace, normal dependencies outside it).
fn metadata() -> BTreeMap<String, (String, BTreeSet<String>, BTreeSet<String>)> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let root = root();
    let folder_of = |manifest: &str| {
        Path::new(manifest)
            .parent()
            .unwrap()
            .strip_prefix(&root)
            .unwrap()
            .to_string_lossy()
            .into_owned()
    };
    let packages = meta["packages"].as_array().unwrap();
    let folders: BTreeMap<String, String> = packages
        .iter()
        .map(|p| {
            let name = p["name"].as_str().unwrap().to_string();
            (name, folder_of(p["manifest_path"].as_str().unwrap()))
        })
        .collect();
    let mut crates = BTreeMap::new();
    for p in packages {
        let (mut rig, mut outside) = (BTreeSet::new(), BTreeSet::new());
        for dep in p["dependencies"].as_array().unwrap() {
            if !dep["kind"].is_null() {
                continue; // dev and build dependencies are not the layout
            }
            let name = dep["name"].as_str().unwrap();
            match folders.get(name) {
                Some(folder) => rig.insert(folder.clone()),
                None => outside.insert(name.to_string()),
            };
        }
        let name = p["name"].as_str().unwrap().to_string();
        crates.insert(folders[&name].clone(), (name, rig, outside));
    }
    crates
}

#[test]
fn the_readme_layout_names_every_crate_and_what_it_depends_on() {
    let rows = readme_rows();
    let crates = metadata();
    let mut wrong = Vec::new();
    for (folder, (name, rig, outside)) in &crates {
        let Some((krate, listed, only)) = rows.get(folder) else {
            wrong.push(format!("{folder}/ ({name}) has no row"));
            continue;
        };
        if krate != name {
            wrong.push(format!("{folder}/ is {name}, the row says {krate}"));
        }
        if listed != rig {
            wrong.push(format!(
                "{folder}/ depends on {rig:?}, the row says {listed:?}"
            ));
        }
        if let Some(only) = only
            && only != outside
        {
            wrong.push(format!(
                "{folder}/ depends only on {outside:?} outside the rig, the row says {only:?}"
            ));
        }
    }
    for folder in rows.keys().filter(|f| !crates.contains_key(*f)) {
        wrong.push(format!("the row {folder}/ is not a workspace crate"));
    }
    assert!(wrong.is_empty(), "README Layout:\n{}", wrong.join("\n"));
}

#[test]
fn no_function_over_100_lines_no_file_over_700_and_one_error_type_per_library() {
    let out = Command::new("python3")
        .arg("tests/limits.py")
        .current_dir(root())
        .output()
        .expect("python3 runs tests/limits.py");
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
