//! Sweeps: every combination of IRS size M, r_min and seed run as an independent job, in
//! parallel, resumable, and shardable across machines.
//!
//! A sweep is a [`Grid`]; its combinations are enumerated in a fixed order (M, then r_min, then
//! seed) and numbered. Shard I of N takes the combinations whose number is ≡ I (mod N), so the
//! shards are disjoint, their union is the grid, and each is balanced across M.
//!
//! Results are JSON lines (one object per combination, written whole with a trailing newline
//! and flushed). A rerun with the same output file keeps every complete line and skips its
//! combination; a line cut short by a crash does not parse and is dropped and redone.
//! Lines are written in combination order whatever the thread count.

mod execute;
mod grid;
mod lines;
mod merge;
mod resume;
mod shard;

pub use execute::{check_grid, execute, SweepOptions};
pub use grid::{parse_list, parse_seeds, Combination, Grid};
pub use lines::run;
pub use merge::{merge, MergeReport};
pub use resume::resume;
pub use shard::Shard;

/// A sweep value (a grid list, seeds, a shard or its environment) that does not parse: what
/// is wrong, for a person. The command line names the flag.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ValueError(pub String);

impl From<String> for ValueError {
    fn from(s: String) -> Self {
        ValueError(s)
    }
}

impl From<&str> for ValueError {
    fn from(s: &str) -> Self {
        ValueError(s.to_string())
    }
}

#[cfg(test)]
mod tests;
