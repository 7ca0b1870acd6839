//! The cells of a sweep, their shards, and running them on all cores.
//!
//! Each row is a pure function of the sweep and its cell, so the order the threads take the
//! cells in changes nothing: the rows are put back in cell order, and the results are the same
//! bits whatever the number of threads or shards.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

use crate::SweepError;
use crate::cell::{self, Row};
use crate::spec::Sweep;

/// A deterministic slice of the cells: cell `c` belongs to shard `c mod count`. Neighbouring
/// cells land in different shards, so shards take about equally long even where a whole
/// region diverges early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based, like Kubernetes' `JOB_COMPLETION_INDEX`.
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    pub fn contains(&self, cell: usize) -> bool {
        cell % self.count == self.index
    }
}

impl std::str::FromStr for Shard {
    type Err = SweepError;

    fn from_str(text: &str) -> Result<Self, SweepError> {
        let bad = || SweepError::BadShard {
            text: text.to_string(),
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The grid of a sweep: the axes' values and the cells they make.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Per axis, its values.
    pub axes: Vec<Vec<f64>>,
}

impl Grid {
    pub fn of(sweep: &Sweep) -> Self {
        Self {
            axes: (0..sweep.file.axes.len())
                .map(|n| sweep.file.values(n))
                .collect(),
        }
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.axes.iter().map(Vec::len).product()
    }

    /// The values of cell `c`: the first axis varies fastest.
    pub fn values(&self, mut c: usize) -> Vec<f64> {
        self.axes
            .iter()
            .map(|values| {
                let x = values[c % values.len()];
                c /= values.len();
                x
            })
            .collect()
    }

    /// The index of each axis in cell `c`.
    pub fn indices(&self, mut c: usize) -> Vec<usize> {
        self.axes
            .iter()
            .map(|values| {
                let i = c % values.len();
                c /= values.len();
                i
            })
            .collect()
    }
}

/// What the threads have done so far, for a progress display.
#[derive(Debug, Default)]
pub struct Progress {
    /// Runs (cell × law) finished.
    pub runs: AtomicUsize,
    /// Ticks simulated.
    pub ticks: AtomicU64,
}

/// Runs every cell of `shard` for every law of the sweep on `jobs` threads; the rows come
/// back in cell order, and within a cell in the sweep's order of laws. `stop` ends the sweep
/// early (checked between runs).
pub fn run(
    sweep: &Sweep,
    shard: Shard,
    jobs: usize,
    progress: &Progress,
    stop: &AtomicBool,
) -> Result<Vec<Row>, SweepError> {
    let grid = Grid::of(sweep);
    let cells: Vec<usize> = (0..grid.cells()).filter(|c| shard.contains(*c)).collect();
    let laws = &sweep.file.laws;
    let total = cells.len() * laws.len();
    let next = AtomicUsize::new(0);
    let jobs = jobs.clamp(1, total.max(1));
    let mut rows: Vec<Row> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..jobs)
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        if stop.load(Ordering::Relaxed) {
                            break;
                        }
                        let n = next.fetch_add(1, Ordering::Relaxed);
                        if n >= total {
                            break;
                        }
                        let cell = cells[n / laws.len()];
                        let law = laws[n % laws.len()];
                        let row = cell::run(sweep, cell, &grid.values(cell), law);
                        let ticks = row.stats.as_ref().map_or(0, |s| s.last_tick + 1);
                        progress.ticks.fetch_add(ticks, Ordering::Relaxed);
                        progress.runs.fetch_add(1, Ordering::Relaxed);
                        mine.push((n, row));
                    }
                    mine
                })
            })
            .collect();
        let mut all: Vec<(usize, Row)> = workers
            .into_iter()
            .flat_map(|w| w.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect();
        all.sort_by_key(|(n, _)| *n);
        all.into_iter().map(|(_, r)| r).collect()
    });
    if rows.len() < total {
        return Err(SweepError::Interrupted {
            done: rows.len(),
            total,
        });
    }
    rows.shrink_to_fit();
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_partition_the_cells() {
        assert_eq!(
            "2/4".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 4 }
        );
        for bad in ["4/4", "1", "a/2", "0/0", "-1/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let shards: Vec<Shard> = (0..3).map(|index| Shard { index, count: 3 }).collect();
        for c in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.contains(c)).count(), 1);
        }
    }

    #[test]
    fn the_first_axis_varies_fastest() {
        let g = Grid {
            axes: vec![vec![1.0, 2.0, 3.0], vec![10.0, 20.0]],
        };
        assert_eq!(g.cells(), 6);
        assert_eq!(g.values(0), [1.0, 10.0]);
        assert_eq!(g.values(4), [2.0, 20.0]);
        assert_eq!(g.indices(5), [2, 1]);
    }
}
