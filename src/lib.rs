//! irsbot: a physics-in-the-loop harness for robots that must move energy-efficiently while
//! keeping an IRS-assisted mm-wave uplink alive.
//!
//! It implements Tatino, Pappas and Yuan, "Robot Trajectory Planning With QoS Constrained
//! IRS-assisted Millimeter-Wave Communications" (with the errata of `DESIGN.md` corrected),
//! and then tracks the plan with a simulated DC-motor robot and judges it by what happened.
//!
//! The stages, one module each, and the [`pipeline`] that runs them as one episode:
//!
//! ```text
//! world ─┬─ geometry ─ radio / beamforming ─ radiomap ─ fit ─┐
//!        │                                                   ├─ plan (+ qos) ─ sim ─ record
//!        └───────────────────────────────────────────────────┘
//!                     pipeline::run  →  EpisodeSummary
//!                     experiments (sweep, stats, paper study, figures) above it
//! ```
//!
//! The command line (`irsbot`, in `src/cli/` of the binary) is a thin layer over
//! [`pipeline::run`] and [`experiments`]; the library never prints, parses flags or exits.
//!
//! ```no_run
//! let world = irsbot::World::from_file("worlds/paper.toml")?;
//! let run = irsbot::pipeline::run(&world, &irsbot::pipeline::Options::default())?;
//! println!("{}", run.summary().to_json_line()?);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod beamforming;
pub mod cancel;
pub mod experiments;
pub mod fit;
pub mod fsutil;
pub mod geometry;
pub mod pipeline;
pub mod plan;
pub mod qos;
pub mod radio;
pub mod radiomap;
pub mod rate_model;
pub mod record;
pub mod sim;
pub mod stats;
pub mod trajectory;
pub mod world;

pub use cancel::CancelToken;
pub use experiments::ExperimentError;
pub use pipeline::{EpisodeSummary, PipelineError};
pub use plan::{Plan, PlanOptions, PlanStatus};
pub use qos::{QosMode, QosOptions};
pub use record::RecordError;
pub use sim::SimError;
pub use world::{Overrides, World, WorldError};
