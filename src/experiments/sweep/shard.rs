//! Shards: shard I of N of a grid, given on the command line or by a cluster's environment
//! (Slurm job arrays, Kubernetes Indexed Jobs).

use super::{Combination, Grid, ValueError};

/// Shard I of N (0 ≤ I < N).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// I.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// The whole grid.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N`.
    pub fn parse(s: &str) -> Result<Shard, ValueError> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("expected I/N (e.g. 0/4), got {s:?}"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("{i:?} is not a shard index"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("{n:?} is not a shard count"))?;
        Shard::new(index, count)
    }

    /// Checks 0 ≤ index < count.
    pub fn new(index: usize, count: usize) -> Result<Shard, ValueError> {
        if count == 0 {
            return Err("the shard count must be at least 1".into());
        }
        if index >= count {
            return Err(format!("shard index {index} is not below the count {count}").into());
        }
        Ok(Shard { index, count })
    }

    /// The shard given by a cluster's environment, if any: Slurm job arrays
    /// (`SLURM_ARRAY_TASK_ID` with `SLURM_ARRAY_TASK_COUNT`) or Kubernetes Indexed Jobs
    /// (`JOB_COMPLETION_INDEX` with `IRSBOT_SHARD_COUNT`, since Kubernetes does not export the
    /// completion count). `get` reads a variable.
    pub fn from_env(get: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>, ValueError> {
        let num = |name: &str| -> Result<Option<usize>, String> {
            match get(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse()
                    .map(Some)
                    .map_err(|_| format!("environment variable {name}={v:?} is not a number")),
            }
        };
        if let Some(i) = num("SLURM_ARRAY_TASK_ID")? {
            let n = num("SLURM_ARRAY_TASK_COUNT")?.ok_or(
                "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not (use --array=0-(N-1))",
            )?;
            // Slurm arrays may start at 1 (--array=1-N); SLURM_ARRAY_TASK_MIN tells.
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            return Shard::new(i.checked_sub(min).ok_or("SLURM_ARRAY_TASK_ID < MIN")?, n).map(Some);
        }
        if let Some(i) = num("JOB_COMPLETION_INDEX")? {
            let n = num("IRSBOT_SHARD_COUNT")?.ok_or(
                "JOB_COMPLETION_INDEX is set but IRSBOT_SHARD_COUNT is not (set it to the Job's completions)",
            )?;
            return Shard::new(i, n).map(Some);
        }
        Ok(None)
    }

    /// The combinations of `grid` in this shard.
    pub fn select(&self, grid: &Grid) -> Vec<Combination> {
        grid.combinations()
            .into_iter()
            .filter(|c| c.index % self.count == self.index)
            .collect()
    }
}
