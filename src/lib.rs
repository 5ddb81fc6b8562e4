//! irsbot: a physics-in-the-loop harness for robots that must move energy-efficiently while
//! keeping an IRS-assisted mm-wave uplink alive.
//!
//! It implements Tatino, Pappas and Yuan, "Robot Trajectory Planning With QoS Constrained
//! IRS-assisted Millimeter-Wave Communications" (with the errata of `DESIGN.md` corrected),
//! and then tracks the plan with a simulated DC-motor robot and judges it by what happened.
//!
//! The stages, one module each, run as one episode by [`pipeline`]:
//!
//! ```text
//! world ─┬─ geometry ─ radio / beamforming ─ radiomap ─ fit ─┐
//!        │                                                   ├─ plan (+ qos) ─ sim ─ record
//!        └── trajectory (the blended reference) ─────────────┘
//!                     pipeline::run  →  EpisodeSummary
//!                     experiments (sweep, stats, paper study, figures) above it
//! ```
//!
//! # The API
//!
//! The crate root holds what a user of the harness needs: a validated [`World`], the
//! episode's entry point [`run`] with its [`Options`] (the planner's [`PlanOptions`], the QoS
//! promise's [`QosOptions`], and the [`EpisodeConfig`] that `run`, `pipeline::simulate` and a
//! sweep share), its result [`Run`] and [`EpisodeSummary`], the [`Plan`] with its one verdict
//! [`PlanStatus`], the [`Confidence`] a chance promise is given, the [`CancelToken`] that
//! stops long work, and one error type per layer. [`pipeline`] has the stages a caller can
//! reuse across episodes (one radio map per M, one plan per (M, r_min)), and [`experiments`]
//! the sweeps, statistics and figures built on them.
//!
//! The building blocks under them (geometry, radio, maps, the fit, the planner's parts, the
//! simulation, the recorder) are in [`internals`], for the benches, the integration tests
//! and the command line: they are documented but carry no stability promise.
//!
//! The command line (`irsbot`, in `src/cli/` of the binary) is a thin layer over [`run`] and
//! [`experiments`]; the library never prints, parses flags or exits.
//!
//! ```no_run
//! let world = irsbot::World::from_file("worlds/paper.toml")?;
//! let run = irsbot::run(&world, &irsbot::Options::default())?;
//! println!("{}", run.summary().to_json_line()?);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

mod beamforming;
mod cancel;
pub mod experiments;
mod fit;
mod fsutil;
mod geometry;
pub mod internals;
mod ln1p;
pub mod pipeline;
mod plan;
mod qos;
mod radio;
mod radiomap;
mod rate_model;
mod record;
mod sim;
mod stats;
mod trajectory;
mod world;

pub use cancel::CancelToken;
pub use experiments::ExperimentError;
pub use pipeline::{run, EpisodeConfig, EpisodeSummary, Options, PipelineError, Run};
pub use plan::{Plan, PlanOptions, PlanStatus};
pub use qos::{QosMode, QosOptions};
pub use record::RecordError;
pub use sim::SimError;
pub use stats::Confidence;
pub use world::{Overrides, World, WorldError};
