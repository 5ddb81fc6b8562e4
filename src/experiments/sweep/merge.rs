//! Merging shards: the result lines of several files, checked to cover one grid exactly once.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::Grid;
use crate::experiments::ExperimentError;

/// The outcome of checking merged result lines.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeReport {
    /// The grid all lines belong to.
    pub grid: Grid,
    /// The lines, one per combination, in combination order.
    pub lines: Vec<String>,
}

/// Concatenates the result lines of several files (shards), checking that they all belong to
/// one grid and that every combination is there exactly once.
pub fn merge(files: &[PathBuf]) -> Result<MergeReport, ExperimentError> {
    if files.is_empty() {
        return Err(fail("no result files given".into()));
    }
    let mut merger = Merger::default();
    for f in files {
        let text = std::fs::read_to_string(f).map_err(|e| ExperimentError::Input {
            path: f.clone(),
            problem: format!("cannot read: {e}"),
        })?;
        for (n, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            merger.add(f, n, line)?;
        }
    }
    merger.finish()
}

fn fail(m: String) -> ExperimentError {
    ExperimentError::Merge(m)
}

/// The lines read so far: the grid of the first, and each line by its combination's index.
#[derive(Default)]
struct Merger {
    /// The grid of the first line, and its identity as written in the lines.
    grid: Option<(Grid, String)>,
    /// Each line with where it was read (`file:line`), by combination index.
    by_index: BTreeMap<usize, (String, String)>,
}

impl Merger {
    /// Takes line `n` (from 0) of file `f`: it must be a complete JSON line of the first
    /// line's grid, with a combination not seen before.
    fn add(&mut self, f: &Path, n: usize, line: &str) -> Result<(), ExperimentError> {
        let at = || format!("{}:{}", f.display(), n + 1);
        let v: serde_json::Value = serde_json::from_str(line).map_err(|e| {
            fail(format!(
                "{}: not a complete JSON line ({e}); rerun the sweep to redo it",
                at()
            ))
        })?;
        let gid = v
            .get("grid")
            .and_then(|g| g.as_str())
            .ok_or_else(|| fail(format!("{}: no `grid` field", at())))?;
        let index =
            v.get("index")
                .and_then(|i| i.as_u64())
                .ok_or_else(|| fail(format!("{}: no `index` field", at())))? as usize;
        let key = v
            .get("key")
            .and_then(|k| k.as_str())
            .unwrap_or_default()
            .to_string();
        match &self.grid {
            None => {
                let g: Grid = serde_json::from_str(gid)
                    .map_err(|e| fail(format!("{}: bad `grid` field: {e}", at())))?;
                self.grid = Some((g, gid.to_string()));
            }
            Some((_, id)) if id != gid => {
                return Err(fail(format!(
                    "{}: belongs to another sweep (its grid differs from the first file's)",
                    at()
                )))
            }
            _ => {}
        }
        if let Some((prev, _)) = self.by_index.get(&index) {
            return Err(fail(format!(
                "{}: combination {key} appears twice (first in {prev})",
                at()
            )));
        }
        self.by_index.insert(index, (at(), line.to_string()));
        Ok(())
    }

    /// The merged lines, once every combination of the grid is there and none outside it.
    fn finish(self) -> Result<MergeReport, ExperimentError> {
        let Merger { grid, by_index } = self;
        let (grid, _) = grid.ok_or_else(|| fail("the result files hold no lines".into()))?;
        let all = grid.combinations();
        let missing: Vec<String> = all
            .iter()
            .filter(|c| !by_index.contains_key(&c.index))
            .map(|c| c.key())
            .collect();
        if !missing.is_empty() {
            let shown: Vec<_> = missing.iter().take(5).cloned().collect();
            return Err(fail(format!(
                "{} of {} combinations are missing (e.g. {}); run the missing shards",
                missing.len(),
                all.len(),
                shown.join("; ")
            )));
        }
        if let Some((&i, (at, _))) = by_index.iter().find(|(&i, _)| i >= all.len()) {
            return Err(fail(format!(
                "{at}: index {i} is outside the grid of {} combinations",
                all.len()
            )));
        }
        Ok(MergeReport {
            grid,
            lines: by_index.into_values().map(|(_, l)| l).collect(),
        })
    }
}
