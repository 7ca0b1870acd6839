//! `configs/sweeps/README.md`, generated: the sweep file's keys from its doc comments (with
//! [`scenario::docs::keys`], as for scenarios), the axis keys from [`crate::keys::AXIS_KEYS`]
//! and the columns of `results.csv` from [`crate::results::COLUMNS`]. A test regenerates the
//! file and compares.

use std::fmt::Write as _;

use serde_json::json;

use crate::keys::AXIS_KEYS;
use crate::results::COLUMNS;
use crate::spec::{Diverged, SweepFile};

/// A sweep file to list: its file name and its `description`.
#[derive(Debug, Clone)]
pub struct Listed {
    pub path: String,
    pub description: String,
}

const INTRO: &str = "\
# Sweeps

<!-- Generated from the doc comments of `sweep/src/spec.rs`, the axis keys of `sweep/src/keys.rs`
and the columns of `sweep/src/results.rs` by `sweep::docs::markdown`; do not edit. Regenerate
with `HILRIG_BLESS=1 cargo test -p hilrig-tests --test configs`. -->

A sweep maps where each control law converges: it takes a base scenario, varies one or two
of its parameters over a grid of **cells**, and runs every cell for each law as an in-process
closed loop of the rig's own plant and controller libraries, exactly as the three processes
run it in lockstep. `rig sweep FILE.toml` runs one on all cores and writes `results.csv`, one
heatmap per law (`heatmap-<law>.png`, with the convergence boundary drawn as a contour), an
overview of all laws (`heatmaps.png`) and `report.md` with the basin areas, into
`sweep-out/<name>/` (or `--out`).

* `--jobs N` runs on N threads (default: every core); the results are the same bits whatever N.
* `--shard I/N` runs the cells `c` with `c mod N = I` (0-based) into their own folder;
  `rig sweep merge DIR...` combines the N folders into the results of the whole sweep, the same
  bytes as a single run.
* `--cell K [--law LAW] [--record FILE.mcap]` prints cell K's rows; with `--record` it reruns the
  cell through the real three-process rig in lockstep and checks that the recording is the cell,
  bit for bit.

Keys are kebab-case; an unknown key or a number out of range is a one-line error naming the file
and the key, and the rig exits with code 2. Whether a cell's scenario is valid is the scenario's
own validation: a cell that fails it (an RFPT K that does not contract, a negative gain) is
reported as `invalid`, with the reason, and not run.
";

/// The whole `configs/sweeps/README.md` for the sweep files `listed`.
pub fn markdown(listed: &[Listed]) -> String {
    let schema = serde_json::to_value(schemars::schema_for!(SweepFile)).unwrap_or_default();
    let defaults = json!({
        "name": "",
        "description": "",
        "diverged": Diverged::default(),
    });
    let mut out = String::from(INTRO);
    out += "\n## Keys\n";
    out += &scenario::docs::keys(&schema, &defaults, &SweepFile::rules());
    out += "\n## Axis keys\n\nWhat `axes[n].key` may name.\n\n| key | unit | laws | what it sets |\n|---|---|---|---|\n";
    for k in AXIS_KEYS {
        let laws = k.laws.map_or("every law".to_string(), |laws| {
            laws.iter()
                .map(|l| format!("`{}`", l.as_str()))
                .collect::<Vec<_>>()
                .join(", ")
        });
        let _ = writeln!(
            out,
            "| `{}` | {} | {laws} | {} |",
            k.name,
            k.unit,
            cell(k.description)
        );
    }
    out += "\n## `results.csv`\n\nOne row per cell and law, in cell order (the first axis varies \
fastest), then in the order of `laws`: `cell`, `law`, one column per axis (named by its key), \
`outcome` (`converged`, `not-converged`, `diverged` or `invalid`), `reason` (why it diverged \
or is invalid), then:\n\n| column | unit | meaning |\n|---|---|---|\n";
    for c in COLUMNS {
        let _ = writeln!(out, "| `{}` | {} | {} |", c.name, c.unit, cell(c.meaning));
    }
    out += "\nNumbers are written in the shortest form that reads back to the same bits.\n";
    out += "\n## Sweeps in this folder\n\n| file | what it maps |\n|---|---|\n";
    for l in listed {
        let _ = writeln!(out, "| `{}` | {} |", l.path, cell(&l.description));
    }
    out
}

fn cell(text: &str) -> String {
    text.replace('|', "\\|")
}
