//! The journal of a falsification: one JSON line per evaluation (θ, ρ and the episode's keys),
//! appended whole after each generation. A rerun with `--resume` replays it: an evaluation whose
//! index and θ (bit for bit) are in the journal is not run again, so the search takes the same
//! path; a line cut short by a crash does not parse and is dropped and redone.
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::eval::Outcome;
use super::Evaluation;
use crate::experiments::ExperimentError;

/// One line.
#[derive(Debug, Serialize, Deserialize)]
struct Line {
    /// The falsification this line belongs to (world, objective, seed, shard, options).
    run: String,
    /// Evaluation number, from 0.
    index: usize,
    /// θ, for people.
    theta: Vec<f64>,
    /// θ bit for bit (what a resume compares).
    theta_bits: Vec<u64>,
    /// ρ bit for bit.
    rho_bits: u64,
    /// ρ and the episode's keys.
    #[serde(flatten)]
    outcome: Outcome,
}

/// A journal file and the evaluations already in it.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    run: String,
    done: HashMap<usize, (Vec<u64>, Outcome)>,
    /// Torn or duplicate lines dropped when it was opened.
    pub dropped: usize,
}

fn input(path: &Path, problem: String) -> ExperimentError {
    ExperimentError::Input {
        path: path.to_path_buf(),
        problem,
    }
}

fn output(path: &Path, e: &std::io::Error) -> ExperimentError {
    ExperimentError::Output {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

impl Journal {
    /// Opens the journal `path` of the falsification `run`. Without `resume` the file must
    /// not hold evaluations yet; with it, its complete lines are kept (torn ones dropped and
    /// the file rewritten without them), and a line of another falsification is an error.
    pub fn open(path: &Path, run: &str, resume: bool) -> Result<Journal, ExperimentError> {
        let text = match std::fs::read(path) {
            Ok(b) => String::from_utf8_lossy(&b).into_owned(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(input(path, e.to_string())),
        };
        if !resume && !text.trim().is_empty() {
            return Err(input(
                path,
                "it already holds evaluations: pass --resume to continue that search, or \
                 choose another --out"
                    .into(),
            ));
        }
        let mut done = HashMap::new();
        let (mut keep, mut dropped) = (String::new(), 0);
        for (n, line) in text.split_inclusive('\n').enumerate() {
            let parsed = serde_json::from_str::<Line>(line.trim_end())
                .ok()
                .filter(|_| line.ends_with('\n'));
            match parsed {
                Some(l) if l.run != run => {
                    return Err(input(
                        path,
                        format!(
                            "line {}: it belongs to another falsification ({}); this one is \
                             {run}: use another --out",
                            n + 1,
                            l.run
                        ),
                    ))
                }
                Some(l) if !done.contains_key(&l.index) => {
                    let mut o = l.outcome;
                    o.rho = f64::from_bits(l.rho_bits);
                    done.insert(l.index, (l.theta_bits, o));
                    keep.push_str(line);
                }
                _ => dropped += usize::from(!line.trim().is_empty()),
            }
        }
        if keep.len() != text.len() {
            crate::fsutil::write_atomic(path, keep.as_bytes()).map_err(|e| output(path, &e))?;
        }
        Ok(Journal {
            path: path.to_path_buf(),
            run: run.to_string(),
            done,
            dropped,
        })
    }

    /// Evaluations in the journal.
    pub fn len(&self) -> usize {
        self.done.len()
    }

    /// True when it holds none.
    pub fn is_empty(&self) -> bool {
        self.done.is_empty()
    }

    /// The outcome of evaluation `index` if the journal has it for exactly this θ.
    pub fn get(&self, index: usize, theta: &[f64]) -> Option<Outcome> {
        let (bits, o) = self.done.get(&index)?;
        let same =
            bits.len() == theta.len() && bits.iter().zip(theta).all(|(b, t)| *b == t.to_bits());
        same.then(|| o.clone())
    }

    /// Appends the evaluations not in the journal yet, whole lines, flushed.
    pub fn append(&mut self, evals: &[Evaluation]) -> Result<(), ExperimentError> {
        let mut text = String::new();
        for e in evals {
            if self.done.contains_key(&e.index) {
                continue;
            }
            let line = Line {
                run: self.run.clone(),
                index: e.index,
                theta: e.theta.clone(),
                theta_bits: e.theta.iter().map(|t| t.to_bits()).collect(),
                rho_bits: e.outcome.rho.to_bits(),
                outcome: e.outcome.clone(),
            };
            let json = serde_json::to_string(&line)
                .map_err(|err| input(&self.path, format!("a journal line: {err}")))?;
            text.push_str(&json);
            text.push('\n');
            self.done
                .insert(e.index, (line.theta_bits, e.outcome.clone()));
        }
        if text.is_empty() {
            return Ok(());
        }
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.path)
            .map_err(|e| output(&self.path, &e))?;
        f.write_all(text.as_bytes())
            .and_then(|()| f.flush())
            .map_err(|e| output(&self.path, &e))
    }
}
