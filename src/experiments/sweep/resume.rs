//! Resuming a sweep: the complete lines already in a results file, torn lines dropped.

use std::collections::HashSet;
use std::path::Path;

/// Reads the complete result lines already in `path` (a missing file has none). Lines that do
/// not parse as JSON objects with a `key` (a crash cut them short) are dropped; the file is
/// rewritten without them (atomically) so that new lines append cleanly. A complete line of
/// another sweep (its `grid` differs from `grid_id`: other values or options) is an error, so
/// that results of different sweeps never mix in one file.
pub fn resume(path: &Path, grid_id: &str) -> std::io::Result<(HashSet<String>, usize)> {
    let text = match std::fs::read(path) {
        Ok(b) => String::from_utf8_lossy(&b).into_owned(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((HashSet::new(), 0)),
        Err(e) => return Err(e),
    };
    let mut keep = String::new();
    let mut keys = HashSet::new();
    let mut dropped = 0;
    for line in text.split_inclusive('\n') {
        let complete = line.ends_with('\n');
        let value = serde_json::from_str::<serde_json::Value>(line.trim_end()).ok();
        if let Some(g) = value
            .as_ref()
            .and_then(|v| v.get("grid"))
            .and_then(|g| g.as_str())
        {
            if complete && g != grid_id {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!(
                        "it holds results of another sweep (grid {g}); this sweep is {grid_id}: \
                         use another --out"
                    ),
                ));
            }
        }
        let parsed = value
            .as_ref()
            .and_then(|v| v.get("key").and_then(|k| k.as_str()).map(str::to_string));
        match parsed {
            // A duplicate of a line already kept is dropped too.
            Some(k) if complete && !keys.contains(&k) => {
                keys.insert(k);
                keep.push_str(line);
            }
            _ => {
                if !line.trim().is_empty() {
                    dropped += 1;
                }
            }
        }
    }
    if keep.len() != text.len() {
        crate::fsutil::write_atomic(path, keep.as_bytes())?;
    }
    Ok((keys, dropped))
}
