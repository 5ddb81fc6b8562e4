//! Experiments above the [pipeline](crate::pipeline): sweeps of M × r_min × seed (grid,
//! shards, resumable JSON lines, merge), their statistics, the paper's study, and the figures
//! (one map-drawing module). Everything here runs episodes through the pipeline; nothing here
//! prints or knows the command line.

use std::path::PathBuf;

pub mod falsify;
pub mod figures;
pub mod paper;
pub mod stats;
pub mod sweep;

/// Why an experiment could not be carried out.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A world (or one of its overrides) is not valid.
    #[error(transparent)]
    World(#[from] crate::world::WorldError),
    /// An episode could not be run (a recording not written, an interrupt).
    #[error(transparent)]
    Pipeline(#[from] crate::pipeline::PipelineError),
    /// A figure could not be written.
    #[error(transparent)]
    Figure(#[from] figures::FigureError),
    /// An output file could not be written.
    #[error("{}: cannot write: {reason}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// An input file (results, shards) is not what it should be.
    #[error("{}: {problem}", path.display())]
    Input {
        /// The file.
        path: PathBuf,
        /// What is wrong (with the line, where there is one).
        problem: String,
    },
    /// A line of an input file is not what it should be.
    #[error("{}:{line}: {problem}", path.display())]
    InputLine {
        /// The file.
        path: PathBuf,
        /// The line (from 1).
        line: usize,
        /// What is wrong.
        problem: String,
    },
    /// Shards that do not merge: a combination missing or twice, another sweep's lines.
    #[error("{0}")]
    Merge(String),
    /// The time-expanded graph could not be built.
    #[error("time-expanded graph: {0}")]
    Graph(#[from] crate::plan::graph::GraphError),
}
