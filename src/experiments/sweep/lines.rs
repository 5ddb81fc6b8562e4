//! The ordered JSON-lines writer: results computed in any order on the rayon pool, appended
//! to the results file in combination order, one whole line at a time.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;

use rayon::prelude::*;
use serde::Serialize;

use super::{Combination, Grid};
use crate::experiments::ExperimentError;

/// One line of a results file: the job's result with the combination's `key`, `index` and
/// the sweep's `grid` identity.
#[derive(Serialize)]
struct Line<'a, T> {
    #[serde(flatten)]
    result: &'a T,
    key: String,
    index: usize,
    grid: &'a str,
}

/// Runs `job` for every combination in `todo` on the current rayon pool and appends one JSON
/// line per combination to `out`, in combination order. `job` returns the result (a struct or
/// a JSON object); the `key`, `index` and `grid` fields are added here. `done` is called after
/// each line with the number written so far. Stops early (after the jobs in flight) when
/// `stop` returns true. Returns the number of lines written.
pub fn run<T, E, F>(
    grid: &Grid,
    todo: &[Combination],
    out: &Path,
    job: F,
    done: &(dyn Fn(usize) + Sync),
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<usize, E>
where
    T: Serialize,
    E: From<ExperimentError> + Send,
    F: Fn(&Combination) -> Result<T, E> + Sync,
{
    let output = |reason: String| {
        E::from(ExperimentError::Output {
            path: out.to_path_buf(),
            reason,
        })
    };
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(out)
        .map_err(|e| output(format!("cannot open for appending: {e}")))?;
    let writer = Mutex::new(OrderedWriter::new(file));
    let grid_id = grid.id();
    todo.par_iter()
        .enumerate()
        .try_for_each(|(pos, c)| -> Result<(), E> {
            let bytes = if stop() {
                Vec::new()
            } else {
                let result = job(c)?;
                let line = Line {
                    result: &result,
                    key: c.key(),
                    index: c.index,
                    grid: &grid_id,
                };
                let mut bytes = serde_json::to_vec(&line)
                    .map_err(|e| output(format!("a result does not serialise: {e}")))?;
                bytes.push(b'\n');
                bytes
            };
            let mut w = writer.lock().expect("writer lock");
            w.submit(pos, bytes, done)
                .map_err(|e| output(format!("write failed: {e}")))
        })?;
    let w = writer.into_inner().expect("writer lock");
    Ok(w.written)
}

/// Lines that arrive in any order, written to the file in order of their position: a line
/// waits in `pending` until every line before it has been written.
struct OrderedWriter {
    /// The results file, opened for appending.
    file: std::fs::File,
    /// The position of the next line to write.
    next: usize,
    /// Lines that arrived before their turn, by position (empty: a skipped job, no line).
    pending: BTreeMap<usize, Vec<u8>>,
    /// Lines written so far.
    written: usize,
}

impl OrderedWriter {
    fn new(file: std::fs::File) -> Self {
        OrderedWriter {
            file,
            next: 0,
            pending: BTreeMap::new(),
            written: 0,
        }
    }

    /// Takes the line at `pos` and writes (and flushes) every line whose turn has come;
    /// `done` is called after each with the number written so far.
    fn submit(
        &mut self,
        pos: usize,
        bytes: Vec<u8>,
        done: &(dyn Fn(usize) + Sync),
    ) -> std::io::Result<()> {
        self.pending.insert(pos, bytes);
        while let Some(bytes) = self.pending.remove(&self.next) {
            if !bytes.is_empty() {
                self.file.write_all(&bytes)?;
                self.file.flush()?;
                self.written += 1;
                done(self.written);
            }
            self.next += 1;
        }
        Ok(())
    }
}
