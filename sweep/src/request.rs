//! What a `rig sweep` command asks of a sweep, checked before anything runs: the runs of the
//! whole sweep or of one shard ([`Runs`]), and the one cell of `--cell K [--law L]` with the
//! scenarios that rerun it through the real rig ([`CellRequest`]). The `rig` binary only adds
//! the processes, the files and the progress display.

use std::path::{Path, PathBuf};

use scenario::{LawName, Mode, Scenario, ScenarioError};

use crate::execute::{Grid, Shard};
use crate::spec::{MAX_RUNS, Sweep};

/// The runs one process makes of a sweep or a shard of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Runs {
    /// Cells of the shard.
    pub cells: usize,
    /// Runs (cells × laws) of the shard.
    pub total: usize,
}

/// An error in the command line (not in the sweep file).
fn flag(key: &str, message: String) -> ScenarioError {
    ScenarioError::Invalid {
        file: "command line".into(),
        key: key.into(),
        message,
    }
}

impl Runs {
    /// The runs of `shard`: at most [`MAX_RUNS`], else the error names the shards it takes.
    pub fn of(sweep: &Sweep, shard: Shard) -> Result<Runs, ScenarioError> {
        let grid = Grid::of(sweep);
        let laws = sweep.file.laws.len();
        let cells = (0..grid.cells()).filter(|c| shard.contains(*c)).count();
        let total = cells * laws;
        if total > MAX_RUNS {
            let all = grid.cells() * laws;
            let what = if shard == Shard::ALL {
                "the sweep".to_string()
            } else {
                format!("shard {shard}")
            };
            return Err(flag(
                "--shard",
                format!(
                    "{what} has {total} runs (cells × laws); one process runs at most {MAX_RUNS}: run the sweep's {all} runs in shards, --shard I/N with N >= {}",
                    all.div_ceil(MAX_RUNS)
                ),
            ));
        }
        Ok(Runs { cells, total })
    }
}

/// `--cell K [--law L]`: one cell of the sweep, for one law or all of them.
#[derive(Debug, Clone, PartialEq)]
pub struct CellRequest {
    pub cell: usize,
    /// The cell's value on each axis.
    pub values: Vec<f64>,
    /// The laws to run it for, in the sweep's order.
    pub laws: Vec<LawName>,
}

impl CellRequest {
    /// Cell `cell` of `sweep` for `law` (absent: every law of the sweep), checked.
    pub fn new(sweep: &Sweep, cell: usize, law: Option<LawName>) -> Result<Self, ScenarioError> {
        let grid = Grid::of(sweep);
        if cell >= grid.cells() {
            return Err(flag(
                "--cell",
                format!(
                    "is {cell}; the sweep has {} cells (0 to {})",
                    grid.cells(),
                    grid.cells() - 1
                ),
            ));
        }
        let laws = match law {
            Some(l) if !sweep.file.laws.contains(&l) => {
                return Err(flag(
                    "--law",
                    format!("`{}` is not one of the sweep's laws", l.as_str()),
                ));
            }
            Some(l) => vec![l],
            None => sweep.file.laws.clone(),
        };
        Ok(Self {
            cell,
            values: grid.values(cell),
            laws,
        })
    }

    /// The scenario that reruns the cell for `law` through the real rig: the cell's own, in
    /// lockstep, named for the sweep, the cell and the law, and described by its axis values;
    /// the reason when the cell's scenario is invalid.
    pub fn scenario(&self, sweep: &Sweep, law: LawName) -> Result<Scenario, String> {
        let mut scenario = crate::cell::scenario(sweep, &self.values, law)?;
        let k = self.cell;
        scenario.mode = Mode::Lockstep;
        scenario.name = format!("{}-cell-{k}-{}", sweep.file.name, law.as_str());
        let values: Vec<String> = sweep
            .file
            .axes
            .iter()
            .zip(&self.values)
            .map(|(a, v)| format!("{} = {}", a.key, crate::csv::number(*v)))
            .collect();
        scenario.description = format!(
            "Cell {k} of sweep `{}` for {}: {}.",
            sweep.file.name,
            law.as_str(),
            values.join(", ")
        );
        Ok(scenario)
    }

    /// The recording of the rerun for `law`: `path` itself for one law, else `path` with the
    /// law's name added to its stem.
    pub fn output(&self, path: &Path, law: LawName) -> PathBuf {
        if self.laws.len() == 1 {
            return path.to_path_buf();
        }
        let stem = path
            .file_stem()
            .map_or("cell".into(), |s| s.to_string_lossy());
        path.with_file_name(format!("{stem}-{}.mcap", law.as_str()))
    }

    /// The namespace of the rerun for `law`: `given` for one law, else `given` with the law's
    /// name added; without one, a namespace of this process and the law.
    pub fn namespace(&self, given: Option<&str>, law: LawName) -> String {
        match given {
            Some(ns) if self.laws.len() == 1 => ns.to_string(),
            Some(ns) => format!("{ns}-{}", law.as_str()),
            None => format!("sweep-{}-{}", std::process::id(), law.as_str()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::SweepFile;

    fn sweep(values: &str, laws: &str) -> Sweep {
        let text = format!(
            "name = \"s\"\nbase = \"b.toml\"\nlaws = {laws}\nduration = 0.05\n[[axes]]\nkey = \"initial-error[0]\"\nvalues = {values}\n[converged]\nafter = 0.01\nrms-error = [1e-1, 1e-1]\n"
        );
        let file = SweepFile::from_toml(&text, "s.toml").unwrap();
        Sweep::new(file, Scenario::default(), Path::new("s.toml")).unwrap()
    }

    #[test]
    fn a_shard_counts_its_own_runs() {
        let s = sweep("[0.0, 0.1, 0.2]", "[\"pd\", \"rfpt\"]");
        assert_eq!(
            Runs::of(&s, Shard::ALL).unwrap(),
            Runs { cells: 3, total: 6 }
        );
        let one = Shard { index: 1, count: 2 };
        assert_eq!(Runs::of(&s, one).unwrap(), Runs { cells: 1, total: 2 });
    }

    #[test]
    fn a_cell_is_checked_and_its_rerun_named() {
        let s = sweep("[0.0, 0.25]", "[\"pd\", \"rfpt\"]");
        let e = CellRequest::new(&s, 2, None).unwrap_err().to_string();
        assert_eq!(
            e,
            "command line: key `--cell`: is 2; the sweep has 2 cells (0 to 1)"
        );
        let e = CellRequest::new(&s, 0, Some(LawName::SlotineLi))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`--law`") && e.contains("slotine-li"), "{e}");
        let all = CellRequest::new(&s, 1, None).unwrap();
        assert_eq!(all.values, [0.25]);
        assert_eq!(all.laws, [LawName::Pd, LawName::Rfpt]);
        let scenario = all.scenario(&s, LawName::Rfpt).unwrap();
        assert_eq!(scenario.name, "s-cell-1-rfpt");
        assert_eq!(
            scenario.description,
            "Cell 1 of sweep `s` for rfpt: initial-error[0] = 0.25."
        );
        assert_eq!(scenario.mode, Mode::Lockstep);
        assert_eq!(scenario.plant.initial.q[0], 0.25);
        let out = Path::new("/tmp/c.mcap");
        assert_eq!(all.output(out, LawName::Pd), Path::new("/tmp/c-pd.mcap"));
        assert_eq!(all.namespace(Some("ns"), LawName::Pd), "ns-pd");
        let one = CellRequest::new(&s, 1, Some(LawName::Pd)).unwrap();
        assert_eq!(one.output(out, LawName::Pd), out);
        assert_eq!(one.namespace(Some("ns"), LawName::Pd), "ns");
    }
}
