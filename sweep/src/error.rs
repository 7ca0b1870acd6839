//! The one error type of the crate, [`SweepError`]: a shard that is not one, a sweep that was
//! interrupted, shards that do not merge.

use scenario::ScenarioError;

use crate::results::RESULTS;

#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A sweep file, manifest or shard's results that cannot be used.
    #[error(transparent)]
    Config(#[from] ScenarioError),
    /// `I/N` is not a shard.
    #[error(
        "`{text}` is not a shard: write I/N with 0 <= I < N (0-based, as Kubernetes' JOB_COMPLETION_INDEX)"
    )]
    BadShard { text: String },
    /// The sweep was interrupted before every run finished.
    #[error("interrupted after {done} of {total} runs")]
    Interrupted { done: usize, total: usize },
    /// Shards do not merge: no folder given.
    #[error("no folder to merge")]
    Nothing,
    #[error("writing the merged {RESULTS}: {0}")]
    Write(std::io::Error),
}
