//! `rig sweep merge`: shard folders into the results of the whole sweep.

use std::path::{Path, PathBuf};

use scenario::{LawName, ScenarioError};

use crate::SweepError;
use crate::csv::{Record, check_header, header, record};
use crate::execute::Grid;
use crate::execute::Shard;
use crate::results::{MANIFEST, Manifest, RESULTS, Results, Run};
use crate::spec::{Sweep, SweepFile};

/// One shard's `results.csv`, read a line at a time.
struct ShardRows {
    dir: PathBuf,
    file: String,
    lines: std::io::Lines<std::io::BufReader<std::fs::File>>,
    at: usize,
}

impl ShardRows {
    fn open(dir: &Path, sweep: &SweepFile) -> Result<Self, ScenarioError> {
        let path = dir.join(RESULTS);
        let file = path.display().to_string();
        let read = |cause| ScenarioError::Read {
            file: file.clone(),
            cause,
        };
        let f = scenario::files::open_input(&path).map_err(read)?;
        let mut lines = std::io::BufRead::lines(std::io::BufReader::with_capacity(1 << 16, f));
        let first = lines.next().transpose().map_err(read)?;
        check_header(sweep, first.as_deref(), &file)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            file,
            lines,
            at: 1,
        })
    }

    fn next(&mut self) -> Result<Option<String>, ScenarioError> {
        self.at += 1;
        self.lines
            .next()
            .transpose()
            .map_err(|cause| ScenarioError::Read {
                file: self.file.clone(),
                cause,
            })
    }

    /// The next row, which must be cell `cell`'s for `law`.
    fn expect(
        &mut self,
        sweep: &Sweep,
        grid: &Grid,
        shard: Shard,
        cell: usize,
        law: LawName,
    ) -> Result<(String, Record), SweepError> {
        let Some(text) = self.next()? else {
            return Err(invalid(
                &self.dir,
                "results",
                format!(
                    "cell {cell} law `{}` is missing from {}: was shard {shard} interrupted?",
                    law.as_str(),
                    self.file
                ),
            )
            .into());
        };
        let r = record(&sweep.file, &text, &self.file, self.at)?;
        if r.cell != cell || r.law != law {
            let message = if r.cell >= grid.cells() || !shard.contains(r.cell) {
                format!("does not belong to shard {shard}")
            } else {
                format!(
                    "law `{}` comes where cell {cell} law `{}` should: the rows of a shard are in cell order, then the sweep's order of laws, each once",
                    r.law.as_str(),
                    law.as_str()
                )
            };
            return Err(self.bad(r.cell, message).into());
        }
        Ok((text, r))
    }

    /// A row's error, naming the line and the row's cell.
    fn bad(&self, cell: usize, message: String) -> ScenarioError {
        ScenarioError::Invalid {
            file: format!("{}:{}", self.file, self.at),
            key: format!("cell {cell}"),
            message,
        }
    }
}

/// Merges shard folders into the results of the whole sweep, writing its `results.csv` to
/// `csv` as it goes. Every shard of one sweep, computed by one build, must be there exactly
/// once, and every cell's rows must be present. Streams: the shards' rows are read in cell
/// order, one line at a time from each shard's file, and only a [`Run`] per row is kept.
pub fn merge(dirs: &[PathBuf], csv: &mut dyn std::io::Write) -> Result<Results, SweepError> {
    let (first, sweep, shards) = shards(dirs)?;
    let mut readers = shards
        .iter()
        .map(|dir| ShardRows::open(dir, &sweep.file))
        .collect::<Result<Vec<_>, _>>()?;
    let runs = stream(&sweep, &mut readers, csv)?;
    Ok(Results {
        grid: Grid::of(&sweep),
        sweep,
        build: first.build,
        runs,
    })
}

fn invalid(dir: &Path, key: &str, message: String) -> ScenarioError {
    ScenarioError::Invalid {
        file: dir.join(MANIFEST).display().to_string(),
        key: key.to_string(),
        message,
    }
}

/// The folders' manifests, checked to be the shards of one sweep by one build, each once and
/// none missing: the first manifest, the sweep, and shard `i`'s folder at `i`.
fn shards(dirs: &[PathBuf]) -> Result<(Manifest, Sweep, Vec<PathBuf>), SweepError> {
    let mut parts: Vec<(PathBuf, Manifest, Shard)> = Vec::new();
    let mut sweep = None;
    for dir in dirs {
        let (manifest, s, shard) = Manifest::load(dir)?;
        sweep.get_or_insert(s);
        parts.push((dir.clone(), manifest, shard));
    }
    let (Some((first_dir, first, first_shard)), Some(sweep)) = (parts.first().cloned(), sweep)
    else {
        return Err(SweepError::Nothing);
    };
    let count = first_shard.count;
    let mut seen = vec![None::<PathBuf>; count];
    for (dir, manifest, shard) in &parts {
        let differs =
            if manifest.sweep != first.sweep || manifest.base_scenario != first.base_scenario {
                Some((
                    "sweep",
                    format!(
                        "is not the sweep of {} (a different sweep file or base scenario)",
                        first_dir.display()
                    ),
                ))
            } else if manifest.build != first.build {
                Some((
                    "build",
                    format!(
                        "is `{}`, but {} is `{}`: rerun the shards of other builds with one `rig`",
                        manifest.build,
                        first_dir.display(),
                        first.build
                    ),
                ))
            } else if shard.count != count {
                Some((
                    "shard",
                    format!(
                        "is {shard}, but {} is {first_shard}: all shards of one run share N",
                        first_dir.display()
                    ),
                ))
            } else {
                seen[shard.index].as_ref().map(|other| {
                    (
                        "shard",
                        format!("is {shard}, which {} is too", other.display()),
                    )
                })
            };
        if let Some((key, message)) = differs {
            return Err(invalid(dir, key, message).into());
        }
        seen[shard.index] = Some(dir.clone());
    }
    let mut folders = Vec::with_capacity(count);
    for (index, dir) in seen.into_iter().enumerate() {
        let Some(dir) = dir else {
            return Err(invalid(
                &first_dir,
                "shard",
                format!("shard {index}/{count} of this sweep is not among the folders to merge"),
            )
            .into());
        };
        folders.push(dir);
    }
    Ok((first, sweep, folders))
}

/// Writes the header and every shard's rows, in cell order, to `csv`, checking that each row
/// is the one its place in the sweep calls for; the [`Run`] of each, in order.
fn stream(
    sweep: &Sweep,
    readers: &mut [ShardRows],
    csv: &mut dyn std::io::Write,
) -> Result<Vec<Run>, SweepError> {
    let count = readers.len();
    let grid = Grid::of(sweep);
    let laws = &sweep.file.laws;
    let bound = sweep.file.converged.rms_error;
    let write = |csv: &mut dyn std::io::Write, text: &str| {
        csv.write_all(text.as_bytes())
            .and_then(|()| csv.write_all(b"\n"))
            .map_err(SweepError::Write)
    };
    write(csv, &header(&sweep.file))?;
    let mut runs = Vec::with_capacity(grid.cells() * laws.len());
    for cell in 0..grid.cells() {
        let shard = Shard {
            index: cell % count,
            count,
        };
        let values = grid.values(cell);
        let rows = &mut readers[shard.index];
        for law in laws {
            let (text, r) = rows.expect(sweep, &grid, shard, cell, *law)?;
            if r.values != values {
                return Err(rows
                    .bad(r.cell, "has other axis values than the sweep's cell".into())
                    .into());
            }
            write(csv, &text)?;
            runs.push(Run::of(&r, bound));
        }
    }
    for (index, rows) in readers.iter_mut().enumerate() {
        if rows.next()?.is_some() {
            return Err(ScenarioError::Invalid {
                file: format!("{}:{}", rows.file, rows.at),
                key: "results".into(),
                message: format!(
                    "has rows beyond the cells of shard {}",
                    Shard { index, count }
                ),
            }
            .into());
        }
    }
    csv.flush().map_err(SweepError::Write)?;
    Ok(runs)
}
